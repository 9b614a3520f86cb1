// ChArUco corner detection: the one place that knows whether OpenCV is 4.6 (contrib aruco functions) or
// 4.7+ (objdetect cv::aruco::CharucoDetector). Markers are detected and ChArUco corners interpolated (on
// frames larger than 2000 px, in an image reduced by an integer factor); OpenCV's +0.5 px offset of
// those corners (its pixel-corner-origin convention) is removed (OpenCvCharucoCornerOffsetPx), then every
// corner is refined at full resolution with cornerSubPix and a saddle-point fit (unbiased on oblique corners,
// where cornerSubPix is off by ~0.05-0.1 px). The result is in camrig's pixel convention: the centre of the
// top-left pixel is (0, 0).
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "board/charuco_board.h"
#include "common/status.h"

namespace camrig::calib {

struct CharucoDetection {
  std::vector<int> ids;                     // ChArUco corner ids (index into CharucoBoard::CornersWorld())
  std::vector<Eigen::Vector2d> corners_px;  // pixel-centre convention, unbiased on every OpenCV version
  int markers_found = 0;                    // board markers detected
};

struct DetectionOptions {
  // Refine every interpolated corner (false: OpenCV's corners as they come, with only the version's offset
  // removed, always found at full resolution; for measuring OpenCV itself). Corners that do not refine to a
  // saddle point are dropped.
  bool refine = true;
};

// The offset OpenCV's ChArUco interpolation adds to a corner's true pixel-centre position, (0.5, 0.5) on
// OpenCV 4.6 to 4.10 (subtracted by DetectCharuco). Measured on rendered boards by detection_accuracy_test.
Eigen::Vector2d OpenCvCharucoCornerOffsetPx();

// Every marker of a dictionary seen in an image, whether or not its id belongs to the board: the evidence
// calib/board_check.h needs when board.yaml does not describe the printed board.
struct MarkerSightings {
  std::vector<int> ids;
  std::vector<std::array<Eigen::Vector2d, 4>> corners_px;  // the printed marker's TL, TR, BR, BL
};

// Detects the board in an 8-bit or 16-bit grey (or BGR) image. Errors: empty image, no markers of the
// board's dictionary (wrong dictionary or board not in the image), no ChArUco corner interpolated.
// `sightings` (optional) receives every marker of the dictionary found, also when the result is an error.
Expected<CharucoDetection> DetectCharuco(const cv::Mat& grey, const CharucoBoard& board,
                                         const DetectionOptions& options = {},
                                         MarkerSightings* sightings = nullptr);

// The markers of `dictionary` alone (no board), at full resolution: for naming the dictionary of a print.
Expected<MarkerSightings> DetectMarkers(const cv::Mat& image, const std::string& dictionary);

}  // namespace camrig::calib
