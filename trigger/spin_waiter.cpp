#include "trigger/spin_waiter.h"

namespace camrig {

bool SpinWaiter::WaitUntil(Nanos deadline) {
  if (deadline - margin_ > MonotonicNow() && !sleeper_.WaitUntil(deadline - margin_)) return false;
  while (MonotonicNow() < deadline) {
    if (stop_ != nullptr && stop_->load(std::memory_order_relaxed)) return false;
  }
  return !(stop_ != nullptr && stop_->load());
}

}  // namespace camrig
