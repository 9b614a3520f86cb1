// Ctrl-C and SIGTERM for the CLI: the handler only sets a flag (and interrupts sleeps, being installed
// without SA_RESTART); the trigger loop and the demo's supervisor check it and clean up themselves, so
// the line is left low and child processes are stopped.
#pragma once

#include <atomic>

namespace camrig {

// Installs the SIGINT/SIGTERM handlers (idempotent) and returns the flag they set.
const std::atomic<bool>* InstallStopHandlers();
bool StopRequested();

}  // namespace camrig
