// Turning a kept frame into bytes: lossless image encoders (PNG, TIFF, PGM) and the JSON sidecar
// (docs/contracts.md). Pure functions; the files are written by FrameSink.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "camera/camera.h"
#include "capture/capture_types.h"
#include "common/clock.h"
#include "common/status.h"

namespace camrig {

// Everything known about a kept frame when the poll loop hands it to the writers.
struct FrameRecord {
  std::string session;
  std::string camera_id;
  std::string host;
  CaptureMode mode = CaptureMode::kStill;
  ImageFormat format = ImageFormat::kPng;
  std::string stem;  // file name without extension, from storage.name_template

  std::uint64_t capture_order = 0;  // strictly increasing over the daemon's life: spool drain order
  std::uint64_t frame_index = 0;
  std::uint64_t trigger_index = 0;
  std::uint64_t trigger_sequence = 0;
  int burst_index = 0;
  Nanos edge_timestamp = 0;
  Nanos edge_realtime = 0;
  Nanos sensor_realtime = 0;
  FrameMetadata metadata;

  cv::Mat image;  // owned copy (CV_8UC1 or CV_16UC1)

  std::string image_name() const { return stem + "." + std::string(ImageFormatExtension(format)); }
  std::string sidecar_name() const { return stem + ".json"; }
};

// Lossless encodings of an 8- or 16-bit grey image. png_compression: 0..9 (zlib level).
Expected<std::vector<unsigned char>> EncodeImage(const cv::Mat& image, ImageFormat format,
                                                 int png_compression);
// Binary PGM (P5): maxval 255 or 65535 (16-bit samples big-endian, as the format requires).
Expected<std::vector<unsigned char>> EncodePgm(const cv::Mat& image);

// The sidecar of a frame that was written to storage (spooled = false) or to the spool.
nlohmann::json SidecarJson(const FrameRecord& record, bool spooled, const CounterValues& counters);

}  // namespace camrig
