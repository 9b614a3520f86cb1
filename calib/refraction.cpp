#include "calib/refraction.h"

#include <string>

namespace camrig::calib {

Status ValidateWindow(const FlatWindow& window) {
  if (!std::isfinite(window.thickness_mm) || window.thickness_mm < 0) {
    return Error(Errc::kInvalidArgument, "window thickness must be a finite number of mm >= 0, got " +
                                             std::to_string(window.thickness_mm));
  }
  if (!std::isfinite(window.refractive_index) || window.refractive_index < 1 || window.refractive_index > 3) {
    return Error(Errc::kInvalidArgument,
                 "window refractive index must be in [1, 3], got " + std::to_string(window.refractive_index));
  }
  return OkStatus();
}

std::optional<Eigen::Vector2d> PixelToWorldPlaneThroughWindow(const CameraIntrinsics& camera,
                                                              const Rigid3d& cam_from_world,
                                                              const FlatWindow& window,
                                                              const Eigen::Vector2d& pixel) {
  const auto ray = PixelRayInWorld(camera, cam_from_world, pixel);
  if (!ray) return std::nullopt;
  Eigen::Vector2d hit;
  if (!TraceThroughWindowToPlane(ray->origin.data(), ray->direction.data(), window.thickness_mm,
                                 window.refractive_index, hit.data())) {
    return std::nullopt;
  }
  return hit;
}

}  // namespace camrig::calib
