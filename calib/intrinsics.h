// Intrinsic calibration from many photos of the ChArUco board (paper, section 3, steps 1-3).
//
// Detection runs on all cores (one image per task). Views that cannot be read, or with too few corners, are
// skipped and listed. OpenCV's calibrateCamera gives the first estimate; Ceres then refines the intrinsics
// (fx fy cx cy, k1 k2 p1 p2 k3) and every view's pose jointly with a Huber loss, rejects outlier corners
// (residual > max(3σ, 1 px)), and re-solves by plain least squares on the inliers, whose covariance, scaled
// by σ² = Σr² / (2N − P), gives each parameter's standard deviation.
#pragma once

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "board/charuco_board.h"
#include "calib/camera_yaml.h"
#include "calib/charuco_detection.h"
#include "common/status.h"
#include "geometry/camera_model.h"

namespace camrig::calib {

struct IntrinsicsOptions {
  int min_corners_per_view = 8;  // fewer: the view is skipped
  int min_views = 5;             // fewer usable views: error
  int recommended_views = 50;    // fewer: warning (the paper's minimum)
  double huber_px = 1.0;
  double outlier_sigmas = 3.0;  // corners with residual > max(outlier_sigmas σ, outlier_floor_px) are dropped
  double outlier_floor_px = 1.0;
  int threads = 0;       // detection threads; 0 = all cores
  bool progress = true;  // progress line on stderr (only when stderr is a terminal)
};

// One image's detection (or why it has none).
struct ViewObservation {
  std::string source;  // file name, for messages and the report
  std::string error;   // non-empty: unreadable or no board; the view is skipped
  int width = 0, height = 0;
  CharucoDetection detection;
};

struct ViewResult {
  std::string source;
  bool used = false;
  std::string skip_reason;  // why a view was not used
  int corners_detected = 0;
  int corners_used = 0;    // after outlier rejection
  double rms_px = 0;       // RMS residual norm of its inlier corners
  Rigid3d cam_from_board;  // board = world frame
  std::vector<int> ids;    // detected corners ...
  std::vector<Eigen::Vector2d> corners_px;
  std::vector<Eigen::Vector2d> residuals_px;  // ... projected - observed, final solution
  std::vector<bool> inlier;
};

struct IntrinsicsResult {
  CameraCalibration calibration;
  std::vector<ViewResult> views;  // one per input, in input order
  std::vector<std::string> warnings;
  int corners_rejected = 0;
  double opencv_rms_px = 0;  // OpenCV's first estimate, for the report
  CameraIntrinsics opencv_intrinsics;
  std::map<std::string, double> opencv_stddev;  // OpenCV's own (overstated on 4.6) standard deviations
};

// The image files named by `inputs`: files as given, directories expanded to their image files (png, jpg,
// jpeg, tif, tiff, pgm, bmp), sorted. Paths that do not exist are kept (and later skipped as unreadable).
Expected<std::vector<std::string>> ExpandImageInputs(const std::vector<std::string>& inputs);

// Reads and detects every image on `options.threads` threads.
std::vector<ViewObservation> DetectViews(const std::vector<std::string>& image_paths,
                                         const CharucoBoard& board, const IntrinsicsOptions& options);

// Calibrates from detections. Error when fewer than options.min_views views are usable.
Expected<IntrinsicsResult> CalibrateIntrinsics(const std::vector<ViewObservation>& views,
                                               const CharucoBoard& board, const IntrinsicsOptions& options);

}  // namespace camrig::calib
