#include "capture/frame_writer.h"

#include <cstring>
#include <opencv2/imgcodecs.hpp>

namespace camrig {
namespace {

Status CheckGrey(const cv::Mat& image) {
  if (image.empty()) return Error(Errc::kInvalidArgument, "empty image");
  if (image.type() != CV_8UC1 && image.type() != CV_16UC1) {
    return Error(Errc::kInvalidArgument,
                 "expected an 8- or 16-bit grey image, got OpenCV type " + std::to_string(image.type()));
  }
  return OkStatus();
}

}  // namespace

Expected<std::vector<unsigned char>> EncodePgm(const cv::Mat& image) {
  CAMRIG_RETURN_IF_ERROR(CheckGrey(image));
  const bool wide = image.depth() == CV_16U;
  const std::string header = "P5\n" + std::to_string(image.cols) + " " + std::to_string(image.rows) + "\n" +
                             (wide ? "65535" : "255") + "\n";
  const std::size_t row_bytes = static_cast<std::size_t>(image.cols) * (wide ? 2 : 1);
  std::vector<unsigned char> out(header.size() + row_bytes * static_cast<std::size_t>(image.rows));
  std::memcpy(out.data(), header.data(), header.size());
  unsigned char* dst = out.data() + header.size();
  for (int y = 0; y < image.rows; ++y) {
    if (!wide) {
      std::memcpy(dst, image.ptr<unsigned char>(y), row_bytes);
    } else {
      const auto* src = image.ptr<std::uint16_t>(y);
      for (int x = 0; x < image.cols; ++x) {
        dst[2 * x] = static_cast<unsigned char>(src[x] >> 8);
        dst[2 * x + 1] = static_cast<unsigned char>(src[x] & 0xff);
      }
    }
    dst += row_bytes;
  }
  return out;
}

Expected<std::vector<unsigned char>> EncodeImage(const cv::Mat& image, ImageFormat format,
                                                 int png_compression) {
  CAMRIG_RETURN_IF_ERROR(CheckGrey(image));
  if (format == ImageFormat::kPgm) return EncodePgm(image);
  std::vector<unsigned char> out;
  std::vector<int> params;
  std::string ext;
  if (format == ImageFormat::kPng) {
    ext = ".png";
    params = {cv::IMWRITE_PNG_COMPRESSION, png_compression};
  } else {
    ext = ".tiff";
    params = {cv::IMWRITE_TIFF_COMPRESSION, 5};  // LZW: lossless
  }
  try {
    if (!cv::imencode(ext, image, out, params)) {
      return Error(Errc::kInternal, "OpenCV could not encode a " + ext + " image");
    }
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, "OpenCV encoding " + ext + ": " + e.what());
  }
  return out;
}

nlohmann::json SidecarJson(const FrameRecord& r, bool spooled, const CounterValues& counters) {
  return {
      {"camrig_sidecar", 1},
      {"camera_id", r.camera_id},
      {"host", r.host},
      {"session", r.session},
      {"frame_index", r.frame_index},
      {"trigger_index", r.trigger_index},
      {"trigger_sequence", r.trigger_sequence},
      {"burst_index", r.burst_index},
      {"mode", CaptureModeName(r.mode)},
      {"edge_timestamp_ns", r.edge_timestamp},
      {"sensor_timestamp_ns", r.metadata.sensor_timestamp},
      {"edge_to_frame_ns", r.metadata.sensor_timestamp - r.edge_timestamp},
      {"edge_realtime_ns", r.edge_realtime},
      {"sensor_realtime_ns", r.sensor_realtime},
      {"sensor_sequence", r.metadata.sequence},
      {"exposure_us", r.metadata.exposure_us},
      {"analogue_gain", r.metadata.analogue_gain},
      {"frame_duration_ns", r.metadata.frame_duration},
      {"width", r.image.cols},
      {"height", r.image.rows},
      {"bit_depth", r.image.depth() == CV_16U ? 16 : 8},
      {"format", ImageFormatExtension(r.format)},
      {"file", r.image_name()},
      {"spooled", spooled},
      {"counters", CountersToJson(counters)},
  };
}

}  // namespace camrig
