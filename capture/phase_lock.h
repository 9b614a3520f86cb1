// Phase lock (camera.sync: phase-lock): steers a free-running sensor's frame duration so that its
// frames fall on the trigger train's grid, the chosen point of the exposure (first-row exposure start,
// or its midpoint) on the edge. Works with any sensor whose frame duration is a control.
//
// The trigger train gives the grid: period T (from edge intervals; a missed edge is an interval of two
// periods, a restart after a pause re-anchors the grid without changing T) and n = round(T / nominal
// frame duration) frames per trigger, so the grid spacing is G = T / n. Each frame's phase error is its
// aligned point minus the nearest grid point, wrapped into [-G/2, G/2). A PI loop sets the next request
//     D = G - Kp * e - I,   I += Ki * e
// (gains larger while acquiring than once locked); the integrator learns the sensor crystal's error.
// Far from lock the error is followed continuously (unwrapped) so the loop does not chatter across the
// wrap point at +-G/2.
// The sensor applies whole lines only: the part of a request lost to quantisation is carried into the
// next request (error feedback), so the mean duration is exact and the phase does not walk by a line.
// Requests are clamped to [min, max] frame duration; the sensor's control latency (1 to 3 frames) is
// within the loop's stability margin at these gains.
//
// States: kAcquiring --(|e| <= lock_tolerance for lock_frames frames)--> kLocked
//         kLocked/kAcquiring --(no edge for hold_periods * T)--> kHolding (the last period is kept: D = G -
//         I) kHolding --(an edge)--> kReacquiring --(as acquiring)--> kLocked
// Pure logic over timestamps: no I/O, no clock reads (OnTime is given the time).
#pragma once

#include <optional>
#include <string_view>

#include "camera/camera.h"
#include "common/clock.h"

namespace camrig {

struct PhaseLockOptions {
  Nanos nominal_frame_duration = 33'333'333;  // from camera.frame_rate
  Nanos align_offset = 0;        // first-row exposure start -> aligned point (exposure / 2 to centre it)
  Nanos min_frame_duration = 0;  // clamp of requests (0: none)
  Nanos max_frame_duration = 0;
  double kp_acquire = 0.2, ki_acquire = 0.01;
  double kp_locked = 0.1, ki_locked = 0.005;
  Nanos lock_tolerance = 100 * kNanosPerMicro;
  int lock_frames = 10;
  double hold_periods = 2.5;       // no edge for this many trigger periods: holding
  double period_tolerance = 0.01;  // an interval off the period by more than this re-anchors the grid
};

class PhaseLock {
 public:
  enum class State { kAcquiring, kLocked, kHolding, kReacquiring };

  explicit PhaseLock(const PhaseLockOptions& options);

  // Every accepted trigger edge (rising), in time order.
  void OnEdge(Nanos edge_time);
  // Every frame. Returns the frame duration to request next, or nullopt when there is no grid yet.
  std::optional<Nanos> OnFrame(const FrameMetadata& frame);
  // What the camera applied for the last request (its quantisation); the difference is carried over.
  void OnApplied(Nanos requested, Nanos applied);
  // Detects a paused train (holding).
  void OnTime(Nanos now);

  State state() const { return state_; }
  bool have_grid() const { return period_ > 0; }
  Nanos trigger_period() const { return period_; }
  Nanos grid_spacing() const;
  // Phase error of the last frame (aligned point - nearest grid point); 0 before a grid exists.
  Nanos last_phase_error() const { return last_error_; }
  // The aligned point of a frame (what is put on the edge).
  Nanos AlignedPoint(const FrameMetadata& frame) const {
    return frame.timing.exposure_start + options_.align_offset;
  }
  std::uint64_t locks() const { return locks_; }  // transitions into kLocked
  const PhaseLockOptions& options() const { return options_; }

 private:
  void SetState(State s);

  PhaseLockOptions options_;
  State state_ = State::kAcquiring;
  Nanos last_edge_ = 0;
  bool have_edge_ = false;
  Nanos period_ = 0;  // trigger period estimate (0: unknown)
  double integrator_ = 0;
  double carry_ = 0;  // quantisation residual of the last request
  Nanos last_error_ = 0;
  bool have_previous_ = false;
  double previous_error_ = 0;  // the controller's (unwrapped) error of the last frame
  int good_frames_ = 0;
  std::uint64_t locks_ = 0;
};

std::string_view PhaseLockStateName(PhaseLock::State state);

}  // namespace camrig
