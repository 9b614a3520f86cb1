#include "common/clock.h"

#include <cerrno>

namespace camrig {

void SleepUntil(Nanos deadline) {
  const timespec ts = ToTimespec(deadline);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace camrig
