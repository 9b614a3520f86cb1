// Logging through spdlog: one line per event, to stderr (journald adds its own timestamps when run
// under systemd, so the pattern omits them there).
#pragma once

#include <spdlog/spdlog.h>

#include <string_view>

namespace camrig {

// level: "trace".."off". Under systemd (JOURNAL_STREAM set) the timestamp is left to journald.
void InitLogging(std::string_view program, std::string_view level = "info");

}  // namespace camrig
