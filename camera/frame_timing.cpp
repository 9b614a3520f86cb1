#include "camera/frame_timing.h"

#include <ctime>
#include <limits>

namespace camrig {

std::string_view StampEventName(StampEvent event) {
  switch (event) {
    case StampEvent::kExposureStart:
      return "exposure-start";
    case StampEvent::kReadoutStart:
      return "frame-start";
    case StampEvent::kReadoutEnd:
      return "end-of-frame";
    case StampEvent::kDequeue:
      return "dequeue";
  }
  return "unknown";
}

std::string_view StampClockName(StampClock clock) {
  return clock == StampClock::kMonotonic ? "CLOCK_MONOTONIC" : "CLOCK_BOOTTIME";
}

std::string DescribeConversion(const StampConversion& c) {
  std::string text = "stamps: ";
  switch (c.event) {
    case StampEvent::kExposureStart:
      text += "first-row exposure start";
      break;
    case StampEvent::kReadoutStart:
      text += "frame start (first-row exposure end; exposure start = stamp - exposure)";
      break;
    case StampEvent::kReadoutEnd:
      text += "end of frame (exposure start = stamp - rows * line time - exposure)";
      break;
    case StampEvent::kDequeue:
      text += "dequeue time only: exposure times unknown, sync NOT claimed";
      break;
  }
  text += " on " + std::string(StampClockName(c.clock));
  if (c.clock == StampClock::kBoottime) text += " (measured BOOTTIME-MONOTONIC offset subtracted)";
  if (!c.source.empty()) text += " [" + c.source + "]";
  return text;
}

Expected<FrameTiming> ConvertFrameStamp(Nanos raw_stamp, const StampConversion& conversion, Nanos exposure,
                                        Nanos line_time, int rows, Nanos boottime_minus_monotonic) {
  if (!conversion.exposure_known()) {
    return Error(Errc::kUnavailable, "frame stamp is the dequeue time: the exposure time is unknown");
  }
  if (exposure < 0 || line_time < 0 || rows < 1) {
    return Error(Errc::kInvalidArgument, "frame timing: exposure, line time must be >= 0 and rows >= 1");
  }
  const Nanos stamp =
      conversion.clock == StampClock::kBoottime ? raw_stamp - boottime_minus_monotonic : raw_stamp;
  FrameTiming t;
  t.line_time = line_time;
  t.rows = rows;
  switch (conversion.event) {
    case StampEvent::kExposureStart:
      t.exposure_start = stamp;
      break;
    case StampEvent::kReadoutStart:
      t.exposure_start = stamp - exposure;
      break;
    case StampEvent::kReadoutEnd:
      // The last row is read out from (first-row readout start + (rows - 1) lines) for one line.
      t.exposure_start = stamp - static_cast<Nanos>(rows) * line_time - exposure;
      break;
    case StampEvent::kDequeue:
      break;  // refused above
  }
  t.exposure_end = t.exposure_start + exposure;
  return t;
}

Nanos BoottimeOffset() {
  Nanos best_width = std::numeric_limits<Nanos>::max();
  Nanos best = 0;
  for (int i = 0; i < 3; ++i) {
    timespec before{}, boot{}, after{};
    clock_gettime(CLOCK_MONOTONIC, &before);
    clock_gettime(CLOCK_BOOTTIME, &boot);
    clock_gettime(CLOCK_MONOTONIC, &after);
    const Nanos width = FromTimespec(after) - FromTimespec(before);
    if (width < best_width) {
      best_width = width;
      best = FromTimespec(boot) - (FromTimespec(before) + width / 2);
    }
  }
  return best;
}

}  // namespace camrig
