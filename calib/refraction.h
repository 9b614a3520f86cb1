// A flat observation window between the camera and the measurement plane, and rays refracted through it.
//
// Geometry (the paper's rigs, world frame of calib/pose.h): the window is a slab of glass or Perspex of
// thickness T and refractive index n, parallel to the measurement plane z = 0, occupying 0 <= z <= T. Its
// inner face is the measurement plane itself: the soil (and, when the pose photo is taken, the ChArUco board)
// is pressed against the inside of the window. Its outer face z = T faces the camera, which is in air
// (n = 1) at z > T. A camera ray is refracted at the outer face (Snell's law), crosses the slab and meets
// the measurement plane at the inner face; nothing is refracted there because the board/soil is in contact.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <optional>

#include "common/status.h"
#include "geometry/camera_model.h"

namespace camrig::calib {

struct FlatWindow {
  double thickness_mm = 0;
  double refractive_index = 1;
};

// Thickness >= 0 and finite, index in [1, 3] (air .. beyond any window material).
Status ValidateWindow(const FlatWindow& window);

// Traces a ray (origin in world coordinates above the window, direction with dz < 0, any length) through the
// window slab to the measurement plane z = 0. Writes the hit's (x, y). Returns false when the ray does not
// travel towards the plane or starts inside the slab. Templated so Ceres can differentiate it.
template <typename T>
bool TraceThroughWindowToPlane(const T* origin, const T* direction, double thickness_mm,
                               double refractive_index, T* hit_xy) {
  using std::sqrt;
  if (!(direction[2] < T(0)) || origin[2] < T(thickness_mm)) return false;
  // Enter the slab at its outer face z = T.
  const T to_face = (T(thickness_mm) - origin[2]) / direction[2];
  const T entry_x = origin[0] + to_face * direction[0];
  const T entry_y = origin[1] + to_face * direction[1];
  // Snell at a face with normal z: the tangential part of the unit direction shrinks by 1/n.
  const T norm =
      sqrt(direction[0] * direction[0] + direction[1] * direction[1] + direction[2] * direction[2]);
  const T tx = direction[0] / (norm * T(refractive_index));
  const T ty = direction[1] / (norm * T(refractive_index));
  const T tz = sqrt(T(1) - tx * tx - ty * ty);  // > 0 for n >= 1
  hit_xy[0] = entry_x + tx / tz * T(thickness_mm);
  hit_xy[1] = entry_y + ty / tz * T(thickness_mm);
  return true;
}

// Pixel -> (x, y) on the measurement plane through the window (PixelToWorldPlane of geometry/ plus the slab).
std::optional<Eigen::Vector2d> PixelToWorldPlaneThroughWindow(const CameraIntrinsics& camera,
                                                              const Rigid3d& cam_from_world,
                                                              const FlatWindow& window,
                                                              const Eigen::Vector2d& pixel);

}  // namespace camrig::calib
