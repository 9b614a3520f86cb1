#include "trigger/sync_train.h"

#include <algorithm>
#include <cmath>
#include <thread>

#include "trigger/node_client.h"

namespace camrig {

Expected<FireResult> FireOnGrid(const RigConfig& rig, const PulsePlan& plan, Nanos* grid,
                                const std::atomic<bool>* stop) {
  // Far enough ahead for opening the line and mlockall on a loaded machine.
  const Nanos earliest = MonotonicNow() + 250 * kNanosPerMilli;
  Nanos start = earliest;
  if (*grid > 0) {
    const Nanos k = earliest > *grid ? (earliest - *grid + plan.period - 1) / plan.period : 0;
    start = *grid + k * plan.period;
  }
  CAMRIG_ASSIGN_OR_RETURN(FireResult fired, FirePlanAt(rig.output, plan, /*realtime=*/true, stop, start));
  *grid = fired.start + plan.count * plan.period;
  return fired;
}

std::string NodesNotLocked(const RigConfig& rig) {
  std::string waiting;
  const auto state = nlohmann::json::json_pointer("/sync/state");
  RigConfig patient = rig;  // a loaded node answers late; "unknown" would only mean "ask again"
  patient.http_timeout_ms = std::max(rig.http_timeout_ms, 5000);
  for (const NodeStatusRow& row : QueryRigStatus(patient)) {
    const bool known = row.reachable && row.status.contains(state) && row.status.at(state).is_string();
    const std::string s = known ? row.status.at(state).get<std::string>() : "unknown";
    if (s != "locked") waiting += (waiting.empty() ? "" : ", ") + row.node.camera_id + " " + s;
  }
  return waiting;
}

Expected<double> LockIn(const RigConfig& rig, const PulsePlan& plan, double poll_s, double timeout_s,
                        Nanos* grid, const std::atomic<bool>* stop) {
  // One continuous train (a gap would send the nodes to holding), stopped once every node is locked.
  PulsePlan train = plan;
  train.count = std::max(1, static_cast<int>(std::ceil(timeout_s * 1e9 / static_cast<double>(plan.period))));
  std::atomic<bool> end_train{false};
  Expected<FireResult> fired = Error(Errc::kUnavailable, "train not run");
  const Nanos began = MonotonicNow();
  Nanos start = began + 250 * kNanosPerMilli;
  if (*grid > 0)
    start = *grid + std::max<Nanos>(0, (start - *grid + plan.period - 1) / plan.period) * plan.period;
  std::thread runner([&] { fired = FirePlanAt(rig.output, train, /*realtime=*/true, &end_train, start); });
  std::string waiting = "no status yet";
  while (!end_train.load()) {
    SleepUntil(MonotonicNow() + static_cast<Nanos>(poll_s * 1e9));
    waiting = NodesNotLocked(rig);
    const bool timed_out = MonotonicNow() > began + static_cast<Nanos>(timeout_s * 1e9);
    if (waiting.empty() || timed_out || (stop != nullptr && stop->load())) end_train.store(true);
  }
  runner.join();
  if (!fired.ok()) return fired.error();
  *grid = fired->start + fired->train.pulses_fired * plan.period;
  if (stop != nullptr && stop->load()) return Error(Errc::kUnavailable, "interrupted");
  if (!waiting.empty()) {
    return Error(Errc::kTimeout,
                 "phase-lock: not locked after " + std::to_string(timeout_s) + " s: " + waiting);
  }
  return static_cast<double>(MonotonicNow() - began) / 1e9;
}

Status ArmWhenIdle(const RigConfig& rig, const std::string& session, Nanos timeout) {
  const Nanos deadline = MonotonicNow() + timeout;
  RigConfig pending = rig;
  while (true) {
    std::vector<RigNode> busy;
    for (const ArmResult& armed : ArmRig(pending, session)) {
      if (armed.ok) continue;
      const bool in_progress = armed.message.find("HTTP 409") != std::string::npos;
      if (!in_progress || MonotonicNow() > deadline)
        return Error(Errc::kUnavailable, "arming " + armed.node.name + ": " + armed.message);
      busy.push_back(armed.node);
    }
    if (busy.empty()) return OkStatus();
    pending.nodes = std::move(busy);
    SleepUntil(MonotonicNow() + 100 * kNanosPerMilli);
  }
}

}  // namespace camrig
