// A deadline waiter for regular trigger trains: clock_nanosleep to `margin` before the deadline, then
// spin on CLOCK_MONOTONIC until it. Measured on the development machine (bench_pulse_train,
// docs/benchmarks.md): clock_nanosleep(TIMER_ABSTIME) alone wakes a median 60-175 us late; the spin
// ends within a clock read of the deadline. It costs `margin` of one core's time per level change.
#pragma once

#include <atomic>

#include "common/clock.h"
#include "trigger/pulse_train.h"

namespace camrig {

class SpinWaiter : public DeadlineWaiter {
 public:
  static constexpr Nanos kDefaultMargin = 500 * kNanosPerMicro;

  explicit SpinWaiter(const std::atomic<bool>* stop, Nanos margin = kDefaultMargin)
      : sleeper_(stop), stop_(stop), margin_(margin) {}
  Nanos Now() override { return MonotonicNow(); }
  // False when a stop was requested (while sleeping or spinning).
  bool WaitUntil(Nanos deadline) override;

 private:
  MonotonicWaiter sleeper_;
  const std::atomic<bool>* stop_;
  Nanos margin_;
};

}  // namespace camrig
