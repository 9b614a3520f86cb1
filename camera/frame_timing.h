// The rig's one timing contract for a frame, and the conversions that bring each backend's raw frame
// stamp to it. Every backend stamps something different:
//   - libcamera documents controls::SensorTimestamp as "the time when the first row of the image sensor
//     active array is exposed", on CLOCK_BOOTTIME (control_ids.yaml in 0.0.3, control_ids_core.yaml in
//     0.3 / 0.4 / 0.5 / 0.7: unchanged wording).
//   - Raspberry Pi's pipeline handler fills it from the Bayer buffer's V4L2 timestamp
//     (ctrl.set(controls::SensorTimestamp, buffer->metadata().timestamp): 0.0.3
//     src/libcamera/pipeline/raspberrypi/raspberrypi.cpp; 0.3 .. 0.7 src/libcamera/pipeline/rpi/vc4/vc4.cpp
//     and rpi/pisp/pisp.cpp; copied to the request in rpi/common/pipeline_base.cpp), which the CSI receiver
//     (unicam / CFE) stamps at frame start on CLOCK_MONOTONIC: the start of readout of the first row,
//     i.e. the END of that row's exposure.
//   - V4L2 drivers say in v4l2_buffer.flags which clock (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC / COPY /
//     UNKNOWN) and which event: V4L2_BUF_FLAG_TSTAMP_SRC_SOE (start of exposure) or _EOF (value 0: the
//     last pixel of the frame was received).
// The contract (all CLOCK_MONOTONIC ns): exposure start and end of the first row, the row (line) time of
// the rolling shutter, and from them the exposure midpoints of the first and the last row.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "common/clock.h"
#include "common/status.h"

namespace camrig {

// The event a raw frame stamp marks.
enum class StampEvent {
  kExposureStart,  // first row starts exposing (libcamera's documented meaning; V4L2 SOE)
  kReadoutStart,   // first row starts reading out = its exposure ends (Raspberry Pi frame start)
  kReadoutEnd,     // last pixel received (V4L2 EOF): first-row exposure end + rows * line time
  kDequeue,        // no sensor stamp at all: the time the buffer was dequeued (not convertible)
};
std::string_view StampEventName(StampEvent event);

// The clock of a raw stamp.
enum class StampClock { kMonotonic, kBoottime };
std::string_view StampClockName(StampClock clock);

// How one backend's stamps are converted, for Describe(), status and sidecars.
struct StampConversion {
  StampEvent event = StampEvent::kExposureStart;
  StampClock clock = StampClock::kMonotonic;
  // The node may claim synchronised exposures only when the stamp says where the exposure is.
  bool exposure_known() const { return event != StampEvent::kDequeue; }
  std::string source;  // where the semantics come from (library version, file, driver flag)
};
std::string DescribeConversion(const StampConversion& conversion);

// Per-frame timing on CLOCK_MONOTONIC. Global-shutter sensors have line_time 0.
struct FrameTiming {
  Nanos exposure_start = 0;  // first row
  Nanos exposure_end = 0;    // first row
  Nanos line_time = 0;       // each row starts (and ends) exposing this much after the previous one
  int rows = 1;

  Nanos first_row_midpoint() const { return exposure_start + (exposure_end - exposure_start) / 2; }
  Nanos last_row_midpoint() const { return first_row_midpoint() + line_time * (rows - 1); }
};

// Brings a raw stamp to the contract. boottime_minus_monotonic: CLOCK_BOOTTIME - CLOCK_MONOTONIC at
// the time of the frame (the time the system spent suspended; measure it with BoottimeOffset()).
// Errors: a dequeue-time stamp (kDequeue) cannot be converted; exposure or rows out of range.
Expected<FrameTiming> ConvertFrameStamp(Nanos raw_stamp, const StampConversion& conversion, Nanos exposure,
                                        Nanos line_time, int rows, Nanos boottime_minus_monotonic);

// CLOCK_BOOTTIME - CLOCK_MONOTONIC now, read between two MONOTONIC reads (the tighter of 3 tries).
Nanos BoottimeOffset();

}  // namespace camrig
