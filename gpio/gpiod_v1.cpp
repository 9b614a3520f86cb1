// libgpiod 1.6 (Debian 12, Raspberry Pi OS bookworm), over the kernel's GPIO uAPI v1.
//
// uAPI v1 edge events carry a CLOCK_MONOTONIC timestamp (kernel >= 5.7) but no sequence number. The
// sequence here is counted locally, one per event read, so edges lost to a kernel FIFO overflow are not
// visible as gaps with this backend; libgpiod 2.x (gpiod_v2.cpp) reports the kernel's line_seqno.
#include <fcntl.h>
#include <gpiod.h>

#include <cerrno>

#include "gpio/gpiod_backend.h"

namespace camrig {
namespace {

using gpiod_detail::ChipInfo;
using gpiod_detail::ChipOps;
using gpiod_detail::LineLocation;

struct ChipCloser {
  void operator()(gpiod_chip* chip) const { gpiod_chip_close(chip); }
};
using ChipPtr = std::unique_ptr<gpiod_chip, ChipCloser>;

Expected<ChipPtr> OpenChip(const std::string& path) {
  ChipPtr chip(gpiod_chip_open(path.c_str()));
  if (!chip) return SystemError("opening GPIO chip " + path, errno);
  return chip;
}

ChipOps V1ChipOps() {
  ChipOps ops;
  ops.probe = [](const std::string& path) -> Expected<ChipInfo> {
    CAMRIG_ASSIGN_OR_RETURN(ChipPtr chip, OpenChip(path));
    return ChipInfo{path, gpiod_chip_name(chip.get()), gpiod_chip_label(chip.get()),
                    gpiod_chip_num_lines(chip.get())};
  };
  ops.find_line = [](const std::string& path, const std::string& name) -> Expected<std::optional<unsigned>> {
    CAMRIG_ASSIGN_OR_RETURN(ChipPtr chip, OpenChip(path));
    errno = 0;
    gpiod_line* line = gpiod_chip_find_line(chip.get(), name.c_str());
    if (line != nullptr) return std::optional<unsigned>(gpiod_line_offset(line));
    if (errno != ENOENT && errno != 0) return SystemError("searching " + path + " for line " + name, errno);
    return std::optional<unsigned>();
  };
  return ops;
}

int RequestFlags(const LineConfig& config) {
  int flags = 0;
  if (config.active_low) flags |= GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW;
  switch (config.bias) {
    case LineBias::kAsIs:
      break;
    case LineBias::kDisabled:
      flags |= GPIOD_LINE_REQUEST_FLAG_BIAS_DISABLE;
      break;
    case LineBias::kPullUp:
      flags |= GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP;
      break;
    case LineBias::kPullDown:
      flags |= GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_DOWN;
      break;
  }
  return flags;
}

std::string DescribeLocation(const LineLocation& where, const LineConfig& config) {
  return "gpiod:" + where.chip.name + " [" + where.chip.label + "] line " + std::to_string(where.offset) +
         (config.line == std::to_string(where.offset) ? "" : " (" + config.line + ")") +
         (config.active_low ? " active-low" : "");
}

// Opens the chip and takes its line handle; the handle lives as long as the chip.
struct OpenedLine {
  ChipPtr chip;
  gpiod_line* line = nullptr;
  LineLocation where;
};

Expected<OpenedLine> OpenLine(const LineConfig& config) {
  CAMRIG_ASSIGN_OR_RETURN(LineLocation where, gpiod_detail::LocateLine(config, V1ChipOps()));
  CAMRIG_ASSIGN_OR_RETURN(ChipPtr chip, OpenChip(where.chip.path));
  gpiod_line* line = gpiod_chip_get_line(chip.get(), where.offset);
  if (line == nullptr)
    return SystemError("GPIO " + where.chip.name + " line " + std::to_string(where.offset), errno);
  return OpenedLine{std::move(chip), line, std::move(where)};
}

Error RequestError(const std::string& what, const LineLocation& where, int errnum) {
  std::string hint;
  if (errnum == EBUSY) hint = " (the line is already requested: see gpioinfo " + where.chip.name + ")";
  return SystemError(
      "requesting " + what + " on " + where.chip.name + " line " + std::to_string(where.offset) + hint,
      errnum);
}

class GpiodV1EdgeSource final : public EdgeSource {
 public:
  GpiodV1EdgeSource(OpenedLine opened, LineConfig config)
      : opened_(std::move(opened)), config_(std::move(config)) {}
  ~GpiodV1EdgeSource() override { gpiod_line_release(opened_.line); }

