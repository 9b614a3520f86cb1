// The libgpiod backend: line lookup (with scripted chips), the error on a machine without GPIO chips,
// and edges and output on a gpio-sim chip when the kernel offers one.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include "gpio/gpio.h"
#include "gpio/gpiod_backend.h"

#ifndef CAMRIG_GPIOD_API
#error "tests/gpio/CMakeLists.txt defines CAMRIG_GPIOD_API"
#endif

namespace camrig {
namespace {

using gpiod_detail::ChipInfo;
using gpiod_detail::ChipOps;
using gpiod_detail::LocateLine;

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// A /dev of scripted chips: character-device nodes (so that the directory scan finds them) whose
// contents the ChipOps below describe, laid out like a Raspberry Pi 5.
class LocateLineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dev_ = "/tmp/crg-dev-" + std::to_string(::getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::create_directories(dev_);
    for (const auto& [name, chip] : chips_) {
      const std::string path = dev_ + "/" + name;
      if (::mknod(path.c_str(), S_IFCHR | 0600, ::makedev(1, 3)) != 0) {
        GTEST_SKIP() << "cannot create device nodes here (" << std::strerror(errno) << "): needs root";
      }
    }
    ops_.probe = [this](const std::string& path) -> Expected<ChipInfo> {
      const std::string name = path.substr(path.rfind('/') + 1);
      const auto it = chips_.find(name);
      if (it == chips_.end()) return Error(Errc::kNotFound, "no such chip " + path);
      return ChipInfo{path, name, it->second.label, it->second.num_lines};
    };
    ops_.find_line = [this](const std::string& path,
                            const std::string& line) -> Expected<std::optional<unsigned>> {
      const auto& names = chips_.at(path.substr(path.rfind('/') + 1)).lines;
      const auto it = names.find(line);
      if (it == names.end()) return std::optional<unsigned>();
      return std::optional<unsigned>(it->second);
    };
  }
  void TearDown() override { std::filesystem::remove_all(dev_); }

  Expected<gpiod_detail::LineLocation> Locate(const std::string& chip, const std::string& line) {
    LineConfig config;
    config.backend = "gpiod";
    config.chip = chip;
    config.line = line;
    return LocateLine(config, ops_, dev_);
  }

  struct ScriptedChip {
    std::string label;
    unsigned num_lines;
    std::map<std::string, unsigned> lines;
  };
  // Pi 5: the RP1's header pins are on gpiochip4 (label pinctrl-rp1), after the SoC's own chips.
  std::map<std::string, ScriptedChip> chips_{
      {"gpiochip0", {"gpio-brcmstb@107d508500", 32, {{"PWR_GPIO", 5}}}},
      {"gpiochip1", {"gpio-brcmstb@107d508520", 4, {}}},
      {"gpiochip4", {"pinctrl-rp1", 54, {{"GPIO17", 17}, {"GPIO27", 27}}}},
      {"gpiochip10", {"gpio-sim-other", 8, {{"GPIO17", 3}}}},
  };
  std::string dev_;
  ChipOps ops_;
};

TEST_F(LocateLineTest, ListsChipsInNumericOrder) {
  const auto paths = gpiod_detail::ListChipPaths(dev_);
  ASSERT_EQ(paths.size(), 4u);
  EXPECT_EQ(paths[0], dev_ + "/gpiochip0");
  EXPECT_EQ(paths[2], dev_ + "/gpiochip4");
  EXPECT_EQ(paths[3], dev_ + "/gpiochip10");
}

TEST_F(LocateLineTest, FindsALineByNameOnAChipByLabel) {
  const auto where = Locate("pinctrl-rp1", "GPIO17");
  ASSERT_TRUE(where.ok()) << where.error().message();
  EXPECT_EQ(where->chip.name, "gpiochip4");
  EXPECT_EQ(where->offset, 17u);
}

TEST_F(LocateLineTest, ChipByPathOrName) {
  for (const std::string& chip : {dev_ + "/gpiochip10", std::string("gpiochip10")}) {
    const auto where = Locate(chip, "GPIO17");
    ASSERT_TRUE(where.ok()) << where.error().message();
    EXPECT_EQ(where->chip.label, "gpio-sim-other");
    EXPECT_EQ(where->offset, 3u);
  }
}

TEST_F(LocateLineTest, WithoutAChipTheFirstChipWithTheNameWins) {
  const auto where = Locate("", "GPIO27");
  ASSERT_TRUE(where.ok()) << where.error().message();
  EXPECT_EQ(where->chip.name, "gpiochip4");
  EXPECT_EQ(where->offset, 27u);
  const auto first = Locate("", "GPIO17");
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->chip.name, "gpiochip4") << "chip order is numeric: gpiochip4 before gpiochip10";
}

