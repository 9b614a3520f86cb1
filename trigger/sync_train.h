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

// Fires pieces of `piece_s` seconds of `plan`'s rate and width on the grid until every node is locked
// or `timeout_s` has passed (Errc::kTimeout naming the nodes). Returns the seconds of train it took.
Expected<double> LockIn(const RigConfig& rig, const PulsePlan& plan, double piece_s, double timeout_s,
                        Nanos* grid, const std::atomic<bool>* stop);

}  // namespace camrig