  int fd() const override { return gpiod_line_event_get_fd(opened_.line); }

  Status ReadEvents(std::vector<EdgeEvent>* out) override {
    gpiod_line_event events[16];
    for (;;) {
      const int n = gpiod_line_event_read_fd_multiple(fd(), events, 16);
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) return OkStatus();
        if (errno == EINTR) continue;
        return SystemError(Describe() + ": reading edge events", errno);
      }
      for (int i = 0; i < n; ++i) {
        EdgeEvent event;
        event.edge = events[i].event_type == GPIOD_LINE_EVENT_RISING_EDGE ? Edge::kRising : Edge::kFalling;
        event.timestamp = FromTimespec(events[i].ts);
        event.sequence = ++sequence_;
        out->push_back(event);
      }
      if (n < 16) return OkStatus();
    }
  }

  bool kernel_sequence() const override { return false; }
  Expected<bool> Level() override {
    const int value = gpiod_line_get_value(opened_.line);
    if (value < 0) return SystemError(Describe() + ": reading the level", errno);
    return value == 1;
  }

  std::string Describe() const override { return DescribeLocation(opened_.where, config_); }

 private:
  OpenedLine opened_;
  LineConfig config_;
  std::uint64_t sequence_ = 0;
};

class GpiodV1OutputLine final : public OutputLine {
 public:
  GpiodV1OutputLine(OpenedLine opened, LineConfig config)
      : opened_(std::move(opened)), config_(std::move(config)) {}
  ~GpiodV1OutputLine() override { gpiod_line_release(opened_.line); }

  Expected<Nanos> Drive(bool high) override {
    const Nanos before = MonotonicNow();
    if (gpiod_line_set_value(opened_.line, high ? 1 : 0) != 0) {
      return SystemError(Describe() + ": setting the level", errno);
    }
    const Nanos after = MonotonicNow();
    return before + (after - before) / 2;  // the ioctl set the pin somewhere in between
  }

  std::string Describe() const override { return DescribeLocation(opened_.where, config_); }

 private:
  OpenedLine opened_;
  LineConfig config_;
};

}  // namespace

std::string GpiodBackendVersion() {
  return gpiod_version_string();
}

Expected<std::unique_ptr<EdgeSource>> OpenGpiodEdgeSource(const LineConfig& config) {
  CAMRIG_ASSIGN_OR_RETURN(OpenedLine opened, OpenLine(config));
  const char* consumer = config.consumer.c_str();
  const int flags = RequestFlags(config);
  int rc = -1;
  switch (config.edge) {
    case EdgeSelect::kRising:
      rc = gpiod_line_request_rising_edge_events_flags(opened.line, consumer, flags);
      break;
    case EdgeSelect::kFalling:
      rc = gpiod_line_request_falling_edge_events_flags(opened.line, consumer, flags);
      break;
    case EdgeSelect::kBoth:
      rc = gpiod_line_request_both_edges_events_flags(opened.line, consumer, flags);
      break;
  }
  if (rc != 0) return RequestError("edge events", opened.where, errno);
  auto source = std::make_unique<GpiodV1EdgeSource>(std::move(opened), config);
  // ReadEvents must not block: the event fd is read until it runs dry.
  const int fd = source->fd();
  const int fl = ::fcntl(fd, F_GETFL);
  if (fl < 0 || ::fcntl(fd, F_SETFL, fl | O_NONBLOCK) != 0) {
    return SystemError(source->Describe() + ": making the event fd non-blocking", errno);
  }
  return std::unique_ptr<EdgeSource>(std::move(source));
}

Expected<std::unique_ptr<OutputLine>> OpenGpiodOutputLine(const LineConfig& config) {
  CAMRIG_ASSIGN_OR_RETURN(OpenedLine opened, OpenLine(config));
  if (gpiod_line_request_output_flags(opened.line, config.consumer.c_str(), RequestFlags(config), 0) != 0) {
    return RequestError("output", opened.where, errno);
  }
  return std::unique_ptr<OutputLine>(std::make_unique<GpiodV1OutputLine>(std::move(opened), config));
}

}  // namespace camrig
