// Object -> pixel -> object through the whole transform path (field of points with displacements), with a
// distorted, tilted camera: the ray method must give back the world points and displacements exactly.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "calib/field_io.h"
#include "calib/transform.h"
#include "geometry/camera_model.h"
#include "tests/support/pi_camera.h"

namespace camrig::calib {
namespace {

CameraIntrinsics PiCamera() { return testing_support::PiCameraV2FullResolution(); }

TEST(TransformRoundTrip, ObjectPixelObjectBelow1e6mm) {
  const CameraIntrinsics camera = PiCamera();
  const Rigid3d cam_from_world = LookAtPlane({40, -30, 420}, {150, 100, 0});
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> x(60, 240), y(40, 170), d(-2, 2);
  PixelField field;
  field.has_displacement = true;
  std::vector<Eigen::Vector2d> world_truth, displacement_truth;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d start(x(rng), y(rng), 0);
    const Eigen::Vector3d moved = start + Eigen::Vector3d(d(rng), d(rng), 0);
    const auto p0 = ProjectToPixel(camera, cam_from_world * start);
    const auto p1 = ProjectToPixel(camera, cam_from_world * moved);
    ASSERT_TRUE(p0 && p1);
    PixelPoint point;
    point.source_line = i + 2;
    point.pixel = *p0;
    point.displacement_px = *p1 - *p0;
    field.points.push_back(point);
    world_truth.push_back(start.head<2>());
    displacement_truth.push_back((moved - start).head<2>());
  }
  const TransformResult result = TransformField(field, PixelToPlaneMapper::Ray(camera, cam_from_world));
  ASSERT_EQ(result.mapped_count, 2000);
  double worst_position = 0, worst_displacement = 0;
  for (std::size_t i = 0; i < result.mapped.size(); ++i) {
    ASSERT_TRUE(result.mapped[i].has_value());
    worst_position = std::max(worst_position, (result.mapped[i]->position_mm - world_truth[i]).norm());
    worst_displacement =
        std::max(worst_displacement, (*result.mapped[i]->displacement_mm - displacement_truth[i]).norm());
  }
  std::printf("object->pixel->object: worst position %.3g mm, worst displacement %.3g mm\n", worst_position,
              worst_displacement);
  EXPECT_LT(worst_position, 1e-6);
  EXPECT_LT(worst_displacement, 1e-6);
}

TEST(TransformRoundTrip, PointsOffThePlaneAreReportedByLine) {
  const CameraIntrinsics camera = PiCamera();
  // Looking almost along the plane: the top of the image sees the sky.
  const Rigid3d cam_from_world = LookAtPlane({150, -400, 60}, {150, 100, 0});
  PixelField field;
  PixelPoint below;
  below.source_line = 2;
  below.pixel = {1640, 2400};
  PixelPoint above;
  above.source_line = 3;
  above.pixel = {1640, 10};
  field.points = {below, above};
  const TransformResult result = TransformField(field, PixelToPlaneMapper::Ray(camera, cam_from_world));
  EXPECT_EQ(result.mapped_count, 1);
  ASSERT_EQ(result.off_plane_lines.size(), 1u);
  EXPECT_EQ(result.off_plane_lines[0], 3);
}

}  // namespace
}  // namespace camrig::calib
