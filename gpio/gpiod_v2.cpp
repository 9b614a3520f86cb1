// libgpiod 2.x (Debian 13, Raspberry Pi OS trixie), over the kernel's GPIO uAPI v2.
//
// Edge events are stamped by the kernel on CLOCK_MONOTONIC (set explicitly: the default could change)
// and carry the line's own sequence number, so edges lost to a kernel FIFO overflow show up as gaps.
#include <gpiod.h>

#include <cerrno>

#include "gpio/gpiod_backend.h"

namespace camrig {
namespace {

using gpiod_detail::ChipInfo;
using gpiod_detail::ChipOps;
using gpiod_detail::LineLocation;

template <typename T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using ChipPtr = std::unique_ptr<gpiod_chip, Deleter<gpiod_chip, gpiod_chip_close>>;
using ChipInfoPtr = std::unique_ptr<gpiod_chip_info, Deleter<gpiod_chip_info, gpiod_chip_info_free>>;
using SettingsPtr =
    std::unique_ptr<gpiod_line_settings, Deleter<gpiod_line_settings, gpiod_line_settings_free>>;
using LineConfigPtr = std::unique_ptr<gpiod_line_config, Deleter<gpiod_line_config, gpiod_line_config_free>>;
using RequestConfigPtr =
    std::unique_ptr<gpiod_request_config, Deleter<gpiod_request_config, gpiod_request_config_free>>;
using RequestPtr =
    std::unique_ptr<gpiod_line_request, Deleter<gpiod_line_request, gpiod_line_request_release>>;
using EventBufferPtr =
    std::unique_ptr<gpiod_edge_event_buffer, Deleter<gpiod_edge_event_buffer, gpiod_edge_event_buffer_free>>;

constexpr std::size_t kEventBufferCapacity = 16;

Expected<ChipPtr> OpenChip(const std::string& path) {
  ChipPtr chip(gpiod_chip_open(path.c_str()));
  if (!chip) return SystemError("opening GPIO chip " + path, errno);
  return chip;
}

ChipOps V2ChipOps() {
  ChipOps ops;
  ops.probe = [](const std::string& path) -> Expected<ChipInfo> {
    CAMRIG_ASSIGN_OR_RETURN(ChipPtr chip, OpenChip(path));
    ChipInfoPtr info(gpiod_chip_get_info(chip.get()));
    if (!info) return SystemError("reading GPIO chip info of " + path, errno);
    return ChipInfo{path, gpiod_chip_info_get_name(info.get()), gpiod_chip_info_get_label(info.get()),
                    static_cast<unsigned>(gpiod_chip_info_get_num_lines(info.get()))};
  };
  ops.find_line = [](const std::string& path, const std::string& name) -> Expected<std::optional<unsigned>> {
    CAMRIG_ASSIGN_OR_RETURN(ChipPtr chip, OpenChip(path));
    errno = 0;
    const int offset = gpiod_chip_get_line_offset_from_name(chip.get(), name.c_str());
    if (offset >= 0) return std::optional<unsigned>(static_cast<unsigned>(offset));
    if (errno != ENOENT && errno != 0) return SystemError("searching " + path + " for line " + name, errno);
    return std::optional<unsigned>();
  };
  return ops;
}

gpiod_line_bias ToBias(LineBias bias) {
  switch (bias) {
    case LineBias::kAsIs:
      return GPIOD_LINE_BIAS_AS_IS;
    case LineBias::kDisabled:
      return GPIOD_LINE_BIAS_DISABLED;
    case LineBias::kPullUp:
      return GPIOD_LINE_BIAS_PULL_UP;
    case LineBias::kPullDown:
      return GPIOD_LINE_BIAS_PULL_DOWN;
  }
  return GPIOD_LINE_BIAS_AS_IS;
}

gpiod_line_edge ToEdge(EdgeSelect edge) {
  switch (edge) {
    case EdgeSelect::kRising:
      return GPIOD_LINE_EDGE_RISING;
    case EdgeSelect::kFalling:
      return GPIOD_LINE_EDGE_FALLING;
    case EdgeSelect::kBoth:
      return GPIOD_LINE_EDGE_BOTH;
  }
  return GPIOD_LINE_EDGE_RISING;
}

std::string DescribeLocation(const LineLocation& where, const LineConfig& config) {
  return "gpiod:" + where.chip.name + " [" + where.chip.label + "] line " + std::to_string(where.offset) +
         (config.line == std::to_string(where.offset) ? "" : " (" + config.line + ")") +
         (config.active_low ? " active-low" : "");
}

// Settings shared by inputs and outputs; the caller adds direction-specific ones.
Expected<SettingsPtr> BaseSettings(const LineConfig& config) {
  SettingsPtr settings(gpiod_line_settings_new());
  if (!settings) return SystemError("allocating GPIO line settings", errno);
  if (gpiod_line_settings_set_bias(settings.get(), ToBias(config.bias)) != 0) {
    return SystemError("GPIO line settings: bias", errno);
  }
  gpiod_line_settings_set_active_low(settings.get(), config.active_low);
  return settings;
}

Expected<RequestPtr> Request(const LineConfig& config, const LineLocation& where,
                             gpiod_line_settings* settings, const char* what) {
  LineConfigPtr line_config(gpiod_line_config_new());
  RequestConfigPtr request_config(gpiod_request_config_new());
  if (!line_config || !request_config) return SystemError("allocating GPIO request config", errno);
  const unsigned offset = where.offset;
  if (gpiod_line_config_add_line_settings(line_config.get(), &offset, 1, settings) != 0) {
    return SystemError("GPIO line config", errno);
  }
  gpiod_request_config_set_consumer(request_config.get(), config.consumer.c_str());
  CAMRIG_ASSIGN_OR_RETURN(ChipPtr chip, OpenChip(where.chip.path));
  // The request keeps its own file descriptor: the chip can be closed once it is made.
  RequestPtr request(gpiod_chip_request_lines(chip.get(), request_config.get(), line_config.get()));
  if (!request) {
    const int errnum = errno;
    std::string hint;
    if (errnum == EBUSY) hint = " (the line is already requested: see gpioinfo -c " + where.chip.name + ")";
    return SystemError(std::string("requesting ") + what + " on " + where.chip.name + " line " +
                           std::to_string(where.offset) + hint,
                       errnum);
  }
  return request;
}

class GpiodV2EdgeSource final : public EdgeSource {
 public:
  GpiodV2EdgeSource(RequestPtr request, EventBufferPtr buffer, LineLocation where, LineConfig config)
      : request_(std::move(request)),
        buffer_(std::move(buffer)),
        where_(std::move(where)),
        config_(std::move(config)) {}

