// The node's timing and sync facts for status, manifests and sidecars, in one place so the daemon's
// JSON stays one line per section and verify reads what was written here (docs/sync.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "camera/camera.h"
#include "gpio/gpio.h"

namespace camrig {

// What the backends say about their stamps: which conversion applies, whether the exposure times are
// known (else sync is not claimed), whether missed edges are detectable.
struct TimingFacts {
  std::string stamps;  // DescribeConversion of the camera's conversion
  bool exposure_known = false;
  bool edge_sequence_from_kernel = false;
};
TimingFacts CollectTimingFacts(const Camera& camera, const EdgeSource& edges);

// {"stamps", "exposure_known", "edge_sequence_from_kernel", "missed_edges"}: missed_edges is the count,
// or kMissedEdgesUndetectable where the edge source has no kernel sequence numbers.
nlohmann::json TimingFactsJson(const TimingFacts& facts, std::uint64_t missed_edges);

}  // namespace camrig
