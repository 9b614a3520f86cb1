// `camrig-node --check-config`: beyond parsing, is everything the config names actually there?
#pragma once

#include <string>
#include <vector>

#include "capture/node_config.h"

namespace camrig {

// One line per problem ("storage: marker /mnt/camrig/.camrig-storage is missing (share not mounted?)");
// empty when the node can start. Opens (and closes) the trigger input and the camera.
std::vector<std::string> CheckNodeEnvironment(const NodeConfig& config);

}  // namespace camrig
