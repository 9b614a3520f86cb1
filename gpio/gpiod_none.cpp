// Built when pkg-config found no libgpiod: the gpiod backend exists in configs but cannot open lines.
#include "gpio/gpiod_backend.h"

namespace camrig {
namespace {

Error NoGpiod() {
  return Error(Errc::kUnavailable,
               "the gpiod backend is not available: camrig was built without libgpiod (install libgpiod-dev "
               "and rebuild), or use backend: fake");
}

}  // namespace

std::string GpiodBackendVersion() {
  return "";
}
Expected<std::unique_ptr<EdgeSource>> OpenGpiodEdgeSource(const LineConfig&) {
  return NoGpiod();
}
Expected<std::unique_ptr<OutputLine>> OpenGpiodOutputLine(const LineConfig&) {
  return NoGpiod();
}

}  // namespace camrig
