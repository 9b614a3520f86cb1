#include "gpio/gpio.h"

#include "gpio/fake_bus.h"
#include "gpio/gpiod_backend.h"

namespace camrig {
namespace {

std::string JoinBackends() {
  std::string list;
  for (const auto& name : GpioBackends()) list += (list.empty() ? "" : ", ") + name;
  return list;
}

Error UnknownBackend(const std::string& backend) {
  return Error(Errc::kInvalidArgument,
               "unknown GPIO backend '" + backend + "' (backends: " + JoinBackends() + ")");
}

}  // namespace

std::vector<std::string> GpioBackends() {
  return {"fake", "gpiod"};
}

std::string GpiodVersion() {
  return GpiodBackendVersion();
}

Status ParseLineConfig(const YamlNode& node, bool is_input, LineConfig* out) {
  if (is_input) {
    CAMRIG_RETURN_IF_ERROR(node.CheckKnownKeys(
        {"backend", "bus_path", "chip", "line", "edge", "bias", "active_low", "consumer"}));
  } else {
    // An output has no edge detection: an `edge:` here is a mistake, not something to ignore.
    CAMRIG_RETURN_IF_ERROR(
        node.CheckKnownKeys({"backend", "bus_path", "chip", "line", "bias", "active_low", "consumer"}));
  }
  LineConfig config = *out;
  CAMRIG_RETURN_IF_ERROR(node.GetChoice("backend", GpioBackends(), &config.backend, false));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("bus_path", &config.bus_path));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("chip", &config.chip));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("line", &config.line));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("active_low", &config.active_low));
  CAMRIG_RETURN_IF_ERROR(node.GetOptional("consumer", &config.consumer));

  if (node.Has("edge")) {
    std::string edge;
    CAMRIG_RETURN_IF_ERROR(node.GetChoice("edge", {"rising", "falling", "both"}, &edge, true));
    config.edge = edge == "rising"    ? EdgeSelect::kRising
                  : edge == "falling" ? EdgeSelect::kFalling
                                      : EdgeSelect::kBoth;
  }
  if (node.Has("bias")) {
    std::string bias;
    CAMRIG_RETURN_IF_ERROR(
        node.GetChoice("bias", {"as-is", "disabled", "pull-up", "pull-down"}, &bias, true));
    config.bias = bias == "as-is"      ? LineBias::kAsIs
                  : bias == "disabled" ? LineBias::kDisabled
                  : bias == "pull-up"  ? LineBias::kPullUp
                                       : LineBias::kPullDown;
  }

  if (config.line.empty())
    return node.ErrorAt("line", "expected a line name (GPIO17) or offset (17), got ''");
  if (config.consumer.empty()) return node.ErrorAt("consumer", "expected a non-empty consumer name");
  if (config.backend == "fake") {
    if (config.bus_path.empty())
      return node.ErrorAt("bus_path", "expected the junction-box directory, got ''");
    if (const Status valid = ValidateFakeLineName(config.line); !valid.ok()) {
      return node.ErrorAt(node.Has("line") ? "line" : "", valid.error().message());
    }
  }
  *out = std::move(config);
  return OkStatus();
}

Expected<std::unique_ptr<EdgeSource>> OpenEdgeSource(const LineConfig& config) {
  if (config.backend == "fake") return OpenFakeEdgeSource(config);
  if (config.backend == "gpiod") return OpenGpiodEdgeSource(config);
  return UnknownBackend(config.backend);
}

Expected<std::unique_ptr<OutputLine>> OpenOutputLine(const LineConfig& config) {
  if (config.backend == "fake") return OpenFakeOutputLine(config);
  if (config.backend == "gpiod") return OpenGpiodOutputLine(config);
  return UnknownBackend(config.backend);
}

bool LockoutFilter::Accept(const EdgeEvent& event) {
  if (have_sequence_ && event.sequence > last_sequence_) missed_ += event.sequence - last_sequence_ - 1;
  have_sequence_ = true;
  last_sequence_ = event.sequence;

  if (have_last_ && event.timestamp >= last_accepted_ && event.timestamp - last_accepted_ < lockout_) {
    ++locked_out_;
    return false;
  }
  have_last_ = true;
  last_accepted_ = event.timestamp;
  return true;
}

}  // namespace camrig
