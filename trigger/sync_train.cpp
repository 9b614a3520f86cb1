#include "trigger/sync_train.h"

#include <algorithm>
#include <cmath>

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

Expected<double> LockIn(const RigConfig& rig, const PulsePlan& plan, double piece_s, double timeout_s,
                        Nanos* grid, const std::atomic<bool>* stop) {
  PulsePlan piece = plan;
  piece.count = std::max(1, static_cast<int>(std::lround(piece_s * 1e9 / static_cast<double>(plan.period))));
  const Nanos began = MonotonicNow();
  const Nanos deadline = began + static_cast<Nanos>(timeout_s * 1e9);
  while (true) {
    CAMRIG_ASSIGN_OR_RETURN(const FireResult fired, FireOnGrid(rig, piece, grid, stop));
    if (fired.train.interrupted) return Error(Errc::kUnavailable, "interrupted");
    const std::string waiting = NodesNotLocked(rig);
    if (waiting.empty()) return static_cast<double>(MonotonicNow() - began) / 1e9;
    if (MonotonicNow() > deadline) {
      return Error(Errc::kTimeout,
                   "phase-lock: not locked after " + std::to_string(timeout_s) + " s: " + waiting);
    }
  }
}

}  // namespace camrig
