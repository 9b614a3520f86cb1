// Where a camera.yaml / pose.yaml came from: when, which camrig, which board, which images (with their
// SHA-256) and which options — so that a result found on a disk months later can be traced and redone.
// Written as a `provenance:` mapping at the end of the file and read back by the same code.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "board/charuco_board.h"
#include "common/status.h"
#include "common/yaml_reader.h"

namespace camrig::calib {

struct Provenance {
  std::string created_utc;     // ISO 8601, e.g. 2026-12-17T08:40:00Z
  std::string camrig_version;  // the project version camrig-calib was built as
  std::string command;         // "intrinsics", "pose"
  std::string board;           // one line: squares, sizes, dictionary
  struct Input {
    std::string path, sha256;
  };
  std::vector<Input> inputs;
  std::vector<std::pair<std::string, std::string>> options;  // option name -> value, as given
};

// Date (now, UTC), version and command filled in.
Provenance NewProvenance(const std::string& command, const CharucoBoardSpec& board);

// The `provenance:` block, YAML text ending in a newline (a top-level key).
std::string ProvenanceYaml(const Provenance& provenance);

// Reads the mapping under `provenance`.
Expected<Provenance> ReadProvenance(const YamlNode& node);

}  // namespace camrig::calib
