// Small vocabulary shared by the node daemon's parts: capture modes, image formats, counters.
#pragma once

#include <atomic>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string_view>

namespace camrig {

enum class CaptureMode { kStill, kBurst, kGate };
enum class ImageFormat { kPng, kTiff, kPgm };

constexpr std::string_view CaptureModeName(CaptureMode mode) {
  return mode == CaptureMode::kStill ? "still" : mode == CaptureMode::kBurst ? "burst" : "gate";
}
constexpr std::string_view ImageFormatExtension(ImageFormat format) {
  return format == ImageFormat::kPng ? "png" : format == ImageFormat::kTiff ? "tiff" : "pgm";
}

// A snapshot of the session counters (docs/contracts.md). failed_triggers: accepted edges whose
// frames did not (all) arrive in time.
struct CounterValues {
  std::uint64_t triggers = 0;
  std::uint64_t saved = 0;
  std::uint64_t spooled = 0;
  std::uint64_t dropped = 0;
  std::uint64_t locked_out = 0;
  std::uint64_t missed_edges = 0;
  std::uint64_t failed_triggers = 0;
  std::uint64_t sensor_drops = 0;

  bool operator==(const CounterValues&) const = default;
};

inline nlohmann::json CountersToJson(const CounterValues& c) {
  return {{"triggers", c.triggers},
          {"saved", c.saved},
          {"spooled", c.spooled},
          {"dropped", c.dropped},
          {"locked_out", c.locked_out},
          {"missed_edges", c.missed_edges},
          {"failed_triggers", c.failed_triggers},
          {"sensor_drops", c.sensor_drops}};
}

// The live counters: the poll loop counts triggers and losses, the writer threads count saves.
struct NodeCounters {
  std::atomic<std::uint64_t> triggers{0};
  std::atomic<std::uint64_t> saved{0};
  std::atomic<std::uint64_t> spooled{0};
  std::atomic<std::uint64_t> dropped{0};
  std::atomic<std::uint64_t> locked_out{0};
  std::atomic<std::uint64_t> missed_edges{0};
  std::atomic<std::uint64_t> failed_triggers{0};
  std::atomic<std::uint64_t> sensor_drops{0};

  CounterValues Snapshot() const {
    return {triggers.load(),   saved.load(),        spooled.load(),         dropped.load(),
            locked_out.load(), missed_edges.load(), failed_triggers.load(), sensor_drops.load()};
  }
  void Reset() {
    for (auto* c : {&triggers, &saved, &spooled, &dropped, &locked_out, &missed_edges, &failed_triggers,
                    &sensor_drops}) {
      c->store(0);
    }
  }
};

}  // namespace camrig
