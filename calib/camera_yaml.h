// camera.yaml: the ROS camera_info layout (image_width, image_height, camera_matrix, distortion_model:
// plumb_bob, distortion_coefficients, rectification_matrix, projection_matrix) plus camrig's evidence:
// rms_px, views_used, corners_used, stddev (one standard deviation per parameter), covariance (the 9 x 9
// covariance of fx fy cx cy k1 k2 p1 p2 k3, row-major, for calib/uncertainty.h) and provenance
// (calib/provenance.h).
#pragma once

#include <Eigen/Core>
#include <array>
#include <map>
#include <optional>
#include <string>

#include "calib/provenance.h"
#include "common/status.h"
#include "geometry/camera_model.h"

namespace camrig::calib {

struct CameraCalibration {
  CameraIntrinsics intrinsics;
  double rms_px = 0;
  int views_used = 0;
  int corners_used = 0;
  std::map<std::string, double> stddev;                   // keys fx fy cx cy k1 k2 p1 p2 k3
  std::optional<Eigen::Matrix<double, 9, 9>> covariance;  // same order; absent in plain camera_info files
  std::optional<Provenance> provenance;                   // written when set; read when present
};

// The parameter names, in the order of camrig's parameter vector: fx fy cx cy k1 k2 p1 p2 k3.
const std::array<const char*, 9>& IntrinsicParameterNames();

// Reads a camera.yaml (also a plain ROS camera_info file: the camrig keys are optional). Errors name
// file:line: key.
Expected<CameraCalibration> ReadCameraYaml(const std::string& path);
Status WriteCameraYaml(const std::string& path, const CameraCalibration& calibration);

}  // namespace camrig::calib
