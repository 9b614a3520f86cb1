// A Raspberry Pi camera v2 (IMX219, 3.04 mm lens, 1.12 um pixels) at full resolution, with a slightly
// off-centre principal point and realistic distortion: the camera the mapping tests calibrate against.
#pragma once

#include "geometry/camera_model.h"

namespace camrig::testing_support {

inline CameraIntrinsics PiCameraV2FullResolution() {
  CameraIntrinsics c;
  c.width = 3280;
  c.height = 2464;
  c.fx = 2714.3;
  c.fy = 2712.9;
  c.cx = 1646.7;
  c.cy = 1227.4;
  c.distortion = {0.18, -0.45, 0.0012, -0.0008, 0.30};
  return c;
}

}  // namespace camrig::testing_support
