// Driving a phase-locked rig from the master: trains that continue one regular time grid across
// separate FirePlan calls (so nodes keep their lock while the master arms a session between them), and
// lock-in: a train until every node's /status says sync state "locked". Used by `camrig demo` and
// bench_sync.
#pragma once

#include <atomic>
#include <string>

#include "common/clock.h"
#include "common/status.h"
#include "trigger/fire.h"
#include "trigger/rig_config.h"

namespace camrig {

// Fires `plan` with its first edge at `*grid + k * period` (the first such point at least 250 ms from
// now; *grid == 0: 250 ms from now) and advances *grid to the point after its last pulse.
Expected<FireResult> FireOnGrid(const RigConfig& rig, const PulsePlan& plan, Nanos* grid,
                                const std::atomic<bool>* stop);

// The nodes whose /status sync.state is not "locked", as "cam1 acquiring, cam3 unknown"; empty when all are.
std::string NodesNotLocked(const RigConfig& rig);

// Runs one continuous train of `plan`'s rate and width, continuing the grid, and polls every node's
// /status every `poll_s` until all are locked (then stops the train) or `timeout_s` has passed
// (Errc::kTimeout naming the nodes). Returns the seconds it took; *grid is advanced past the train.
Expected<double> LockIn(const RigConfig& rig, const PulsePlan& plan, double poll_s, double timeout_s,
                        Nanos* grid, const std::atomic<bool>* stop);

// Arms `session` on every node; a node still awaiting the frame of the last edge (HTTP 409, common
// right after a train: the frame nearest the edge is delivered after it) is asked again for up to
// `timeout`. Errors name the node and its reason.
Status ArmWhenIdle(const RigConfig& rig, const std::string& session, Nanos timeout);

}  // namespace camrig
