// ChArUco detection against the renderer's truth: corners within 0.05 px RMS, unbiased on this OpenCV
// version (the +0.5 px shift of OpenCV's interpolated corners, in OpenCV 4.6's contrib aruco and in 4.7+'s
// objdetect CharucoDetector alike, measured and removed), for new and legacy-pattern boards, and clear
// errors for a wrong dictionary or a board that is not in the image.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>

#include "board/charuco_board.h"
#include "board/opencv_board.h"
#include "calib/charuco_detection.h"
#include "render/charuco_texture.h"
#include "render/exact_renderer.h"

namespace camrig::calib {
namespace {

CharucoBoard TestBoard(const std::string& dictionary = "DICT_5X5_100") {
  CharucoBoardSpec spec;
  spec.squares_x = 9;
  spec.squares_y = 7;
  spec.square_mm = 20;
  spec.marker_mm = 14;
  spec.dictionary = dictionary;
  auto board = CharucoBoard::Create(spec);
  EXPECT_TRUE(board.ok());
  return *board;
}

// An even number of rows, where the legacy layout differs (OpenCV 4.7+: setLegacyPattern(true)).
CharucoBoard LegacyBoard() {
  CharucoBoardSpec spec;
  spec.squares_x = 9;
  spec.squares_y = 6;
  spec.square_mm = 20;
  spec.marker_mm = 14;
  spec.dictionary = "DICT_5X5_100";
  spec.legacy_pattern = true;
  auto board = CharucoBoard::Create(spec);
  EXPECT_TRUE(board.ok());
  return *board;
}

// Which OpenCV ChArUco implementation this build uses; both shift their corners (see
// OpenCvCharucoCornerOffsetPx): measured 4.6.0 about (0.49, 0.49) px, 4.10.0 (0.486, 0.496) px.
const char* OpenCvGeneration() {
  return CAMRIG_OPENCV_OBJDETECT_ARUCO ? "objdetect CharucoDetector (OpenCV >= 4.7)"
                                       : "contrib aruco::interpolateCornersCharuco (OpenCV 4.6)";
}

CameraIntrinsics TestCamera() {
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 610;
  camera.fy = 608;
  camera.cx = 322.4;
  camera.cy = 236.8;
  camera.distortion = {-0.12, 0.09, 0.0008, -0.0006, -0.02};
  return camera;
}

struct RenderedView {
  Rigid3d cam_from_world;
  cv::Mat image;
};

// Oblique views at several distances and rolls, each with the whole board in the image.
std::vector<RenderedView> RenderViews(const CharucoBoard& board) {
  const CharucoTexture texture(board, 15.0);
  std::vector<RenderedView> out;
  const Eigen::Vector3d centre(board.width_mm() / 2, board.height_mm() / 2, 0);
  const Eigen::Vector3d offsets[] = {{0.3, -0.7, 330}, {-80, 40, 300}, {70, 90, 340}, {110, -60, 310}};
  const double rolls_deg[] = {0, 12, -20, 7};
  for (int k = 0; k < 4; ++k) {
    const Rigid3d look = LookAtPlane(centre + offsets[k], centre + Eigen::Vector3d(1.3 * k, -0.9 * k, 0));
    Rigid3d roll;
    roll.rotation = Eigen::AngleAxisd(rolls_deg[k] * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    RenderOptions options;
    options.supersample = 6;
    options.background = 0.5f;
    options.noise_sigma = 0.004;
    options.seed = 100 + static_cast<std::uint64_t>(k);
    auto image = RenderExact(TestCamera(), roll * look, texture, 0.0, options);
    EXPECT_TRUE(image.ok()) << image.error().message();
    out.push_back({roll * look, *image});
  }
  return out;
}

const std::vector<RenderedView>& SharpViews() {
  static const std::vector<RenderedView> views = RenderViews(TestBoard());
  return views;
}

const std::vector<RenderedView>& LegacyViews() {
  static const std::vector<RenderedView> views = RenderViews(LegacyBoard());
  return views;
}

struct ErrorStats {
  int corners = 0;
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  double rms = 0;
  double max = 0;
};

ErrorStats Measure(const DetectionOptions& options, const CharucoBoard& board = TestBoard(),
                   const std::vector<RenderedView>& views = SharpViews()) {
  ErrorStats stats;
  double sum_sq = 0;
  for (const auto& view : views) {
    auto detection = DetectCharuco(view.image, board, options);
    EXPECT_TRUE(detection.ok()) << detection.error().message();
    if (!detection.ok()) continue;
    const auto truth = ProjectBoardCorners(board, TestCamera(), view.cam_from_world);
    for (std::size_t i = 0; i < detection->ids.size(); ++i) {
      const auto it = std::find_if(truth.begin(), truth.end(),
                                   [&](const ProjectedCorner& c) { return c.id == detection->ids[i]; });
      EXPECT_NE(it, truth.end()) << "detected corner id " << detection->ids[i] << " is not in the image";
      if (it == truth.end()) continue;
      const Eigen::Vector2d error = detection->corners_px[i] - it->pixel;
      stats.bias += error;
      sum_sq += error.squaredNorm();
      stats.max = std::max(stats.max, error.norm());
      ++stats.corners;
    }
  }
  if (stats.corners > 0) {
    stats.bias /= stats.corners;
    stats.rms = std::sqrt(sum_sq / stats.corners);
  }
  return stats;
}

TEST(DetectionAccuracy, SharpRendersWithin005PxRmsOfTruth) {
  const ErrorStats stats = Measure({});
  std::printf("refined corners: %d, RMS %.4f px, max %.4f px, bias (%.4f, %.4f) px\n", stats.corners,
              stats.rms, stats.max, stats.bias.x(), stats.bias.y());
  EXPECT_GE(stats.corners, 4 * 40);  // 48 inner corners per view, nearly all found
  EXPECT_LT(stats.rms, 0.05);
  EXPECT_LT(stats.bias.norm(), 0.01);
}

TEST(DetectionAccuracy, LegacyPatternBoardWithin005PxRmsOfTruth) {
  const ErrorStats stats = Measure({}, LegacyBoard(), LegacyViews());
  std::printf("legacy 9x6 board, refined corners: %d, RMS %.4f px, max %.4f px, bias (%.4f, %.4f) px\n",
              stats.corners, stats.rms, stats.max, stats.bias.x(), stats.bias.y());
  EXPECT_GE(stats.corners, 4 * 32);  // 40 inner corners per view, nearly all found
  EXPECT_LT(stats.rms, 0.05);
  EXPECT_LT(stats.bias.norm(), 0.01);
}

// OpenCV's raw interpolated corners against the renderer's truth: the shift this OpenCV generation adds,
// and that what DetectCharuco removes leaves them unbiased. Fails if a release changes its convention.
void ExpectRawOffsetRemoved(const char* what, const CharucoBoard& board,
                            const std::vector<RenderedView>& views) {
  DetectionOptions raw;
  raw.refine = false;
  const ErrorStats stats = Measure(raw, board, views);
  const Eigen::Vector2d offset = OpenCvCharucoCornerOffsetPx();
  const Eigen::Vector2d opencv_shift = stats.bias + offset;  // what OpenCV itself returned
  std::printf(
      "OpenCV %s, %s, %s board: raw interpolated corners shifted by (%.4f, %.4f) px (measured, %d corners), "
      "(%.2f, %.2f) px removed; after removal bias (%.4f, %.4f), RMS %.4f px\n",
      CV_VERSION, OpenCvGeneration(), what, opencv_shift.x(), opencv_shift.y(), stats.corners, offset.x(),
      offset.y(), stats.bias.x(), stats.bias.y(), stats.rms);
  EXPECT_GE(stats.corners, 4 * 30);
  EXPECT_LT(std::abs(stats.bias.x()), 0.05)
      << "OpenCvCharucoCornerOffsetPx() is wrong for OpenCV " << CV_VERSION << " (" << OpenCvGeneration()
      << "): it shifts x by " << opencv_shift.x() << " px";
  EXPECT_LT(std::abs(stats.bias.y()), 0.05)
      << "OpenCvCharucoCornerOffsetPx() is wrong for OpenCV " << CV_VERSION << " (" << OpenCvGeneration()
      << "): it shifts y by " << opencv_shift.y() << " px";
}

TEST(DetectionAccuracy, OpenCvInterpolationOffsetIsMeasuredAndRemoved) {
  ExpectRawOffsetRemoved("9x7", TestBoard(), SharpViews());
}

TEST(DetectionAccuracy, OpenCvInterpolationOffsetIsMeasuredAndRemovedOnLegacyBoards) {
  ExpectRawOffsetRemoved("legacy 9x6", LegacyBoard(), LegacyViews());
}

TEST(DetectionErrors, WrongDictionaryIsAnError) {
  const CharucoBoard wrong = TestBoard("DICT_4X4_50");
  auto detection = DetectCharuco(SharpViews()[0].image, wrong);
  ASSERT_FALSE(detection.ok());
  EXPECT_NE(detection.error().message().find("DICT_4X4_50"), std::string::npos)
      << detection.error().message();
}

TEST(DetectionErrors, BoardNotInImageIsAnError) {
  const CharucoBoard board = TestBoard();
  // The camera looks at the plane far away from the board.
  const CharucoTexture texture(board, 15.0);
  const Rigid3d away = LookAtPlane(Eigen::Vector3d(900, 900, 300), Eigen::Vector3d(900, 900, 0));
  RenderOptions options;
  options.supersample = 2;
  options.background = 0.6f;
  options.noise_sigma = 0.01;
  auto image = RenderExact(TestCamera(), away, texture, 0.0, options);
  ASSERT_TRUE(image.ok());
  auto detection = DetectCharuco(*image, board);
  ASSERT_FALSE(detection.ok());
  EXPECT_EQ(detection.error().code(), Errc::kNotFound);
  EXPECT_FALSE(DetectCharuco(cv::Mat(), board).ok());
}

TEST(DetectionErrors, SixteenBitAndColourImagesAreAccepted) {
  const CharucoBoard board = TestBoard();
  cv::Mat wide, colour;
  SharpViews()[1].image.convertTo(wide, CV_16U, 257.0);
  cv::Mat channels[] = {SharpViews()[1].image, SharpViews()[1].image, SharpViews()[1].image};
  cv::merge(channels, 3, colour);
  auto reference = DetectCharuco(SharpViews()[1].image, board);
  auto from_wide = DetectCharuco(wide, board);
  auto from_colour = DetectCharuco(colour, board);
  ASSERT_TRUE(reference.ok() && from_wide.ok() && from_colour.ok());
  EXPECT_EQ(from_wide->ids, reference->ids);
  EXPECT_EQ(from_colour->ids, reference->ids);
}

}  // namespace
}  // namespace camrig::calib
