// One version for every binary (camrig, camrig-node, camrig-master, camrig-calib) and what they
// write: the project version and, when built from a git checkout, `git describe` of it, e.g.
// "0.1.0 (git 9205f65-dirty)". Generated at build time (cmake/CamrigVersionFile.cmake).
#pragma once

#include <string>

namespace camrig {

// "0.1.0 (git DESCRIPTION)", or "0.1.0" when not built from git.
const std::string& VersionString();
// "0.1.0".
const std::string& ProjectVersion();

}  // namespace camrig