  int fd() const override { return gpiod_line_request_get_fd(request_.get()); }

  Status ReadEvents(std::vector<EdgeEvent>* out) override {
    for (;;) {
      const int ready = gpiod_line_request_wait_edge_events(request_.get(), 0);
      if (ready < 0) {
        if (errno == EINTR) continue;
        return SystemError(Describe() + ": waiting for edge events", errno);
      }
      if (ready == 0) return OkStatus();
      const int n = gpiod_line_request_read_edge_events(request_.get(), buffer_.get(), kEventBufferCapacity);
      if (n < 0) {
        if (errno == EINTR) continue;
        return SystemError(Describe() + ": reading edge events", errno);
      }
      for (int i = 0; i < n; ++i) {
        gpiod_edge_event* raw =
            gpiod_edge_event_buffer_get_event(buffer_.get(), static_cast<unsigned long>(i));
        EdgeEvent event;
        event.edge = gpiod_edge_event_get_event_type(raw) == GPIOD_EDGE_EVENT_RISING_EDGE ? Edge::kRising
                                                                                          : Edge::kFalling;
        event.timestamp = static_cast<Nanos>(gpiod_edge_event_get_timestamp_ns(raw));
        event.sequence = gpiod_edge_event_get_line_seqno(raw);
        out->push_back(event);
      }
    }
  }

