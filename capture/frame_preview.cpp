#include "capture/frame_preview.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

namespace camrig {

PreviewFrame MakePreviewFrame(const Frame& frame, int max_width) {
  PreviewFrame out;
  out.metadata = frame.metadata;
  out.full_width = frame.image.cols;
  out.full_height = frame.image.rows;
  if (frame.image.empty()) return out;
  const bool wide = frame.image.depth() == CV_16U;
  const double top = wide ? 65535.0 : 255.0;
  out.saturated_fraction =
      static_cast<double>(cv::countNonZero(frame.image >= top)) / static_cast<double>(frame.image.total());
  out.mean_level = cv::mean(frame.image)[0] / top;
  cv::Mat grey8;
  if (wide) {
    frame.image.convertTo(grey8, CV_8U, 1.0 / 256.0);
  } else {
    grey8 = frame.image;
  }
  if (grey8.cols > max_width) {
    const int height = std::max(1, grey8.rows * max_width / grey8.cols);
    cv::resize(grey8, out.image, cv::Size(max_width, height), 0, 0, cv::INTER_AREA);
  } else {
    out.image = grey8.clone();  // the loop's frame buffer is reused: keep our own copy
  }
  return out;
}

Expected<std::vector<unsigned char>> EncodePreviewJpeg(const PreviewFrame& frame, int width, bool overlay) {
  if (frame.image.empty()) return Error(Errc::kUnavailable, "no frame yet");
  cv::Mat scaled;
  if (width < frame.image.cols) {
    const int height = std::max(1, frame.image.rows * width / frame.image.cols);
    cv::resize(frame.image, scaled, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  } else {
    scaled = frame.image;
  }
  cv::Mat out;
  if (overlay) {
    cv::cvtColor(scaled, out, cv::COLOR_GRAY2BGR);
    out.setTo(cv::Scalar(0, 0, 255), scaled >= 255);  // clipped pixels in red
    char text[160];
    std::snprintf(text, sizeof text, "exp %lld us  gain %.2f  mean %.0f%%  sat %.2f%%",
                  static_cast<long long>(frame.metadata.exposure_us), frame.metadata.analogue_gain,
                  100.0 * frame.mean_level, 100.0 * frame.saturated_fraction);
    const double scale = std::max(0.35, out.cols / 1200.0);
    const int y = static_cast<int>(22 * scale) + 4;
    cv::putText(out, text, {6, y}, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3);
    cv::putText(out, text, {6, y}, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 255, 255), 1);
  } else {
    out = scaled;
  }
  std::vector<unsigned char> jpeg;
  if (!cv::imencode(".jpg", out, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85})) {
    return Error(Errc::kInternal, "JPEG encoding failed");
  }
  return jpeg;
}

namespace {

double LaplacianVariance(const cv::Mat& image8) {
  if (image8.rows < 3 || image8.cols < 3) return 0;
  cv::Mat lap;
  cv::Laplacian(image8, lap, CV_32F, 3);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lap, mean, stddev);
  return stddev[0] * stddev[0];
}

}  // namespace

FocusFigures ComputeFocus(const cv::Mat& image8, int tiles) {
  FocusFigures f;
  f.tiles = std::max(1, tiles);
  f.frame = LaplacianVariance(image8);
  for (int ty = 0; ty < f.tiles; ++ty) {
    for (int tx = 0; tx < f.tiles; ++tx) {
      const int x0 = image8.cols * tx / f.tiles, x1 = image8.cols * (tx + 1) / f.tiles;
      const int y0 = image8.rows * ty / f.tiles, y1 = image8.rows * (ty + 1) / f.tiles;
      f.tile_values.push_back(LaplacianVariance(image8(cv::Rect(x0, y0, x1 - x0, y1 - y0))));
    }
  }
  return f;
}

}  // namespace camrig
