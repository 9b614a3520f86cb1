// The camrig subcommands. Each Add*Command adds its subcommand to `app`; when it runs, its callback does
// the work and stores the process exit code in `exit_code`: 0 ok, 1 failure (incomplete session, node
// down, verify failed), 2 bad input (config, flags).
#pragma once

// CLI11's inlined string splitting trips GCC 12's -Wnull-dereference (a false positive in its code).
#include "common/cli.h"

namespace camrig::trigger {

void AddTriggerCommand(CLI::App& app, int& exit_code);  // cli_trigger.cpp
void AddVerifyCommand(CLI::App& app, int& exit_code);   // cli_verify.cpp
void AddStatusCommand(CLI::App& app, int& exit_code);   // cli_nodes.cpp
void AddArmCommand(CLI::App& app, int& exit_code);      // cli_nodes.cpp
void AddStopCommand(CLI::App& app, int& exit_code);     // cli_nodes.cpp
void AddDemoCommand(CLI::App& app, int& exit_code);     // cli_demo.cpp

// --rig's default: $CAMRIG_RIG, else /etc/camrig/rig.yaml.
std::string DefaultRigPath();

}  // namespace camrig::trigger
