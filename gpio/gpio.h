// GPIO behind two narrow interfaces: an EdgeSource the node daemon polls for trigger edges, and an
// OutputLine the master drives. Backends: libgpiod (real hardware, API 1.6 or 2.x chosen at build
// time) and the fake bus (processes meeting in a "junction box" directory; see fake_bus.h).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/clock.h"
#include "common/status.h"
#include "common/yaml_reader.h"

namespace camrig {

enum class Edge { kRising, kFalling };

// One level change on an input line, as the kernel reports it.
struct EdgeEvent {
  Edge edge = Edge::kRising;
  Nanos timestamp = 0;         // CLOCK_MONOTONIC at the edge (kernel-stamped, or the master's drive time)
  std::uint64_t sequence = 0;  // per-line sequence from the source: a gap means edges were missed
};

enum class EdgeSelect { kRising, kFalling, kBoth };
enum class LineBias { kAsIs, kDisabled, kPullUp, kPullDown };

// Where an input or output line is and how to open it. Parsed from a `trigger:` or `output:` section.
struct LineConfig {
  std::string backend = "fake";  // "fake" | "gpiod"
  // fake: the junction-box directory shared by the master and the nodes.
  std::string bus_path = "/run/camrig/bus";
  // gpiod: chip by path (/dev/gpiochip4), name (gpiochip4) or label (pinctrl-rp1); empty = search all.
  std::string chip;
  // Line by name (GPIO17) or offset ("17").
  std::string line = "trigger";
  EdgeSelect edge = EdgeSelect::kRising;  // inputs only: which edges are reported
  LineBias bias = LineBias::kAsIs;
  bool active_low = false;
  std::string consumer = "camrig";
};

// Reads `node` (e.g. the node config's `trigger:` mapping) into *out; errors name file:line: key.
// Keys: backend, bus_path, chip, line, edge (inputs only), bias, active_low, consumer. Keys absent from
// `node` keep the value *out already has, so callers can preset their own defaults.
Status ParseLineConfig(const YamlNode& node, bool is_input, LineConfig* out);

// The backends this build offers, for messages ("fake, gpiod").
std::vector<std::string> GpioBackends();
// Which libgpiod API generation the gpiod backend was built against ("1.6.3", "2.1.3"; "" if none).
std::string GpiodVersion();

class EdgeSource {
 public:
  virtual ~EdgeSource() = default;
  // Becomes readable (POLLIN) when events are pending. Owned by the source.
  virtual int fd() const = 0;
  // Drains pending events without blocking; appends to *out in order.
  virtual Status ReadEvents(std::vector<EdgeEvent>* out) = 0;
  // The line's current logical level (true = high/active).
  virtual Expected<bool> Level() = 0;
  // True when EdgeEvent::sequence comes from the kernel (or the fake bus), so a gap proves missed edges.
  // False (libgpiod 1.x: uAPI v1 events carry no sequence number) means the numbers are counted here
  // and missed edges cannot be detected: status and verify say so instead of reporting 0.
  virtual bool kernel_sequence() const = 0;
  virtual std::string Describe() const = 0;
};

// The sentence status, manifests and verify use for sources without kernel sequence numbers.
inline constexpr const char* kMissedEdgesUndetectable = "missed edges cannot be detected with this backend";

class OutputLine {
 public:
  virtual ~OutputLine() = default;
  // Drives the line and returns the CLOCK_MONOTONIC time at which the level was set.
  virtual Expected<Nanos> Drive(bool high) = 0;
  virtual std::string Describe() const = 0;
};

Expected<std::unique_ptr<EdgeSource>> OpenEdgeSource(const LineConfig& config);
Expected<std::unique_ptr<OutputLine>> OpenOutputLine(const LineConfig& config);

// Repeated edges within `lockout` of the last accepted edge are counted and ignored: a relay contact
// bounces, and kernel debouncing would delay the timestamps we rely on.
class LockoutFilter {
 public:
  explicit LockoutFilter(Nanos lockout) : lockout_(lockout) {}
  // True if the edge is accepted. Every event, accepted or not, is checked for a sequence gap; a
  // sequence that goes backwards (the source was reopened) restarts the gap count from it.
  bool Accept(const EdgeEvent& event);
  std::uint64_t locked_out() const { return locked_out_; }
  // Edges the source reported missing (sequence gaps) since the first event.
  std::uint64_t missed() const { return missed_; }

 private:
  Nanos lockout_;
  bool have_last_ = false;
  Nanos last_accepted_ = 0;
  bool have_sequence_ = false;
  std::uint64_t last_sequence_ = 0;
  std::uint64_t locked_out_ = 0;
  std::uint64_t missed_ = 0;
};

}  // namespace camrig
