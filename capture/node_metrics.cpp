#include "capture/node_metrics.h"

#include <cstdio>

#include "capture/control_request.h"

namespace camrig {

void LatencyHistogram::Observe(Nanos latency) {
  const double seconds = latency > 0 ? static_cast<double>(latency) / 1e9 : 0.0;
  for (std::size_t i = 0; i < kBoundsSeconds.size(); ++i) {
    if (seconds <= kBoundsSeconds[i]) {
      ++buckets_[i];
      break;
    }
  }
  ++count_;
  sum_seconds_ += seconds;
  if (seconds > max_seconds_) max_seconds_ = seconds;
}

std::uint64_t LatencyHistogram::cumulative(std::size_t i) const {
  std::uint64_t total = 0;
  for (std::size_t j = 0; j <= i && j < buckets_.size(); ++j) total += buckets_[j];
  return total;
}

namespace {

// Label values: camera ids and session names are [A-Za-z0-9._-] already; escaped anyway.
std::string Label(const std::string& value) {
  std::string out;
  for (const char c : EscapeForMessage(value, 64)) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

void Metric(std::string* out, const char* name, const char* type, const char* help, const std::string& labels,
            double value) {
  char line[256];
  std::snprintf(line, sizeof line, "# HELP %s %s\n# TYPE %s %s\n%s{%s} %.17g\n", name, help, name, type, name,
                labels.c_str(), value);
  *out += line;
}

}  // namespace

std::string RenderPrometheus(const NodeMetrics& m) {
  const std::string camera = "camera=\"" + Label(m.camera_id) + "\"";
  const auto d = [](std::uint64_t v) { return static_cast<double>(v); };
  std::string out;
  const CounterValues& c = m.counters;
  Metric(&out, "camrig_triggers_total", "counter", "Triggers accepted in this session.", camera,
         d(c.triggers));
  Metric(&out, "camrig_frames_saved_total", "counter", "Frames written to storage in this session.", camera,
         d(c.saved));
  Metric(&out, "camrig_frames_spooled_total", "counter", "Frames written to the local spool in this session.",
         camera, d(c.spooled));
  Metric(&out, "camrig_frames_dropped_total", "counter",
         "Frames lost in this session (queue full, write failed).", camera, d(c.dropped));
  Metric(&out, "camrig_edges_locked_out_total", "counter", "Edges ignored as relay bounce in this session.",
         camera, d(c.locked_out));
  Metric(&out, "camrig_edges_missed_total", "counter",
         "Edges the kernel lost (sequence gaps) in this session.", camera, d(c.missed_edges));
  Metric(&out, "camrig_triggers_failed_total", "counter",
         "Triggers whose frames did not arrive in this session.", camera, d(c.failed_triggers));
  Metric(&out, "camrig_sensor_drops_total", "counter",
         "Frames the sensor dropped (sequence gaps) in this session.", camera, d(c.sensor_drops));
  Metric(&out, "camrig_sessions_armed_total", "counter", "Sessions started since the node started.", camera,
         d(m.sessions_armed));
  Metric(&out, "camrig_camera_frames_total", "counter", "Frames received from the camera since start.",
         camera, d(m.frames_seen));
  Metric(&out, "camrig_camera_frame_rate_hz", "gauge", "Smoothed camera frame rate.", camera, m.frame_rate);
  Metric(&out, "camrig_writer_queue_frames", "gauge", "Frames waiting for the writer threads.", camera,
         d(m.queue_depth));
  Metric(&out, "camrig_spool_files", "gauge", "Files in the local spool.", camera, d(m.spool_files));
  Metric(&out, "camrig_spool_bytes", "gauge", "Bytes in the local spool.", camera, d(m.spool_bytes));
  Metric(&out, "camrig_storage_marker_present", "gauge", "1 if the storage marker file is seen.", camera,
         m.storage_marker ? 1 : 0);
  Metric(&out, "camrig_storage_writable", "gauge", "1 if the storage accepts writes.", camera,
         m.storage_writable ? 1 : 0);
  if (m.storage_free_bytes >= 0) {
    Metric(&out, "camrig_storage_free_bytes", "gauge", "Free bytes on the storage filesystem.", camera,
           m.storage_free_bytes);
  }
  Metric(&out, "camrig_uptime_seconds", "gauge", "Seconds since the node started.", camera, m.uptime_seconds);
  Metric(&out, "camrig_session_info", "gauge", "The armed session (always 1).",
         camera + ",session=\"" + Label(m.session) + "\"", 1);
  if (m.edge_latency != nullptr) {
    const LatencyHistogram& h = *m.edge_latency;
    out +=
        "# HELP camrig_edge_handling_latency_seconds From the edge's kernel timestamp to the loop handling "
        "it.\n";
    out += "# TYPE camrig_edge_handling_latency_seconds histogram\n";
    char line[256];
    for (std::size_t i = 0; i < LatencyHistogram::kBoundsSeconds.size(); ++i) {
      std::snprintf(line, sizeof line, "camrig_edge_handling_latency_seconds_bucket{%s,le=\"%g\"} %llu\n",
                    camera.c_str(), LatencyHistogram::kBoundsSeconds[i],
                    static_cast<unsigned long long>(h.cumulative(i)));
      out += line;
    }
    std::snprintf(line, sizeof line,
                  "camrig_edge_handling_latency_seconds_bucket{%s,le=\"+Inf\"} %llu\n"
                  "camrig_edge_handling_latency_seconds_sum{%s} %.9g\n"
                  "camrig_edge_handling_latency_seconds_count{%s} %llu\n",
                  camera.c_str(), static_cast<unsigned long long>(h.count()), camera.c_str(), h.sum_seconds(),
                  camera.c_str(), static_cast<unsigned long long>(h.count()));
    out += line;
  }
  return out;
}

}  // namespace camrig
