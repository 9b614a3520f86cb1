// The paper's pixel -> mm transform (Eichhorn et al. 2020, section 4.1): undistort, then one rotation, one
// constant scale and one translation in the plane. It ignores perspective, so it is exact only for a camera
// looking squarely at the window; it is here so users can compare it with the ray method (calib/transform.h)
// and see its error, which grows with the camera's tilt.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "common/status.h"
#include "geometry/camera_model.h"

namespace camrig::calib {

// world_xy = scale * rotation * (u', -v') + translation, where (u', v') is the undistorted pixel
// (K applied to the undistorted normalised coordinates). The image's v axis points down and world y up, so v
// is negated first: the remaining map is a proper similarity.
struct SimilarityMap {
  double scale_mm_per_px = 0;
  double rotation_rad = 0;
  Eigen::Vector2d translation_mm = Eigen::Vector2d::Zero();
  double fit_rms_mm = 0;  // residual of the fit over the board corners it was fitted to
  int points_used = 0;

  std::optional<Eigen::Vector2d> Apply(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) const;
};

// The undistorted pixel of `pixel` (nullopt if the distortion cannot be inverted there).
std::optional<Eigen::Vector2d> UndistortPixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel);

// Least-squares similarity (Umeyama) from detected board corners to their world (x, y). Needs >= 3 points
// that are not collinear.
Expected<SimilarityMap> FitSimilarity(const CameraIntrinsics& camera,
                                      const std::vector<Eigen::Vector2d>& pixels,
                                      const std::vector<Eigen::Vector2d>& world_xy);

}  // namespace camrig::calib
