#include "calib/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "common/atomic_file.h"

namespace camrig::calib {
namespace {

std::string Fixed(double value, int decimals = 4) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string CsvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

Status WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<std::uint8_t> bytes;
  try {
    if (!cv::imencode(".png", image, bytes)) return Error(Errc::kInternal, "encoding " + path);
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, "encoding " + path + ": " + e.what());
  }
  return WriteFileAtomic(path, bytes.data(), bytes.size());
}

// Residual vectors of every inlier corner as a scatter (left) and a histogram of their norms (right).
cv::Mat ResidualPlot(const IntrinsicsResult& result) {
  constexpr int kSide = 480;
  cv::Mat plot(kSide, 2 * kSide, CV_8UC3, cv::Scalar(255, 255, 255));
  std::vector<Eigen::Vector2d> residuals;
  std::vector<bool> inlier;
  for (const auto& view : result.views) {
    for (std::size_t i = 0; i < view.residuals_px.size(); ++i) {
      residuals.push_back(view.residuals_px[i]);
      inlier.push_back(view.inlier[i]);
    }
  }
  const double range = std::max(4.0 * result.calibration.rms_px, 1e-3);  // half-width of the scatter, px
  const double scale = (kSide / 2 - 20) / range;
  const cv::Point origin(kSide / 2, kSide / 2);
  cv::line(plot, {20, origin.y}, {kSide - 20, origin.y}, cv::Scalar(180, 180, 180));
  cv::line(plot, {origin.x, 20}, {origin.x, kSide - 20}, cv::Scalar(180, 180, 180));
  cv::circle(plot, origin, static_cast<int>(result.calibration.rms_px * scale), cv::Scalar(0, 160, 0), 1);
  for (std::size_t i = 0; i < residuals.size(); ++i) {
    const cv::Point p(
        origin.x + static_cast<int>(std::lround(std::clamp(residuals[i].x(), -range, range) * scale)),
        origin.y + static_cast<int>(std::lround(std::clamp(residuals[i].y(), -range, range) * scale)));
    cv::circle(plot, p, 1, inlier[i] ? cv::Scalar(120, 60, 0) : cv::Scalar(0, 0, 255), cv::FILLED);
  }
  cv::putText(plot,
              "residual (px), +-" + Fixed(range) + " px; circle: RMS " + Fixed(result.calibration.rms_px),
              {10, 15}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0));
  // Histogram of residual norms, 40 bins up to `range`.
  constexpr int kBins = 40;
  std::vector<int> bins(kBins, 0);
  for (std::size_t i = 0; i < residuals.size(); ++i) {
    if (!inlier[i]) continue;
    const int b = std::min(kBins - 1, static_cast<int>(residuals[i].norm() / range * kBins));
    ++bins[static_cast<std::size_t>(b)];
  }
  const int peak = std::max(1, *std::max_element(bins.begin(), bins.end()));
  const int x0 = kSide + 20, width = kSide - 40, base = kSide - 30;
  for (int b = 0; b < kBins; ++b) {
    const int h =
        static_cast<int>((base - 40) * static_cast<double>(bins[static_cast<std::size_t>(b)]) / peak);
    cv::rectangle(plot, {x0 + b * width / kBins, base - h}, {x0 + (b + 1) * width / kBins - 1, base},
                  cv::Scalar(120, 60, 0), cv::FILLED);
  }
  cv::putText(plot, "|residual| histogram, 0 .. " + Fixed(range, 3) + " px", {x0, 15},
              cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0));
  return plot;
}

cv::Mat CoveragePlot(const IntrinsicsResult& result, const CoverageMap& coverage) {
  const CameraIntrinsics& camera = result.calibration.intrinsics;
  const double scale = std::min(1.0, 960.0 / std::max(1, camera.width));
  cv::Mat plot(static_cast<int>(camera.height * scale), static_cast<int>(camera.width * scale), CV_8UC3,
               cv::Scalar(255, 255, 255));
  const double cell_w = static_cast<double>(plot.cols) / coverage.cells_x;
  const double cell_h = static_cast<double>(plot.rows) / coverage.cells_y;
  for (int cy = 0; cy < coverage.cells_y; ++cy) {
    for (int cx = 0; cx < coverage.cells_x; ++cx) {
      const cv::Point a(static_cast<int>(cx * cell_w), static_cast<int>(cy * cell_h));
      const cv::Point b(static_cast<int>((cx + 1) * cell_w) - 1, static_cast<int>((cy + 1) * cell_h) - 1);
      if (coverage.counts[static_cast<std::size_t>(cy * coverage.cells_x + cx)] == 0) {
        cv::rectangle(plot, a, b, cv::Scalar(200, 200, 255), cv::FILLED);  // empty cell: red tint and a cross
        cv::line(plot, a, b, cv::Scalar(0, 0, 255));
        cv::line(plot, {a.x, b.y}, {b.x, a.y}, cv::Scalar(0, 0, 255));
      }
      cv::rectangle(plot, a, b, cv::Scalar(160, 160, 160));
    }
  }
  for (const auto& view : result.views) {
    for (std::size_t i = 0; i < view.corners_px.size(); ++i) {
      if (!view.used || !view.inlier[i]) continue;
      cv::circle(plot,
                 cv::Point(static_cast<int>(view.corners_px[i].x() * scale),
                           static_cast<int>(view.corners_px[i].y() * scale)),
                 1, cv::Scalar(120, 60, 0), cv::FILLED);
    }
  }
  return plot;
}

}  // namespace

