// Opening the output line and firing a pulse plan on it, with an optional real-time setup
// (SCHED_FIFO + mlockall) that is reported, not required: `camrig trigger` and the demo share this.
#pragma once

#include <atomic>
#include <nlohmann/json.hpp>
#include <string>

#include "gpio/gpio.h"
#include "trigger/pulse_train.h"

namespace camrig {

struct RealtimeSetup {
  bool requested = false;
  bool fifo = false;    // SCHED_FIFO granted
  bool locked = false;  // mlockall granted
  std::string note;     // what was refused and why
  int previous_policy = 0;
  int previous_priority = 0;
};

// Tries SCHED_FIFO (priority 50) and mlockall(MCL_CURRENT | MCL_FUTURE); never fails.
RealtimeSetup EnterRealtime();
// Back to the policy before EnterRealtime() and unlocks memory: only the pulse train runs real-time,
// not what the caller does afterwards (verifying, decoding images).
void LeaveRealtime(const RealtimeSetup& setup);

struct FireResult {
  PulseTrainResult train;
  TimingSummary error_us;  // driven - deadline over every level change
  TimingSummary rising_error_us;
  RealtimeSetup realtime;
  Nanos start = 0;
};

// Opens `line`, schedules the plan to begin `lead` after now, and drives it. `stop` ends the train early
// (the line is left low). The line is released when this returns.
Expected<FireResult> FirePlan(const LineConfig& line, const PulsePlan& plan, bool realtime,
                              const std::atomic<bool>* stop, Nanos lead = 50 * kNanosPerMilli);
// The same with the first edge at `start` (CLOCK_MONOTONIC), so that separate trains can continue one
// time grid (trigger/sync_train.h). A start already past once the line is open is driven late.
Expected<FireResult> FirePlanAt(const LineConfig& line, const PulsePlan& plan, bool realtime,
                                const std::atomic<bool>* stop, Nanos start);

std::string FormatFireResult(const FireResult& result);
nlohmann::json FireResultToJson(const FireResult& result);

}  // namespace camrig
