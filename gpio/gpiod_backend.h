// The libgpiod backend, for real GPIO chips. Exactly one of gpiod_v1.cpp (libgpiod 1.6, uAPI v1) and
// gpiod_v2.cpp (libgpiod 2.x, uAPI v2) is compiled, chosen from pkg-config's libgpiod version; without
// libgpiod, gpiod_none.cpp makes these return errors that say so.
// gpiod_locate.cpp is always built: it needs only the ChipOps primitives, so it is tested without hardware.
//
// Finding a line is the same in both generations (gpiod_locate.cpp); only the primitives differ.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/status.h"
#include "gpio/gpio.h"

namespace camrig {

Expected<std::unique_ptr<EdgeSource>> OpenGpiodEdgeSource(const LineConfig& config);
Expected<std::unique_ptr<OutputLine>> OpenGpiodOutputLine(const LineConfig& config);
std::string GpiodBackendVersion();

namespace gpiod_detail {

struct ChipInfo {
  std::string path;   // /dev/gpiochip4
  std::string name;   // gpiochip4
  std::string label;  // pinctrl-rp1
  unsigned num_lines = 0;
};

// Where a configured line is.
struct LineLocation {
  ChipInfo chip;
  unsigned offset = 0;
};

// The primitives a libgpiod generation provides to LocateLine.
struct ChipOps {
  std::function<Expected<ChipInfo>(const std::string& path)> probe;
  // The offset of the line called `name` on the chip, or nullopt if the chip has no such line.
  std::function<Expected<std::optional<unsigned>>(const std::string& path, const std::string& name)>
      find_line;
};

// GPIO character devices in /dev, in chip-number order.
std::vector<std::string> ListChipPaths(const std::string& dev_dir = "/dev");

// "gpiochip0 [pinctrl-bcm2711] (58 lines), gpiochip1 [raspberrypi-exp-gpio] (8 lines)" or "none".
std::string DescribeChips(const std::vector<ChipInfo>& chips);

// Resolves config.chip (path, name, label or empty for all chips) and config.line (name, or an offset
// given as digits) to one line. Errors list the chips and labels that exist.
Expected<LineLocation> LocateLine(const LineConfig& config, const ChipOps& ops,
                                  const std::string& dev_dir = "/dev");

}  // namespace gpiod_detail
}  // namespace camrig
