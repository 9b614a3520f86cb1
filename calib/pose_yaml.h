// pose.yaml, written by `camrig-calib pose` and read by `transform`:
//   rvec: [rx, ry, rz]                      Rodrigues vector of R (rad)
//   tvec_mm: [tx, ty, tz]                   t (mm); x_cam = R · x_world + t
//   rotation: {rows: 3, cols: 3, data: [...]}  R, row-major
//   camera_position_mm: [x, y, z]           the camera centre in the world frame (z > 0), for information
//   rms_px, corners_used, corners_rejected
//   stddev: {rx, ry, rz, tx, ty, tz}        rad and mm
//   image_width, image_height
//   window: {thickness_mm, refractive_index}  only if the board was photographed through a window
//   similarity: {scale_mm_per_px, rotation_rad, translation_mm: [x, y], fit_rms_mm, points_used}
#pragma once

#include <string>

#include "calib/pose.h"
#include "common/status.h"

namespace camrig::calib {

Status WritePoseYaml(const std::string& path, const WindowPose& pose);
// Errors name file:line: key. rvec and rotation must agree (1e-6), rotation must be orthonormal.
Expected<WindowPose> ReadPoseYaml(const std::string& path);

}  // namespace camrig::calib
