#include "capture/sync_report.h"

namespace camrig {

TimingFacts CollectTimingFacts(const Camera& camera, const EdgeSource& edges) {
  const StampConversion conversion = camera.stamp_conversion();
  TimingFacts facts;
  facts.stamps = DescribeConversion(conversion);
  facts.exposure_known = conversion.exposure_known();
  facts.edge_sequence_from_kernel = edges.kernel_sequence();
  return facts;
}

nlohmann::json TimingFactsJson(const TimingFacts& facts, std::uint64_t missed_edges) {
  nlohmann::json missed = facts.edge_sequence_from_kernel ? nlohmann::json(missed_edges)
                                                          : nlohmann::json(kMissedEdgesUndetectable);
  return {{"stamps", facts.stamps},
          {"exposure_known", facts.exposure_known},
          {"edge_sequence_from_kernel", facts.edge_sequence_from_kernel},
          {"missed_edges", missed}};
}

}  // namespace camrig
