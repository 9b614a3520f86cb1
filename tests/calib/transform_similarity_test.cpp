// The paper's rotation + constant scale + translation against the ray method, as the camera tilts away from
// looking squarely at the window. Both are calibrated from the same board corners (projected exactly through
// a distorted camera) and evaluated on points across the board.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "calib/similarity.h"
#include "calib/transform.h"
#include "geometry/camera_model.h"
#include "tests/support/pi_camera.h"

namespace camrig::calib {
namespace {

CameraIntrinsics PiCamera() { return testing_support::PiCameraV2FullResolution(); }

struct TiltErrors {
  double similarity_max_mm = 0;
  double ray_max_mm = 0;
};

// A camera 400 mm from the board centre, tilted by `tilt_deg` about the board's vertical axis.
TiltErrors ErrorsAtTilt(double tilt_deg) {
  const CameraIntrinsics camera = PiCamera();
  const Eigen::Vector3d centre(120, 85, 0);
  const double tilt = tilt_deg * M_PI / 180;
  const Rigid3d cam_from_world =
      LookAtPlane(centre + Eigen::Vector3d(400 * std::sin(tilt), 0, 400 * std::cos(tilt)), centre);
  // Board corners: a 7 mm chessboard, 24 x 17 squares.
  std::vector<Eigen::Vector2d> pixels, world;
  for (int i = 1; i < 24; ++i) {
    for (int j = 1; j < 17; ++j) {
      const Eigen::Vector3d corner(7.0 * i, 7.0 * j, 0);
      const auto pixel = ProjectToPixel(camera, cam_from_world * corner);
      EXPECT_TRUE(pixel.has_value());
      pixels.push_back(*pixel);
      world.push_back(corner.head<2>());
    }
  }
  const auto similarity = FitSimilarity(camera, pixels, world);
  EXPECT_TRUE(similarity.ok());
  const auto sim_mapper = PixelToPlaneMapper::Similarity(camera, *similarity);
  const auto ray_mapper = PixelToPlaneMapper::Ray(camera, cam_from_world);
  TiltErrors errors;
  for (double x = 10; x <= 160; x += 5) {
    for (double y = 10; y <= 110; y += 5) {
      const Eigen::Vector2d truth(x, y);
      const auto pixel = ProjectToPixel(camera, cam_from_world * Eigen::Vector3d(x, y, 0));
      EXPECT_TRUE(pixel.has_value());
      const auto by_similarity = sim_mapper.Map(*pixel);
      const auto by_ray = ray_mapper.Map(*pixel);
      EXPECT_TRUE(by_similarity && by_ray);
      errors.similarity_max_mm = std::max(errors.similarity_max_mm, (*by_similarity - truth).norm());
      errors.ray_max_mm = std::max(errors.ray_max_mm, (*by_ray - truth).norm());
    }
  }
  return errors;
}

TEST(TransformSimilarity, ErrorGrowsWithTiltWhileRayStaysExact) {
  const double tilts[] = {0, 5, 10, 20};
  double previous = -1;
  std::vector<double> per_sine;
  for (const double tilt : tilts) {
    const TiltErrors e = ErrorsAtTilt(tilt);
    if (tilt > 0) per_sine.push_back(e.similarity_max_mm / std::sin(tilt * M_PI / 180));
    std::printf("tilt %4.1f deg: similarity max error %.4f mm, ray max error %.2g mm\n", tilt,
                e.similarity_max_mm, e.ray_max_mm);
    EXPECT_LT(e.ray_max_mm, 1e-6) << "tilt " << tilt;
    EXPECT_GT(e.similarity_max_mm, previous) << "tilt " << tilt;
    previous = e.similarity_max_mm;
    if (tilt == 0) {
      // Square-on, perspective is a similarity up to the pixel aspect: fx and fy differ by 0.05 %, which a
      // single scale cannot follow (0.05 % of the ~90 mm field radius is ~0.02-0.05 mm).
      EXPECT_LT(e.similarity_max_mm, 0.05);
    }
    if (tilt == 20) {
      EXPECT_GT(e.similarity_max_mm, 1.0);  // millimetres of error over a 160 mm field
    }
  }
  // Keystone error of a similarity is first order in the tilt: max error / sin(tilt) nearly constant.
  for (const double ratio : per_sine) {
    std::printf("similarity max error / sin(tilt): %.3f mm\n", ratio);
    EXPECT_NEAR(ratio / per_sine.front(), 1.0, 0.25);
  }
}

TEST(TransformSimilarity, FitRejectsDegenerateInput) {
  CameraIntrinsics camera = PiCamera();
  camera.distortion = {0, 0, 0, 0, 0};  // so that collinear pixels stay collinear once undistorted
  EXPECT_FALSE(FitSimilarity(camera, {{1, 1}, {2, 2}}, {{0, 0}, {1, 1}}).ok());
  EXPECT_FALSE(FitSimilarity(camera, {{100, 100}, {200, 200}, {300, 300}}, {{0, 0}, {1, 1}, {2, 2}}).ok());
  EXPECT_FALSE(FitSimilarity(camera, {{100, 100}, {200, 200}, {300, 100}}, {{0, 0}, {1, 1}}).ok());
}

}  // namespace
}  // namespace camrig::calib
