// The camrig-calib subcommands. Each Add*Command adds its subcommand to `app`; when the subcommand runs, its
// callback does the work and stores the process exit code in `exit_code` (0 ok, 1 failure, 2 bad input).
#pragma once

#include "common/cli.h"

namespace camrig::calib {

void AddBoardCommand(CLI::App& app, int& exit_code);       // cli_intrinsics.cpp
void AddIntrinsicsCommand(CLI::App& app, int& exit_code);  // cli_intrinsics.cpp
void AddPoseCommand(CLI::App& app, int& exit_code);        // cli_mapping.cpp
void AddTransformCommand(CLI::App& app, int& exit_code);   // cli_mapping.cpp
void AddMergeCommand(CLI::App& app, int& exit_code);       // cli_mapping.cpp

}  // namespace camrig::calib