TEST_F(LocateLineTest, LineByOffset) {
  const auto where = Locate("pinctrl-rp1", "22");
  ASSERT_TRUE(where.ok()) << where.error().message();
  EXPECT_EQ(where->offset, 22u);
  const auto out_of_range = Locate("gpiochip1", "4");
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_TRUE(Contains(out_of_range.error().message(), "out of range")) << out_of_range.error().message();
  const auto ambiguous = Locate("", "17");
  ASSERT_FALSE(ambiguous.ok());
  EXPECT_TRUE(Contains(ambiguous.error().message(), "set chip")) << ambiguous.error().message();
}

TEST_F(LocateLineTest, MissingLineListsChipsAndLabels) {
  const auto where = Locate("", "GPIO99");
  ASSERT_FALSE(where.ok());
  EXPECT_EQ(where.error().code(), Errc::kNotFound);
  const std::string& message = where.error().message();
  EXPECT_TRUE(Contains(message, "'GPIO99'")) << message;
  EXPECT_TRUE(Contains(message, "gpiochip4 [pinctrl-rp1] (54 lines)")) << message;
  EXPECT_TRUE(Contains(message, "gpiochip0 [gpio-brcmstb@107d508500]")) << message;
}

TEST_F(LocateLineTest, MissingChipListsChipsAndLabels) {
  // A Pi 4 config (gpiochip0 = pinctrl-bcm2711) on this Pi 5.
  const auto where = Locate("pinctrl-bcm2711", "GPIO17");
  ASSERT_FALSE(where.ok());
  EXPECT_EQ(where.error().code(), Errc::kNotFound);
  EXPECT_TRUE(Contains(where.error().message(), "'pinctrl-bcm2711' not found")) << where.error().message();
  EXPECT_TRUE(Contains(where.error().message(), "gpiochip4 [pinctrl-rp1]")) << where.error().message();
}

TEST_F(LocateLineTest, NoChipsAtAll) {
  const std::string empty = dev_ + "/empty";
  std::filesystem::create_directories(empty);
  LineConfig config;
  config.line = "GPIO17";
  const auto where = LocateLine(config, ops_, empty);
  ASSERT_FALSE(where.ok());
  EXPECT_EQ(where.error().code(), Errc::kNotFound);
  EXPECT_TRUE(Contains(where.error().message(), "no GPIO chips")) << where.error().message();
}

// This machine's real /dev through the real libgpiod.
TEST(GpiodBackendTest, NoChipsGivesAClearError) {
  if (CAMRIG_GPIOD_API == 0) {
    LineConfig config;
    config.backend = "gpiod";
    const auto source = OpenEdgeSource(config);
    ASSERT_FALSE(source.ok());
    EXPECT_EQ(source.error().code(), Errc::kUnavailable);
    EXPECT_TRUE(Contains(source.error().message(), "without libgpiod")) << source.error().message();
    return;
  }
  if (!gpiod_detail::ListChipPaths().empty()) GTEST_SKIP() << "this machine has GPIO chips";
  LineConfig config;
  config.backend = "gpiod";
  config.line = "GPIO17";
  const auto source = OpenEdgeSource(config);
  ASSERT_FALSE(source.ok());
  EXPECT_EQ(source.error().code(), Errc::kNotFound);
  EXPECT_TRUE(Contains(source.error().message(), "no GPIO chips")) << source.error().message();
  EXPECT_TRUE(Contains(source.error().message(), "backend: fake")) << source.error().message();
  const auto output = OpenOutputLine(config);
  ASSERT_FALSE(output.ok());
  EXPECT_EQ(output.error().code(), Errc::kNotFound);
}

TEST(GpiodBackendTest, ReportsTheApiGenerationItWasBuiltWith) {
  const std::string version = GpiodVersion();
  if (CAMRIG_GPIOD_API == 0) {
    EXPECT_TRUE(version.empty());
  } else {
    ASSERT_FALSE(version.empty());
    EXPECT_EQ(version[0], CAMRIG_GPIOD_API == 1 ? '1' : '2') << version;
  }
}

// A simulated chip from the kernel's gpio-sim (configfs), torn down afterwards.
class GpioSimChip {
 public:
  static constexpr const char* kConfigfs = "/sys/kernel/config/gpio-sim";

  // Returns an empty string when the chip is up, else why not.
  std::string Create(const std::string& label) {
    root_ = std::string(kConfigfs) + "/camrig-" + std::to_string(::getpid());
    if (::mkdir(root_.c_str(), 0755) != 0) return "mkdir " + root_ + ": " + std::strerror(errno);
    created_ = true;
    const std::string bank = root_ + "/gpio-bank0";
    if (::mkdir(bank.c_str(), 0755) != 0) return "mkdir " + bank + ": " + std::strerror(errno);
    if (!Write(bank + "/num_lines", "8") || !Write(bank + "/label", label)) return "configuring " + bank;
    const std::string line = bank + "/line3";
    if (::mkdir(line.c_str(), 0755) != 0 || !Write(line + "/name", "GPIO17")) return "naming line 3";
    if (!Write(root_ + "/live", "1")) return "bringing " + root_ + " live";
    live_ = true;
    chip_name_ = Read(bank + "/chip_name");
    sysfs_ = "/sys/devices/platform/" + Read(root_ + "/dev_name") + "/" + chip_name_;
    return chip_name_.empty() ? "no chip_name" : "";
  }

