#include "calib/similarity.h"

#include <Eigen/Geometry>
#include <cmath>
#include <string>

namespace camrig::calib {
namespace {

Eigen::Vector2d FlipV(const Eigen::Vector2d& undistorted) {
  return {undistorted.x(), -undistorted.y()};
}

}  // namespace

std::optional<Eigen::Vector2d> UndistortPixel(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) {
  const auto normalized = PixelToNormalized(camera, pixel);
  if (!normalized) return std::nullopt;
  return Eigen::Vector2d(camera.fx * normalized->x() + camera.cx, camera.fy * normalized->y() + camera.cy);
}

std::optional<Eigen::Vector2d> SimilarityMap::Apply(const CameraIntrinsics& camera,
                                                    const Eigen::Vector2d& pixel) const {
  const auto undistorted = UndistortPixel(camera, pixel);
  if (!undistorted) return std::nullopt;
  return scale_mm_per_px * (Eigen::Rotation2Dd(rotation_rad) * FlipV(*undistorted)) + translation_mm;
}

Expected<SimilarityMap> FitSimilarity(const CameraIntrinsics& camera,
                                      const std::vector<Eigen::Vector2d>& pixels,
                                      const std::vector<Eigen::Vector2d>& world_xy) {
  if (pixels.size() != world_xy.size()) {
    return Error(Errc::kInvalidArgument, "similarity fit: " + std::to_string(pixels.size()) + " pixels but " +
                                             std::to_string(world_xy.size()) + " world points");
  }
  if (pixels.size() < 3) {
    return Error(Errc::kInvalidArgument,
                 "similarity fit: needs at least 3 points, got " + std::to_string(pixels.size()));
  }
  // Least squares in closed form: with centred source a_i and target b_i as complex numbers,
  // s·e^{iθ} = Σ conj(a_i)·b_i / Σ |a_i|² (the 2-D case of Umeyama's method).
  std::vector<Eigen::Vector2d> src;
  src.reserve(pixels.size());
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    const auto undistorted = UndistortPixel(camera, pixels[i]);
    if (!undistorted) {
      return Error(Errc::kInvalidArgument, "similarity fit: cannot undistort pixel " + std::to_string(i));
    }
    src.push_back(FlipV(*undistorted));
  }
  const double n = static_cast<double>(src.size());
  Eigen::Vector2d src_mean = Eigen::Vector2d::Zero(), dst_mean = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) {
    src_mean += src[i] / n;
    dst_mean += world_xy[i] / n;
  }
  double sxx = 0, syy = 0, sxy = 0, num_re = 0, num_im = 0;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Eigen::Vector2d a = src[i] - src_mean, b = world_xy[i] - dst_mean;
    sxx += a.x() * a.x();
    syy += a.y() * a.y();
    sxy += a.x() * a.y();
    num_re += a.x() * b.x() + a.y() * b.y();
    num_im += a.x() * b.y() - a.y() * b.x();
  }
  // Collinear points leave the rotation undetermined: the scatter's smaller eigenvalue vanishes.
  const double half_trace = 0.5 * (sxx + syy);
  const double smaller = half_trace - std::sqrt(0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy);
  if (!(smaller > 1e-12 * half_trace))
    return Error(Errc::kInvalidArgument, "similarity fit: the points are collinear");
  SimilarityMap map;
  map.scale_mm_per_px = std::hypot(num_re, num_im) / (sxx + syy);
  map.rotation_rad = std::atan2(num_im, num_re);
  map.translation_mm = dst_mean - map.scale_mm_per_px * (Eigen::Rotation2Dd(map.rotation_rad) * src_mean);
  map.points_used = static_cast<int>(src.size());
  double sum_sq = 0;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Eigen::Vector2d mapped =
        map.scale_mm_per_px * (Eigen::Rotation2Dd(map.rotation_rad) * src[i]) + map.translation_mm;
    sum_sq += (mapped - world_xy[i]).squaredNorm();
  }
  map.fit_rms_mm = std::sqrt(sum_sq / n);
  return map;
}

}  // namespace camrig::calib
