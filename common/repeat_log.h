// An error that can repeat once per frame (spool full, queue full, storage failing) is logged in
// full the first time, then at most once per second with the count of the ones in between — a
// trigger storm writes a few lines, not thousands, and no loss goes uncounted.
#pragma once

#include <spdlog/spdlog.h>

#include <cstdint>
#include <mutex>
#include <string>

#include "common/clock.h"

namespace camrig {

class RepeatLog {
 public:
  explicit RepeatLog(std::string what, Nanos period = kNanosPerSecond)
      : what_(std::move(what)), period_(period) {}

  // Logs `line` at error priority now, or counts it when a line went out less than a period ago.
  void Error(const std::string& line) {
    const Nanos now = MonotonicNow();
    std::uint64_t suppressed = 0;
    {
      std::lock_guard lock(mutex_);
      if (logged_once_ && now - last_ < period_) {
        ++suppressed_;
        return;
      }
      logged_once_ = true;
      last_ = now;
      suppressed = std::exchange(suppressed_, 0);
    }
    if (suppressed == 0) {
      spdlog::error("{}", line);
    } else {
      spdlog::error("{} (and {} more {} since the last message)", line, suppressed, what_);
    }
  }

  // Reports a count still held back (call from a timer); quiet when there is none.
  void Flush() {
    std::uint64_t suppressed = 0;
    {
      std::lock_guard lock(mutex_);
      suppressed = std::exchange(suppressed_, 0);
    }
    if (suppressed > 0) spdlog::error("{} more {} since the last message", suppressed, what_);
  }

 private:
  std::string what_;
  Nanos period_;
  std::mutex mutex_;
  bool logged_once_ = false;
  Nanos last_ = 0;
  std::uint64_t suppressed_ = 0;
};

}  // namespace camrig