CoverageMap ComputeCoverage(const IntrinsicsResult& result, int cells_x, int cells_y) {
  CoverageMap map;
  map.cells_x = cells_x;
  map.cells_y = cells_y;
  map.counts.assign(static_cast<std::size_t>(cells_x * cells_y), 0);
  const CameraIntrinsics& camera = result.calibration.intrinsics;
  for (const auto& view : result.views) {
    if (!view.used) continue;
    for (std::size_t i = 0; i < view.corners_px.size(); ++i) {
      if (!view.inlier[i]) continue;
      const int cx = std::clamp(static_cast<int>((view.corners_px[i].x() + 0.5) * cells_x / camera.width), 0,
                                cells_x - 1);
      const int cy = std::clamp(static_cast<int>((view.corners_px[i].y() + 0.5) * cells_y / camera.height), 0,
                                cells_y - 1);
      ++map.counts[static_cast<std::size_t>(cy * cells_x + cx)];
    }
  }
  map.empty_cells = static_cast<int>(std::count(map.counts.begin(), map.counts.end(), 0));
  const struct {
    const char* name;
    int cx, cy;
  } corners[] = {{"top-left", 0, 0},
                 {"top-right", cells_x - 1, 0},
                 {"bottom-left", 0, cells_y - 1},
                 {"bottom-right", cells_x - 1, cells_y - 1}};
  for (const auto& corner : corners) {
    if (map.counts[static_cast<std::size_t>(corner.cy * cells_x + corner.cx)] == 0) {
      map.empty_corners.emplace_back(corner.name);
    }
  }
  return map;
}

std::vector<std::string> CalibrationWarnings(const IntrinsicsResult& result, const CoverageMap& coverage) {
  std::vector<std::string> warnings = result.warnings;
  if (!coverage.empty_corners.empty()) {
    std::string names;
    for (const auto& name : coverage.empty_corners) names += (names.empty() ? "" : ", ") + name;
    warnings.push_back("no corners in the image's " + names +
                       " corner cell(s): distortion there is extrapolated; add views with the board in those "
                       "corners");
  }
  if (coverage.empty_cells > 0) {
    warnings.push_back(std::to_string(coverage.empty_cells) + " of " +
                       std::to_string(coverage.cells_x * coverage.cells_y) + " image cells hold no corner");
  }
  return warnings;
}

Status WriteIntrinsicsReport(const std::string& dir, const IntrinsicsResult& result) {
  CAMRIG_RETURN_IF_ERROR(MakeDirectories(dir));
  const CoverageMap coverage = ComputeCoverage(result);
  std::ostringstream csv;
  csv << "image,used,corners_detected,corners_used,rms_px,skip_reason\n";
  for (const auto& view : result.views) {
    csv << CsvField(view.source) << "," << (view.used ? 1 : 0) << "," << view.corners_detected << ","
        << view.corners_used << "," << (view.used ? Fixed(view.rms_px, 5) : std::string()) << ","
        << CsvField(view.skip_reason) << "\n";
  }
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(dir + "/views.csv", csv.str()));

  const CameraIntrinsics& c = result.calibration.intrinsics;
  const auto& sd = result.calibration.stddev;
  std::ostringstream text;
  text << "camrig intrinsic calibration\n"
       << "image size " << c.width << " x " << c.height << "\n"
       << "views used " << result.calibration.views_used << " of " << result.views.size() << ", corners used "
       << result.calibration.corners_used << " (" << result.corners_rejected << " rejected as outliers)\n"
       << "RMS reprojection error " << Fixed(result.calibration.rms_px) << " px (OpenCV first estimate "
       << Fixed(result.opencv_rms_px) << " px)\n\n"
       << "parameter      value            stddev (camrig)   stddev (OpenCV)\n";
  const double values[] = {
      c.fx,           c.fy, c.cx, c.cy, c.distortion[0], c.distortion[1], c.distortion[2], c.distortion[3],
      c.distortion[4]};
  for (std::size_t i = 0; i < IntrinsicParameterNames().size(); ++i) {
    const std::string name = IntrinsicParameterNames()[i];
    char line[160];
    std::snprintf(line, sizeof(line), "%-6s %18.8g %18.6g %18.6g\n", name.c_str(), values[i],
                  sd.count(name) ? sd.at(name) : 0.0,
                  result.opencv_stddev.count(name) ? result.opencv_stddev.at(name) : 0.0);
    text << line;
  }
  text << "\nper image (rms px, corners used / detected):\n";
  for (const auto& view : result.views) {
    if (view.used) {
      text << "  " << view.source << ": " << Fixed(view.rms_px) << " px, " << view.corners_used << " / "
           << view.corners_detected << "\n";
    } else {
      text << "  " << view.source << ": skipped (" << view.skip_reason << ")\n";
    }
  }
  const auto warnings = CalibrationWarnings(result, coverage);
  text << "\nwarnings: " << (warnings.empty() ? "none" : "") << "\n";
  for (const auto& w : warnings) text << "  " << w << "\n";
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(dir + "/report.txt", text.str()));
  CAMRIG_RETURN_IF_ERROR(WritePng(dir + "/residuals.png", ResidualPlot(result)));
  CAMRIG_RETURN_IF_ERROR(WritePng(dir + "/coverage.png", CoveragePlot(result, coverage)));
  return OkStatus();
}

}  // namespace camrig::calib
