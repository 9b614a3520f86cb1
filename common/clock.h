// Time in the rig is CLOCK_MONOTONIC nanoseconds: the clock the kernel stamps GPIO edges and camera
// sensor frames with, so edge and frame timestamps compare directly.
#pragma once

#include <cstdint>
#include <ctime>

namespace camrig {

using Nanos = std::int64_t;

constexpr Nanos kNanosPerMicro = 1'000;
constexpr Nanos kNanosPerMilli = 1'000'000;
constexpr Nanos kNanosPerSecond = 1'000'000'000;

inline Nanos MonotonicNow() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<Nanos>(ts.tv_sec) * kNanosPerSecond + ts.tv_nsec;
}

inline Nanos RealtimeNow() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<Nanos>(ts.tv_sec) * kNanosPerSecond + ts.tv_nsec;
}

inline timespec ToTimespec(Nanos t) {
  return timespec{static_cast<time_t>(t / kNanosPerSecond), static_cast<long>(t % kNanosPerSecond)};
}

inline Nanos FromTimespec(const timespec& ts) {
  return static_cast<Nanos>(ts.tv_sec) * kNanosPerSecond + ts.tv_nsec;
}

// Sleeps until an absolute CLOCK_MONOTONIC deadline (restarting on EINTR), so that a schedule of
// deadlines does not accumulate the drift a chain of relative sleeps would.
void SleepUntil(Nanos deadline);

}  // namespace camrig