  bool kernel_sequence() const override { return true; }
  Expected<bool> Level() override {
    const gpiod_line_value value = gpiod_line_request_get_value(request_.get(), where_.offset);
    if (value == GPIOD_LINE_VALUE_ERROR) return SystemError(Describe() + ": reading the level", errno);
    return value == GPIOD_LINE_VALUE_ACTIVE;
  }

  std::string Describe() const override { return DescribeLocation(where_, config_); }

 private:
  RequestPtr request_;
  EventBufferPtr buffer_;
  LineLocation where_;
  LineConfig config_;
};

class GpiodV2OutputLine final : public OutputLine {
 public:
  GpiodV2OutputLine(RequestPtr request, LineLocation where, LineConfig config)
      : request_(std::move(request)), where_(std::move(where)), config_(std::move(config)) {}

  Expected<Nanos> Drive(bool high) override {
    const Nanos before = MonotonicNow();
    if (gpiod_line_request_set_value(request_.get(), where_.offset,
                                     high ? GPIOD_LINE_VALUE_ACTIVE : GPIOD_LINE_VALUE_INACTIVE) != 0) {
      return SystemError(Describe() + ": setting the level", errno);
    }
    const Nanos after = MonotonicNow();
    return before + (after - before) / 2;  // the ioctl set the pin somewhere in between
  }

  std::string Describe() const override { return DescribeLocation(where_, config_); }

 private:
  RequestPtr request_;
  LineLocation where_;
  LineConfig config_;
};

}  // namespace

std::string GpiodBackendVersion() {
  return gpiod_api_version();
}

Expected<std::unique_ptr<EdgeSource>> OpenGpiodEdgeSource(const LineConfig& config) {
  CAMRIG_ASSIGN_OR_RETURN(LineLocation where, gpiod_detail::LocateLine(config, V2ChipOps()));
  CAMRIG_ASSIGN_OR_RETURN(SettingsPtr settings, BaseSettings(config));
  if (gpiod_line_settings_set_direction(settings.get(), GPIOD_LINE_DIRECTION_INPUT) != 0 ||
      gpiod_line_settings_set_edge_detection(settings.get(), ToEdge(config.edge)) != 0 ||
      gpiod_line_settings_set_event_clock(settings.get(), GPIOD_LINE_CLOCK_MONOTONIC) != 0) {
    return SystemError("GPIO line settings for edge events", errno);
  }
  CAMRIG_ASSIGN_OR_RETURN(RequestPtr request, Request(config, where, settings.get(), "edge events"));
  EventBufferPtr buffer(gpiod_edge_event_buffer_new(kEventBufferCapacity));
  if (!buffer) return SystemError("allocating a GPIO edge event buffer", errno);
  return std::unique_ptr<EdgeSource>(
      std::make_unique<GpiodV2EdgeSource>(std::move(request), std::move(buffer), std::move(where), config));
}

Expected<std::unique_ptr<OutputLine>> OpenGpiodOutputLine(const LineConfig& config) {
  CAMRIG_ASSIGN_OR_RETURN(LineLocation where, gpiod_detail::LocateLine(config, V2ChipOps()));
  CAMRIG_ASSIGN_OR_RETURN(SettingsPtr settings, BaseSettings(config));
  if (gpiod_line_settings_set_direction(settings.get(), GPIOD_LINE_DIRECTION_OUTPUT) != 0 ||
      gpiod_line_settings_set_output_value(settings.get(), GPIOD_LINE_VALUE_INACTIVE) != 0) {
    return SystemError("GPIO line settings for an output", errno);
  }
  CAMRIG_ASSIGN_OR_RETURN(RequestPtr request, Request(config, where, settings.get(), "output"));
  return std::unique_ptr<OutputLine>(
      std::make_unique<GpiodV2OutputLine>(std::move(request), std::move(where), config));
}

}  // namespace camrig
