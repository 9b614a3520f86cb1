#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <charconv>

#include "gpio/gpiod_backend.h"

namespace camrig::gpiod_detail {
namespace {

bool AllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

// gpiochipN -> N, for ordering; other names sort last.
unsigned ChipNumber(const std::string& path) {
  const std::string name = path.substr(path.rfind('/') + 1);
  unsigned n = ~0u;
  const char* digits = name.c_str() + std::string_view("gpiochip").size();
  std::from_chars(digits, name.c_str() + name.size(), n);
  return n;
}

std::string NoChipsMessage(const std::string& dev_dir) {
  return "no GPIO chips on this machine (no " + dev_dir +
         "/gpiochip* character devices): on a Raspberry Pi check that the kernel's GPIO driver is loaded "
         "and the device is visible here (containers need it passed in); without hardware use backend: fake";
}

}  // namespace

std::vector<std::string> ListChipPaths(const std::string& dev_dir) {
  std::vector<std::string> paths;
  DIR* d = ::opendir(dev_dir.c_str());
  if (d == nullptr) return paths;
  while (const dirent* entry = ::readdir(d)) {
    const std::string name = entry->d_name;
    if (name.rfind("gpiochip", 0) != 0) continue;
    const std::string path = dev_dir + "/" + name;
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && S_ISCHR(st.st_mode)) paths.push_back(path);
  }
  ::closedir(d);
  std::sort(paths.begin(), paths.end(),
            [](const std::string& a, const std::string& b) { return ChipNumber(a) < ChipNumber(b); });
  return paths;
}

std::string DescribeChips(const std::vector<ChipInfo>& chips) {
  if (chips.empty()) return "none";
  std::string out;
  for (const auto& chip : chips) {
    if (!out.empty()) out += ", ";
    out += chip.name + " [" + chip.label + "] (" + std::to_string(chip.num_lines) + " lines)";
  }
  return out;
}

Expected<LineLocation> LocateLine(const LineConfig& config, const ChipOps& ops, const std::string& dev_dir) {
  const std::vector<std::string> paths = ListChipPaths(dev_dir);
  std::vector<ChipInfo> all;
  for (const auto& path : paths) {
    auto info = ops.probe(path);
    if (!info.ok()) return std::move(info).error();
    all.push_back(std::move(info).value());
  }
  const std::string where = config.chip.empty() ? std::string("any chip") : "chip '" + config.chip + "'";

  // The chips the line may be on.
  std::vector<ChipInfo> candidates;
  if (config.chip.empty()) {
    if (all.empty()) return Error(Errc::kNotFound, NoChipsMessage(dev_dir));
    candidates = all;
  } else {
    for (const auto& chip : all) {
      if (chip.path == config.chip || chip.name == config.chip || chip.label == config.chip) {
        candidates.push_back(chip);
      }
    }
    if (candidates.empty() && !config.chip.empty() && config.chip[0] == '/') {
      // A chip outside dev_dir (a udev symlink such as /dev/gpiochip-trigger) is opened as given.
      struct stat st {};
      if (::stat(config.chip.c_str(), &st) == 0) {
        auto info = ops.probe(config.chip);
        if (!info.ok()) return std::move(info).error();
        candidates.push_back(std::move(info).value());
      }
    }
    if (candidates.empty()) {
      if (all.empty())
        return Error(Errc::kNotFound, "GPIO chip '" + config.chip + "': " + NoChipsMessage(dev_dir));
      return Error(Errc::kNotFound,
                   "GPIO chip '" + config.chip +
                       "' not found (by path, name or label); chips here: " + DescribeChips(all));
    }
  }

  if (AllDigits(config.line)) {
    if (candidates.size() > 1) {
      return Error(Errc::kInvalidArgument, "GPIO line offset " + config.line + " on " + where +
                                               " is ambiguous: set chip (chips here: " + DescribeChips(all) +
                                               ")");
    }
    unsigned offset = 0;
    const auto [end, ec] =
        std::from_chars(config.line.data(), config.line.data() + config.line.size(), offset);
    const ChipInfo& chip = candidates.front();
    if (ec != std::errc() || end != config.line.data() + config.line.size() || offset >= chip.num_lines) {
      return Error(Errc::kNotFound, "GPIO line offset " + config.line + " is out of range on " + chip.name +
                                        " [" + chip.label + "] (" + std::to_string(chip.num_lines) +
                                        " lines)");
    }
    return LineLocation{chip, offset};
  }

  for (const auto& chip : candidates) {
    auto offset = ops.find_line(chip.path, config.line);
    if (!offset.ok()) return std::move(offset).error();
    if (offset->has_value()) return LineLocation{chip, **offset};
  }
  return Error(Errc::kNotFound, "GPIO line '" + config.line + "' not found on " + where +
                                    "; chips here: " + DescribeChips(all));
}

}  // namespace camrig::gpiod_detail
