// The camrig subcommands. Each Add*Command adds its subcommand to `app`; when it runs, its callback does
// the work and stores the process exit code in `exit_code`: 0 ok, 1 failure (incomplete session, node
// down, verify failed), 2 bad input (config, flags).
#pragma once

// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include "common/cli.h"
#include "common/status.h"
#include "trigger/pulse_train.h"
#include "trigger/rig_config.h"

namespace camrig::trigger {

void AddTriggerCommand(CLI::App& app, int& exit_code);  // cli_trigger.cpp
void AddVerifyCommand(CLI::App& app, int& exit_code);   // cli_verify.cpp
void AddStatusCommand(CLI::App& app, int& exit_code);   // cli_nodes.cpp
void AddArmCommand(CLI::App& app, int& exit_code);      // cli_nodes.cpp
void AddStopCommand(CLI::App& app, int& exit_code);     // cli_nodes.cpp
void AddDemoCommand(CLI::App& app, int& exit_code);     // cli_demo.cpp
void AddFireCommand(CLI::App& app, int& exit_code);     // cli_fire.cpp
void AddSimCommand(CLI::App& app, int& exit_code);      // cli_sim.cpp
void AddAimCommands(CLI::App& app, int& exit_code);     // cli_aim.cpp: preview, snap, focus

// What to fire, as `camrig trigger` and `camrig fire` take it (cli_trigger.cpp).
struct PlanFlags {
  bool single = false;
  int count = 0;
  double rate_hz = 0;
  double width_ms = 0;
  double gate_s = 0;
  bool force = false;  // fire although the rig is not ready
};
void AddPlanFlags(CLI::App& command, PlanFlags& flags);
// Flags not given take the rig file's trigger defaults.
Expected<PulsePlan> MakePlan(const PlanFlags& flags, const CLI::App& command,
                             const TriggerDefaults& defaults);

// --rig's default: $CAMRIG_RIG, else /etc/camrig/rig.yaml.
std::string DefaultRigPath();

}  // namespace camrig::trigger
