#include "capture/phase_lock.h"

#include <algorithm>
#include <cmath>

namespace camrig {
namespace {

constexpr double kMaxCrystalError = 1e-3;  // the integrator's range: +-1000 ppm of the grid spacing

}  // namespace

std::string_view PhaseLockStateName(PhaseLock::State state) {
  switch (state) {
    case PhaseLock::State::kAcquiring:
      return "acquiring";
    case PhaseLock::State::kLocked:
      return "locked";
    case PhaseLock::State::kHolding:
      return "holding";
    case PhaseLock::State::kReacquiring:
      return "reacquiring";
  }
  return "unknown";
}

PhaseLock::PhaseLock(const PhaseLockOptions& options) : options_(options) {
  options_.lock_frames = std::max(1, options_.lock_frames);
}

Nanos PhaseLock::grid_spacing() const {
  if (period_ <= 0) return 0;
  const Nanos nominal = std::max<Nanos>(1, options_.nominal_frame_duration);
  const Nanos frames_per_trigger = std::max<Nanos>(1, (period_ + nominal / 2) / nominal);
  return period_ / frames_per_trigger;
}

void PhaseLock::SetState(State s) {
  if (s == State::kLocked && state_ != State::kLocked) ++locks_;
  state_ = s;
}

void PhaseLock::OnEdge(Nanos edge_time) {
  if (have_edge_ && edge_time > last_edge_) {
    const Nanos interval = edge_time - last_edge_;
    if (period_ == 0) {
      period_ = interval;
    } else {
      // A missed edge is two periods; an interval that fits no whole number re-anchors the grid.
      const Nanos periods = std::max<Nanos>(1, (interval + period_ / 2) / period_);
      const double per = static_cast<double>(interval) / static_cast<double>(periods);
      const double off = std::abs(per - static_cast<double>(period_)) / static_cast<double>(period_);
      if (off <= options_.period_tolerance) {
        period_ = static_cast<Nanos>(std::llround(0.9 * static_cast<double>(period_) + 0.1 * per));
      }
    }
  }
  have_edge_ = true;
  last_edge_ = edge_time;
  if (state_ == State::kHolding) {
    good_frames_ = 0;
    SetState(State::kReacquiring);
  }
}

void PhaseLock::OnTime(Nanos now) {
  if (!have_edge_ || period_ == 0 || state_ == State::kHolding) return;
  if (static_cast<double>(now - last_edge_) > options_.hold_periods * static_cast<double>(period_)) {
    good_frames_ = 0;
    SetState(State::kHolding);
  }
}

std::optional<Nanos> PhaseLock::OnFrame(const FrameMetadata& frame) {
  const Nanos grid = grid_spacing();
  if (grid <= 0) return std::nullopt;
  const Nanos since = AlignedPoint(frame) - last_edge_;
  const double g = static_cast<double>(grid);
  double wrapped = static_cast<double>(since) - g * std::round(static_cast<double>(since) / g);
  last_error_ = static_cast<Nanos>(std::llround(wrapped));
  // Far from the grid the wrap point is a discontinuity the delayed loop can chatter across: follow
  // the error continuously (unwrapped next to the previous one) until it is within a quarter spacing.
  if (have_previous_ && std::abs(previous_error_) > g / 4) {
    wrapped += g * std::round((previous_error_ - wrapped) / g);
  }
  have_previous_ = true;
  previous_error_ = wrapped;

  double request = g - integrator_;
  if (state_ != State::kHolding) {
    const bool locked = state_ == State::kLocked;
    const double kp = locked ? options_.kp_locked : options_.kp_acquire;
    const double ki = locked ? options_.ki_locked : options_.ki_acquire;
    integrator_ = std::clamp(integrator_ + ki * wrapped, -kMaxCrystalError * g, kMaxCrystalError * g);
    request = g - kp * wrapped - integrator_;
    if (std::abs(last_error_) <= options_.lock_tolerance) {
      if (++good_frames_ >= options_.lock_frames) SetState(State::kLocked);
    } else {
      good_frames_ = 0;
      if (locked) SetState(State::kReacquiring);
    }
  }
  request += carry_;
  if (options_.min_frame_duration > 0)
    request = std::max(request, static_cast<double>(options_.min_frame_duration));
  if (options_.max_frame_duration > 0)
    request = std::min(request, static_cast<double>(options_.max_frame_duration));
  return static_cast<Nanos>(std::llround(request));
}

void PhaseLock::OnApplied(Nanos requested, Nanos applied) {
  // Error feedback of the quantisation, bounded so that a clamp does not wind it up.
  carry_ = std::clamp(static_cast<double>(requested - applied) + 0.0, -1e6, 1e6);
  if (std::abs(requested - applied) > 2 * kNanosPerMilli) carry_ = 0;  // clamped, not quantised
}

}  // namespace camrig