  ~GpioSimChip() {
    if (live_) Write(root_ + "/live", "0");
    if (created_) {
      ::rmdir((root_ + "/gpio-bank0/line3").c_str());
      ::rmdir((root_ + "/gpio-bank0").c_str());
      ::rmdir(root_.c_str());
    }
  }

  const std::string& chip_name() const { return chip_name_; }
  // Pulls an input the way an external signal would.
  bool Pull(unsigned offset, bool up) {
    return Write(sysfs_ + "/sim_gpio" + std::to_string(offset) + "/pull", up ? "pull-up" : "pull-down");
  }
  // What an output line is driving.
  std::string Value(unsigned offset) {
    return Read(sysfs_ + "/sim_gpio" + std::to_string(offset) + "/value");
  }

 private:
  static bool Write(const std::string& path, const std::string& value) {
    std::ofstream out(path);
    out << value;
    out.flush();
    return static_cast<bool>(out);
  }
  static std::string Read(const std::string& path) {
    std::ifstream in(path);
    std::string value;
    std::getline(in, value);
    return value;
  }
  std::string root_;
  std::string chip_name_;
  std::string sysfs_;
  bool created_ = false;
  bool live_ = false;
};

std::vector<EdgeEvent> WaitForEvents(EdgeSource& source, std::size_t count) {
  std::vector<EdgeEvent> events;
  const Nanos deadline = MonotonicNow() + 5 * kNanosPerSecond;
  while (events.size() < count && MonotonicNow() < deadline) {
    pollfd pfd{source.fd(), POLLIN, 0};
    if (::poll(&pfd, 1, 100) > 0) {
      EXPECT_TRUE(source.ReadEvents(&events).ok());
    }
  }
  return events;
}

TEST(GpioSimTest, EdgesAndOutputOnASimulatedChip) {
  if (CAMRIG_GPIOD_API == 0) GTEST_SKIP() << "built without libgpiod";
  struct stat st {};
  if (::stat(GpioSimChip::kConfigfs, &st) != 0) {
    GTEST_SKIP() << GpioSimChip::kConfigfs
                 << " is absent: no gpio-sim here (modprobe gpio-sim, with configfs "
                 << "mounted, to run this test)";
  }
  GpioSimChip sim;
  const std::string label = "camrig-sim-" + std::to_string(::getpid());
  const std::string why = sim.Create(label);
  ASSERT_TRUE(why.empty()) << why;

  LineConfig input;
  input.backend = "gpiod";
  input.chip = label;  // found by label, as pinctrl-rp1 is on a Pi 5
  input.line = "GPIO17";
  input.edge = EdgeSelect::kBoth;
  ASSERT_TRUE(sim.Pull(3, false));
  auto source = OpenEdgeSource(input);
  ASSERT_TRUE(source.ok()) << source.error().message();
  EXPECT_FALSE(*(*source)->Level());

  const Nanos before = MonotonicNow();
  ASSERT_TRUE(sim.Pull(3, true));
  ASSERT_TRUE(sim.Pull(3, false));
  const Nanos after = MonotonicNow();
  const std::vector<EdgeEvent> events = WaitForEvents(**source, 2);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].edge, Edge::kRising);
  EXPECT_EQ(events[1].edge, Edge::kFalling);
  for (const auto& e : events) {
    EXPECT_GE(e.timestamp, before) << "kernel timestamps must be CLOCK_MONOTONIC";
    EXPECT_LE(e.timestamp, after);
  }
  EXPECT_EQ(events[0].sequence, 1u);
  EXPECT_EQ(events[1].sequence, 2u);

  LineConfig output;
  output.backend = "gpiod";
  output.chip = sim.chip_name();
  output.line = "5";
  auto line = OpenOutputLine(output);
  ASSERT_TRUE(line.ok()) << line.error().message();
  EXPECT_EQ(sim.Value(5), "0");
  ASSERT_TRUE((*line)->Drive(true).ok());
  EXPECT_EQ(sim.Value(5), "1");
  ASSERT_TRUE((*line)->Drive(false).ok());
  EXPECT_EQ(sim.Value(5), "0");

  // The line is taken: a second request is refused with a reason.
  auto again = OpenEdgeSource(input);
  ASSERT_FALSE(again.ok());
  EXPECT_TRUE(Contains(again.error().message(), "already requested")) << again.error().message();
}

}  // namespace
}  // namespace camrig
