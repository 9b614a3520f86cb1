// The ChArUco texture and its corner truth: a rendered board's saddle points sit at the projected corners.
#include "render/charuco_texture.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "render/exact_renderer.h"

namespace camrig {
namespace {

CharucoBoard Board() {
  CharucoBoardSpec spec;
  spec.squares_x = 7;
  spec.squares_y = 5;
  spec.square_mm = 20;
  spec.marker_mm = 15;
  spec.dictionary = "DICT_5X5_100";
  auto board = CharucoBoard::Create(spec);
  EXPECT_TRUE(board.ok()) << board.error().message();
  return std::move(*board);
}

CameraIntrinsics Camera() {
  CameraIntrinsics c;
  c.width = 640;
  c.height = 480;
  c.fx = 800;
  c.fy = 801;
  c.cx = 322.3;
  c.cy = 238.1;
  c.distortion = {0.08, -0.15, 0.0005, -0.0003, 0.05};
  return c;
}

TEST(CharucoTexture, BoardWithMarginThenBackground) {
  const CharucoTexture texture(Board(), 10);
  EXPECT_FLOAT_EQ(texture.IntensityAt(-5, 50, 0).value(), 1.0f);  // white margin
  EXPECT_FALSE(texture.IntensityAt(-11, 50, 0).has_value());
  EXPECT_FALSE(texture.IntensityAt(70, 111, 0).has_value());
  const PlaneRect b = texture.Bounds();
  EXPECT_DOUBLE_EQ(b.x1, 150);
  EXPECT_DOUBLE_EQ(b.y1, 110);
}

TEST(CharucoTexture, RenderedCornersAtProjectedTruth) {
  const CharucoBoard board = Board();
  const CharucoTexture texture(board, 20);
  const CameraIntrinsics cam = Camera();
  const Rigid3d pose = LookAtPlane({40, 20, 280}, {70, 50, 0});
  const auto corners = ProjectBoardCorners(board, cam, pose, 10);
  ASSERT_EQ(static_cast<int>(corners.size()), board.num_corners());  // the whole board is in view
  for (std::size_t i = 1; i < corners.size(); ++i) EXPECT_GT(corners[i].id, corners[i - 1].id);

  RenderOptions options;
  options.supersample = 8;
  options.blur_sigma_px = 0.7;
  options.bit_depth = 16;
  auto image = RenderExact(cam, pose, texture, 0, options);
  ASSERT_TRUE(image.ok()) << image.error().message();
  cv::Mat grey;
  image->convertTo(grey, CV_32F, 1.0 / 65535);
  std::vector<cv::Point2f> refined;
  for (const auto& c : corners) {
    refined.emplace_back(static_cast<float>(c.pixel.x() + 0.6), static_cast<float>(c.pixel.y() - 0.5));
  }
  cv::cornerSubPix(grey, refined, cv::Size(4, 4), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  double sum = 0, worst = 0;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const double error = (Eigen::Vector2d(refined[i].x, refined[i].y) - corners[i].pixel).norm();
    sum += error;
    worst = std::max(worst, error);
  }
  std::printf("charuco: %zu corners, cornerSubPix error mean %.4f px, worst %.4f px\n", corners.size(),
              sum / corners.size(), worst);
  // A consistency check of board layout, corner ids and projection (a half-pixel convention error or a
  // flipped axis would be >= 0.5 px off). cornerSubPix has its own sub-pixel-phase bias of ~0.05 px
  // (measured here even frontal without distortion), so this cannot show 0.01 px: the straight-edge and
  // area-centroid tests in exact_renderer_test.cpp do.
  EXPECT_LT(sum / corners.size(), 0.07);
  EXPECT_LT(worst, 0.12);
}

}  // namespace
}  // namespace camrig
