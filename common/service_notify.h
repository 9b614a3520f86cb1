// The systemd notify protocol (READY=1, STATUS=, WATCHDOG=1, STOPPING=1). A no-op when not started
// by systemd (NOTIFY_SOCKET unset), so the daemon runs the same under tests and by hand.
#pragma once

#include <string_view>

#include "common/clock.h"

namespace camrig {

class ServiceNotifier {
 public:
  ServiceNotifier();

  void Ready(std::string_view status);
  void Status(std::string_view status);
  void WatchdogPing();
  void Stopping(std::string_view status);

  // The watchdog period systemd asked for (WatchdogSec=), or 0 when there is none. Ping at half.
  Nanos watchdog_interval() const { return watchdog_interval_; }
  bool enabled() const { return enabled_; }

 private:
  void Send(std::string_view message);
  bool enabled_ = false;
  Nanos watchdog_interval_ = 0;
};

}  // namespace camrig
