#include "common/service_notify.h"

#include <cstdlib>
#include <string>

#ifdef CAMRIG_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace camrig {

ServiceNotifier::ServiceNotifier() {
  enabled_ = std::getenv("NOTIFY_SOCKET") != nullptr;
#ifdef CAMRIG_HAVE_SYSTEMD
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_interval_ = static_cast<Nanos>(usec) * kNanosPerMicro;
#endif
}

void ServiceNotifier::Send(std::string_view message) {
  if (!enabled_) return;
#ifdef CAMRIG_HAVE_SYSTEMD
  const std::string text(message);
  sd_notify(0, text.c_str());
#else
  (void)message;
#endif
}

void ServiceNotifier::Ready(std::string_view status) {
  Send("READY=1\nSTATUS=" + std::string(status));
}
void ServiceNotifier::Status(std::string_view status) {
  Send("STATUS=" + std::string(status));
}
void ServiceNotifier::WatchdogPing() {
  Send("WATCHDOG=1");
}
void ServiceNotifier::Stopping(std::string_view status) {
  Send("STOPPING=1\nSTATUS=" + std::string(status));
}

}  // namespace camrig
