// The window pose on rendered boards (render/: exact supersampled renderer, truth known to ~0.01 px).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>

#include "board/charuco_board.h"
#include "calib/charuco_detection.h"
#include "calib/pose.h"
#include "render/charuco_texture.h"
#include "render/exact_renderer.h"

namespace camrig::calib {
namespace {

CameraIntrinsics TestCamera() {
  CameraIntrinsics c;
  c.width = 1280;
  c.height = 960;
  c.fx = 1100.0;
  c.fy = 1099.2;
  c.cx = 642.3;
  c.cy = 477.8;
  c.distortion = {0.12, -0.30, 0.0008, -0.0005, 0.15};
  return c;
}

CharucoBoard TestBoard() {
  CharucoBoardSpec spec;
  spec.squares_x = 11;
  spec.squares_y = 9;
  spec.square_mm = 15;
  spec.marker_mm = 11;
  spec.dictionary = "DICT_5X5_100";
  auto board = CharucoBoard::Create(spec);
  EXPECT_TRUE(board.ok()) << board.error().message();
  return *board;
}

// A camera `distance` mm in front of the board centre, tilted by `tilt_deg` about the board's vertical axis
// and `pitch_deg` about its horizontal axis.
Rigid3d ViewOf(const CharucoBoard& board, double distance, double tilt_deg, double pitch_deg) {
  const Eigen::Vector3d centre(board.width_mm() / 2, board.height_mm() / 2, 0);
  const double t = tilt_deg * M_PI / 180, p = pitch_deg * M_PI / 180;
  const Eigen::Vector3d offset(distance * std::sin(t) * std::cos(p), -distance * std::sin(p),
                               distance * std::cos(t) * std::cos(p));
  return LookAtPlane(centre + offset, centre);
}

cv::Mat Render(const CharucoBoard& board, const CameraIntrinsics& camera, const Rigid3d& pose, double noise,
               std::uint64_t seed, int supersample = 4) {
  const CharucoTexture texture(board, 10.0);
  RenderOptions options;
  options.supersample = supersample;
  options.background = 0.35f;
  options.blur_sigma_px = 0.6;
  options.noise_sigma = noise;
  options.seed = seed;
  auto image = RenderExact(camera, pose, texture, 0, options);
  EXPECT_TRUE(image.ok()) << image.error().message();
  return *image;
}

// Local image scale at a world point of the plane (px per mm), from the true camera.
double PixelsPerMm(const CameraIntrinsics& camera, const Rigid3d& pose, const Eigen::Vector3d& world) {
  const auto p0 = ProjectToPixel(camera, pose * world);
  const auto px = ProjectToPixel(camera, pose * (world + Eigen::Vector3d(0.5, 0, 0)));
  const auto py = ProjectToPixel(camera, pose * (world + Eigen::Vector3d(0, 0.5, 0)));
  return ((*px - *p0).norm() + (*py - *p0).norm());  // mean over x and y of px per 0.5 mm, times 2
}

TEST(PoseRender, PoseImageWorldPointsWithin0p07PxEquivalentRms) {
  const CameraIntrinsics camera = TestCamera();
  const CharucoBoard board = TestBoard();
  const struct { double tilt, pitch; } views[] = {{0, 0}, {15, 5}, {30, -10}};
  for (const auto& view : views) {
    const Rigid3d truth = ViewOf(board, 230, view.tilt, view.pitch);
    const cv::Mat image = Render(board, camera, truth, 0.0, 1, /*supersample=*/6);
    auto detection = DetectCharuco(image, board);
    ASSERT_TRUE(detection.ok()) << detection.error().message();
    auto pose = EstimateWindowPose(board, camera, detection->ids, detection->corners_px, {});
    ASSERT_TRUE(pose.ok()) << pose.error().message();
    // Map every corner detected in the pose image back to the plane with the estimated pose and compare with
    // where it truly is: the whole chain detection -> PnP -> Ceres -> ray/plane, in px-equivalents (the miss
    // in mm times the true local image scale there).
    double sum_sq_px = 0, sum_sq_mm = 0, sum_sq_pose_only_px = 0;
    int n = 0;
    for (std::size_t i = 0; i < detection->ids.size(); ++i) {
      const Eigen::Vector3d world = board.CornersWorld()[static_cast<std::size_t>(detection->ids[i])];
      const auto mapped = PixelToWorldPlane(camera, pose->cam_from_world, detection->corners_px[i]);
      ASSERT_TRUE(mapped.has_value());
      const double err_mm = (*mapped - world.head<2>()).norm();
      const double scale = PixelsPerMm(camera, truth, world);
      sum_sq_mm += err_mm * err_mm;
      sum_sq_px += err_mm * scale * err_mm * scale;
      // The pose alone: the corner's true pixel (renderer truth) through the estimated pose.
      const auto true_pixel = ProjectToPixel(camera, truth * world);
      const auto mapped_truth = PixelToWorldPlane(camera, pose->cam_from_world, *true_pixel);
      ASSERT_TRUE(mapped_truth.has_value());
      const double pose_px = (*mapped_truth - world.head<2>()).norm() * scale;
      sum_sq_pose_only_px += pose_px * pose_px;
      ++n;
    }
    ASSERT_GT(n, 40);
    const double rms_px = std::sqrt(sum_sq_px / n), rms_mm = std::sqrt(sum_sq_mm / n);
    const double angle_deg =
        Eigen::AngleAxisd(pose->cam_from_world.rotation * truth.rotation.transpose()).angle() * 180 / M_PI;
    const double centre_mm = (pose->cam_from_world.SourceOrigin() - truth.SourceOrigin()).norm();
    std::printf(
        "tilt %2.0f pitch %3.0f: %d corners used, fit RMS %.4f px; "
        "detected corners on the plane RMS "
        "%.4f px-equiv (%.5f mm), pose alone %.4f px-equiv; rotation "
        "error %.4f deg, camera centre "
        "error %.3f mm\n",
        view.tilt, view.pitch, pose->corners_used, pose->rms_px, rms_px, rms_mm,
        std::sqrt(sum_sq_pose_only_px / n), angle_deg, centre_mm);
    EXPECT_LT(rms_px, 0.07);
  }
}

TEST(PoseRender, WorldFrameIsThePapers) {
  const CameraIntrinsics camera = TestCamera();
  const CharucoBoard board = TestBoard();
  const Rigid3d truth = ViewOf(board, 250, 8, 4);
  const cv::Mat image = Render(board, camera, truth, 0.0, 2);
  auto pose = EstimateWindowPoseFromImage(image, board, camera, {});
  ASSERT_TRUE(pose.ok()) << pose.error().message();
  // The camera is in front of the board: z > 0 (z = x × y towards the camera).
  const Eigen::Vector3d centre = pose->cam_from_world.SourceOrigin();
  EXPECT_GT(centre.z(), 200);
  EXPECT_NEAR(pose->cam_from_world.rotation.determinant(), 1.0, 1e-12);
  // World +y is image up and +x image right, with the estimated pose...
  const Eigen::Vector3d mid(board.width_mm() / 2, board.height_mm() / 2, 0);
  const auto at_mid = ProjectToPixel(camera, pose->cam_from_world * mid);
  const auto up = ProjectToPixel(camera, pose->cam_from_world * (mid + Eigen::Vector3d(0, 20, 0)));
  const auto right = ProjectToPixel(camera, pose->cam_from_world * (mid + Eigen::Vector3d(20, 0, 0)));
  ASSERT_TRUE(at_mid && up && right);
  EXPECT_LT(up->y(), at_mid->y() - 50);
  EXPECT_GT(right->x(), at_mid->x() + 50);
  // ...and the origin (outer lower-left corner of the board) maps to the lower left of the image.
  const auto origin = ProjectToPixel(camera, pose->cam_from_world * Eigen::Vector3d::Zero());
  ASSERT_TRUE(origin.has_value());
  EXPECT_LT(origin->x(), camera.width / 2.0);
  EXPECT_GT(origin->y(), camera.height / 2.0);
  EXPECT_LT((pose->cam_from_world.SourceOrigin() - truth.SourceOrigin()).norm(), 1.0);
}

// The predicted standard deviations of the pose against the scatter over repeated noisy renders of one view.
TEST(PoseRender, PredictedStddevMatchesScatterOverNoisyRenders) {
  const CameraIntrinsics camera = TestCamera();
  const CharucoBoard board = TestBoard();
  const Rigid3d truth = ViewOf(board, 260, 20, 8);
  const CharucoTexture texture(board, 10.0);
  RenderOptions options;
  options.supersample = 6;
  options.background = 0.35f;
  options.blur_sigma_px = 0.8;
  options.noise_sigma = 0.03;
  auto irradiance = RenderIrradiance(camera, truth, texture, 0, options);
  ASSERT_TRUE(irradiance.ok()) << irradiance.error().message();
  constexpr int kRenders = 30;
  std::vector<Eigen::Matrix<double, 6, 1>> estimates;
  Eigen::Matrix<double, 6, 1> predicted_sum = Eigen::Matrix<double, 6, 1>::Zero();
  for (int i = 0; i < kRenders; ++i) {
    options.seed = 100 + static_cast<std::uint64_t>(i);
    auto image = FinishImage(*irradiance, options);
    ASSERT_TRUE(image.ok());
    auto pose = EstimateWindowPoseFromImage(*image, board, camera, {});
    ASSERT_TRUE(pose.ok()) << pose.error().message();
    Eigen::Matrix<double, 6, 1> p;
    p << pose->cam_from_world.Rodrigues(), pose->cam_from_world.translation;
    estimates.push_back(p);
    for (int k = 0; k < 6; ++k) predicted_sum[k] += pose->stddev[static_cast<std::size_t>(k)];
  }
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero();
  for (const auto& e : estimates) mean += e / kRenders;
  Eigen::Matrix<double, 6, 1> var = Eigen::Matrix<double, 6, 1>::Zero();
  for (const auto& e : estimates) var += (e - mean).cwiseAbs2() / (kRenders - 1);
  const char* names[6] = {"rx", "ry", "rz", "tx", "ty", "tz"};
  for (int k = 0; k < 6; ++k) {
    const double predicted = predicted_sum[k] / kRenders;
    const double scatter = std::sqrt(var[k]);
    std::printf("%s: predicted stddev %.3g, scatter over %d renders %.3g, ratio %.2f\n", names[k], predicted,
                kRenders, scatter, predicted / scatter);
    EXPECT_GT(predicted / scatter, 0.7) << names[k];
    EXPECT_LT(predicted / scatter, 1.4) << names[k];
  }
}

TEST(PoseRender, BadPhotosAreClearErrors) {
  const CameraIntrinsics camera = TestCamera();
  const CharucoBoard board = TestBoard();
  // No board in the image.
  const cv::Mat blank(camera.height, camera.width, CV_8UC1, cv::Scalar(128));
  auto none = EstimateWindowPoseFromImage(blank, board, camera, {});
  EXPECT_FALSE(none.ok());
  // The board rendered with one dictionary, looked for with another.
  const cv::Mat image = Render(board, camera, ViewOf(board, 230, 0, 0), 0.0, 3);
  CharucoBoardSpec other = board.spec();
  other.dictionary = "DICT_4X4_100";
  auto wrong_board = CharucoBoard::Create(other);
  ASSERT_TRUE(wrong_board.ok());
  auto wrong = EstimateWindowPoseFromImage(image, *wrong_board, camera, {});
  EXPECT_FALSE(wrong.ok());
  // An image of another size than the calibration.
  const cv::Mat small(100, 100, CV_8UC1, cv::Scalar(0));
  auto size = EstimateWindowPoseFromImage(small, board, camera, {});
  ASSERT_FALSE(size.ok());
  EXPECT_NE(size.error().message().find("1280x960"), std::string::npos) << size.error().message();
  // Too few corners.
  auto few = EstimateWindowPose(board, camera, {0, 1, 2}, {{1, 1}, {2, 2}, {3, 3}}, {});
  EXPECT_FALSE(few.ok());
}

}  // namespace
}  // namespace camrig::calib
