// GET /metrics: the node's counters, gauges and trigger-handling latency in the Prometheus text
// exposition format (version 0.0.4). Rendered by the poll loop from its own state (a few hundred
// bytes of text, no I/O).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "capture/capture_types.h"
#include "common/clock.h"

namespace camrig {

// Latency from an edge's kernel timestamp to the loop handling it: how late the loop is. Fixed
// buckets, so observing never allocates.
class LatencyHistogram {
 public:
  static constexpr std::array<double, 12> kBoundsSeconds = {0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005,
                                                            0.01,   0.02,   0.05,   0.1,   0.25,  1.0};
  void Observe(Nanos latency);
  std::uint64_t count() const { return count_; }
  double sum_seconds() const { return sum_seconds_; }
  double max_seconds() const { return max_seconds_; }
  // Cumulative count of observations <= kBoundsSeconds[i].
  std::uint64_t cumulative(std::size_t i) const;

 private:
  std::array<std::uint64_t, kBoundsSeconds.size()> buckets_{};
  std::uint64_t count_ = 0;
  double sum_seconds_ = 0;
  double max_seconds_ = 0;
};

struct NodeMetrics {
  std::string camera_id;
  std::string session;
  CounterValues counters;  // of the current session (reset when a session is armed)
  std::uint64_t sessions_armed = 0;
  std::uint64_t frames_seen = 0;
  double frame_rate = 0;
  std::size_t queue_depth = 0;
  std::uint64_t spool_files = 0;
  std::uint64_t spool_bytes = 0;
  bool storage_marker = false;
  bool storage_writable = false;
  double storage_free_bytes = -1;  // < 0: unknown
  double uptime_seconds = 0;
  const LatencyHistogram* edge_latency = nullptr;
};

std::string RenderPrometheus(const NodeMetrics& metrics);

}  // namespace camrig
