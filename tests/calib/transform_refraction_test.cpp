// Refraction through a flat window, checked against an independent forward solution: the pixel of a world
// point seen through the slab is found from Fermat's principle (the light path of least optical length),
// numerically, and mapped back with the Snell's-law ray trace.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "board/charuco_board.h"
#include "calib/pose.h"
#include "calib/refraction.h"
#include "calib/transform.h"
#include "geometry/camera_model.h"
#include "tests/support/pi_camera.h"

namespace camrig::calib {
namespace {

CameraIntrinsics PiCamera() { return testing_support::PiCameraV2FullResolution(); }

// The point on the window's outer face (z = T) where the light from `world` (on z = 0) to the camera centre
// refracts: the stationary point of the optical path |C - Q| + n |Q - P|. Q lies on the segment between the
// feet of P and C, Q = P + s (C - P) horizontally; the path length is convex in s, so bisection on its
// derivative finds s to machine precision.
Eigen::Vector3d FermatRefractionPoint(const Eigen::Vector3d& camera_centre, const Eigen::Vector3d& world,
                                      const FlatWindow& window) {
  const Eigen::Vector2d w = camera_centre.head<2>() - world.head<2>();
  const double d = w.norm();
  const double h = camera_centre.z() - window.thickness_mm;
  const double t = window.thickness_mm;
  const double n = window.refractive_index;
  if (d < 1e-15) return {world.x(), world.y(), t};
  auto derivative = [&](double s) {
    return -d * d * (1 - s) / std::sqrt((1 - s) * (1 - s) * d * d + h * h) +
           n * d * d * s / std::sqrt(s * s * d * d + t * t);
  };
  double lo = 0, hi = 1;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (derivative(mid) > 0 ? hi : lo) = mid;
  }
  const double s = 0.5 * (lo + hi);
  const Eigen::Vector2d q = world.head<2>() + s * w;
  return {q.x(), q.y(), t};
}

std::optional<Eigen::Vector2d> PixelThroughWindow(const CameraIntrinsics& camera,
                                                  const Rigid3d& cam_from_world, const FlatWindow& window,
                                                  const Eigen::Vector3d& world) {
  const Eigen::Vector3d q = FermatRefractionPoint(cam_from_world.SourceOrigin(), world, window);
  return ProjectToPixel(camera, cam_from_world * q);
}

TEST(TransformRefraction, ObjectPixelObjectRoundTripThroughWindowBelow1e6mm) {
  const CameraIntrinsics camera = PiCamera();
  const FlatWindow windows[] = {{10.0, 1.49}, {25.0, 1.52}, {100.0, 1.49}};
  const Rigid3d poses[] = {LookAtPlane({150, 100, 400}, {150, 100, 0}),
                           LookAtPlane({80, 40, 380}, {150, 110, 0}),     // ~15 degrees of tilt
                           LookAtPlane({-50, 100, 300}, {150, 100, 0})};  // ~34 degrees
  double worst = 0;
  int points = 0;
  for (const auto& window : windows) {
    for (const auto& cam_from_world : poses) {
      for (double x = 40; x <= 260; x += 20) {
        for (double y = 20; y <= 180; y += 20) {
          const Eigen::Vector3d world(x, y, 0);
          const auto pixel = PixelThroughWindow(camera, cam_from_world, window, world);
          ASSERT_TRUE(pixel.has_value());
          if (pixel->x() < 0 || pixel->y() < 0 || pixel->x() > camera.width - 1 ||
              pixel->y() > camera.height - 1) {
            continue;
          }
          const auto back = PixelToWorldPlaneThroughWindow(camera, cam_from_world, window, *pixel);
          ASSERT_TRUE(back.has_value());
          worst = std::max(worst, (*back - world.head<2>()).norm());
          ++points;
        }
      }
    }
  }
  std::printf("window round trip: %d points, worst %.3g mm\n", points, worst);
  EXPECT_GT(points, 300);
  EXPECT_LT(worst, 1e-6);
}

// The window matters: ignoring a 25 mm Perspex window under tilt misplaces points by millimetres, and the
// shift has the size the thin-slab formula predicts at normal incidence, T (1 - 1/n) tan(angle).
TEST(TransformRefraction, IgnoringTheWindowMisplacesPoints) {
  const CameraIntrinsics camera = PiCamera();
  const FlatWindow window{25.0, 1.49};
  const Rigid3d cam_from_world = LookAtPlane({150, 100, 400}, {150, 100, 0});
  const Eigen::Vector3d world(250, 100, 0);
  const auto pixel = PixelThroughWindow(camera, cam_from_world, window, world);
  ASSERT_TRUE(pixel.has_value());
  const auto ignored = PixelToWorldPlane(camera, cam_from_world, *pixel);
  ASSERT_TRUE(ignored.has_value());
  const double shift = (*ignored - world.head<2>()).norm();
  const double tan_angle = 100.0 / 400.0;
  std::printf("ignoring a 25 mm window 100 mm off axis: %.3f mm (paraxial estimate %.3f mm)\n", shift,
              window.thickness_mm * (1 - 1 / window.refractive_index) * tan_angle);
  EXPECT_GT(shift, 1.0);
  EXPECT_NEAR(shift, window.thickness_mm * (1 - 1 / window.refractive_index) * tan_angle, 0.2);
}

TEST(TransformRefraction, IndexOneIsNoWindow) {
  const CameraIntrinsics camera = PiCamera();
  const Rigid3d cam_from_world = LookAtPlane({80, 40, 380}, {150, 110, 0});
  for (double u = 100; u < camera.width; u += 400) {
    for (double v = 100; v < camera.height; v += 400) {
      const auto plain = PixelToWorldPlane(camera, cam_from_world, {u, v});
      const auto slab = PixelToWorldPlaneThroughWindow(camera, cam_from_world, {30.0, 1.0}, {u, v});
      ASSERT_TRUE(plain && slab);
      EXPECT_LT((*plain - *slab).norm(), 1e-9);
    }
  }
}

TEST(TransformRefraction, MapperUsesTheWindow) {
  const CameraIntrinsics camera = PiCamera();
  const FlatWindow window{12.0, 1.52};
  const Rigid3d cam_from_world = LookAtPlane({80, 40, 380}, {150, 110, 0});
  const Eigen::Vector3d world(190, 130, 0);
  const auto pixel = PixelThroughWindow(camera, cam_from_world, window, world);
  ASSERT_TRUE(pixel.has_value());
  const auto mapped = PixelToPlaneMapper::Ray(camera, cam_from_world, window).Map(*pixel);
  ASSERT_TRUE(mapped.has_value());
  EXPECT_LT((*mapped - world.head<2>()).norm(), 1e-6);
}

TEST(TransformRefraction, RejectsBadWindows) {
  EXPECT_FALSE(ValidateWindow({-1.0, 1.5}).ok());
  EXPECT_FALSE(ValidateWindow({10.0, 0.9}).ok());
  EXPECT_FALSE(ValidateWindow({std::nan(""), 1.5}).ok());
  EXPECT_TRUE(ValidateWindow({0.0, 1.0}).ok());
}

// The pose photographed through the window: corners projected through the slab
// by Fermat's principle; the window-aware pose must recover the truth, and
// points mapped through it land where they are.
TEST(TransformRefraction, PoseThroughWindowRecoversTruth) {
  const CameraIntrinsics camera = PiCamera();
  CharucoBoardSpec spec;
  spec.squares_x = 14;
  spec.squares_y = 9;
  spec.square_mm = 15;
  spec.marker_mm = 11;
  auto board = CharucoBoard::Create(spec);
  ASSERT_TRUE(board.ok()) << board.error().message();
  const FlatWindow window{20.0, 1.49};
  const Rigid3d truth = LookAtPlane({40, 30, 360}, {105, 67.5, 0});
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> pixels;
  for (int id = 0; id < board->num_corners(); ++id) {
    const auto pixel =
        PixelThroughWindow(camera, truth, window, board->CornersWorld()[static_cast<std::size_t>(id)]);
    ASSERT_TRUE(pixel.has_value());
    ids.push_back(id);
    pixels.push_back(*pixel);
  }
  PoseOptions with_window;
  with_window.window = window;
  auto pose = EstimateWindowPose(*board, camera, ids, pixels, with_window);
  ASSERT_TRUE(pose.ok()) << pose.error().message();
  auto pinhole = EstimateWindowPose(*board, camera, ids, pixels, {});
  ASSERT_TRUE(pinhole.ok()) << pinhole.error().message();
  const double centre_error = (pose->cam_from_world.SourceOrigin() - truth.SourceOrigin()).norm();
  double worst = 0;
  for (double x = 5; x < board->width_mm(); x += 10) {
    for (double y = 5; y < board->height_mm(); y += 10) {
      const auto pixel = PixelThroughWindow(camera, truth, window, {x, y, 0});
      const auto mapped = PixelToPlaneMapper::Ray(camera, pose->cam_from_world, pose->window).Map(*pixel);
      ASSERT_TRUE(mapped.has_value());
      worst = std::max(worst, (*mapped - Eigen::Vector2d(x, y)).norm());
    }
  }
  std::printf(
      "pose through a 20 mm window: fit RMS %.2g px, camera centre error %.2g "
      "mm, worst mapped point "
      "%.2g mm; a pinhole pose ignoring the window fits with RMS %.3f px, "
      "centre off by %.2f mm\n",
      pose->rms_px, centre_error, worst, pinhole->rms_px,
      (pinhole->cam_from_world.SourceOrigin() - truth.SourceOrigin()).norm());
  EXPECT_LT(centre_error, 1e-6);
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT((pinhole->cam_from_world.SourceOrigin() - truth.SourceOrigin()).norm(), 1.0);
}

}  // namespace
}  // namespace camrig::calib
