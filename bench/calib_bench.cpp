// Calibration benchmark: N rendered full-resolution views (default 50 at 3280x2464, the Pi camera v2),
// rendered once to a directory, then calibrated end to end (read + detect + calibrate) by camrig (detection
// on all cores, Ceres refinement, covariance) and by a straightforward single-threaded OpenCV loop
// (imread + detect + interpolate + calibrateCameraCharuco). Prints times, the speed-up and both results.
//   bench_calib [--views N] [--width W --height H] [--supersample S] [--dir DIR]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <thread>

#include "board/charuco_board.h"
#include "board/opencv_board.h"
#include "calib/intrinsics.h"
#include "common/clock.h"
#include "render/charuco_texture.h"
#include "render/exact_renderer.h"

#if CAMRIG_OPENCV_OBJDETECT_ARUCO
#include <opencv2/objdetect/charuco_detector.hpp>
#else
#include <opencv2/aruco/charuco.hpp>
#endif

namespace {

using camrig::CameraIntrinsics;
using camrig::Rigid3d;

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Straightforward OpenCV: one image after another, one thread.
double OpenCvLoop(const std::vector<std::string>& paths, const camrig::CharucoBoard& board, int* views_used,
                  cv::Mat* camera_matrix) {
  auto cv_board = camrig::MakeOpenCvBoard(board);
  if (!cv_board.ok()) return -1;
  std::vector<cv::Mat> all_corners, all_ids;
  cv::Size size;
  for (const auto& path : paths) {
    const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (image.empty()) continue;
    size = image.size();
    cv::Mat corners, ids;
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
    cv::aruco::CharucoDetector detector(**cv_board);
    detector.detectBoard(image, corners, ids);
#else
    std::vector<std::vector<cv::Point2f> > marker_corners;
    std::vector<int> marker_ids;
    cv::aruco::detectMarkers(image, (*cv_board)->dictionary, marker_corners, marker_ids);
    if (marker_ids.empty()) continue;
    cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, image, *cv_board, corners, ids);
#endif
    if (ids.total() < 8) continue;
    all_corners.push_back(corners);
    all_ids.push_back(ids);
  }
  *views_used = static_cast<int>(all_corners.size());
  cv::Mat dist;
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
  std::vector<cv::Mat> object_points, image_points;
  for (std::size_t i = 0; i < all_corners.size(); ++i) {
    cv::Mat obj, img;
    (*cv_board)->matchImagePoints(all_corners[i], all_ids[i], obj, img);
    object_points.push_back(obj);
    image_points.push_back(img);
  }
  return cv::calibrateCamera(object_points, image_points, size, *camera_matrix, dist, cv::noArray(),
                             cv::noArray());
#else
  return cv::aruco::calibrateCameraCharuco(all_corners, all_ids, *cv_board, size, *camera_matrix, dist);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  int views = 50, width = 3280, height = 2464, supersample = 2;
  std::string dir = (std::filesystem::temp_directory_path() / "camrig_calib_bench").string();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    const std::string value = argv[i + 1];
    if (flag == "--views")
      views = std::atoi(value.c_str());
    else if (flag == "--width")
      width = std::atoi(value.c_str());
    else if (flag == "--height")
      height = std::atoi(value.c_str());
    else if (flag == "--supersample")
      supersample = std::atoi(value.c_str());
    else if (flag == "--dir")
      dir = value;
    else {
      std::fprintf(stderr, "unknown flag %s\n", flag.c_str());
      return 2;
    }
  }
  camrig::CharucoBoardSpec spec;
  spec.squares_x = 13;
  spec.squares_y = 9;
  spec.square_mm = 20;
  spec.marker_mm = 14;
  auto board = camrig::CharucoBoard::Create(spec);
  if (!board.ok()) return 1;
  CameraIntrinsics truth;
  truth.width = width;
  truth.height = height;
  truth.fx = truth.fy = 2714.0 * width / 3280.0;  // Pi camera v2 with its 3.04 mm lens
  truth.cx = 0.5 * (width - 1) + 7.3;
  truth.cy = 0.5 * (height - 1) - 4.1;
  truth.distortion = {0.18, -0.45, 0.0007, -0.0004, 0.3};

  // Render once (not timed).
  std::filesystem::create_directories(dir);
  const camrig::CharucoTexture texture(*board, 15.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::Vector3d centre(board->width_mm() / 2, board->height_mm() / 2, 0);
  std::vector<std::string> paths;
  std::vector<Rigid3d> poses;
  for (int v = 0; v < views; ++v) {
    const std::string path = dir + "/view" + std::to_string(v) + ".png";
    paths.push_back(path);
    Rigid3d pose;
    do {
      const double tilt = 0.6 * std::abs(unit(rng)), azimuth = M_PI * unit(rng);
      const Eigen::Vector3d look_at = centre + Eigen::Vector3d(50 * unit(rng), 30 * unit(rng), 0);
      const double distance = 330 + 60 * unit(rng);
      Rigid3d roll;
      roll.rotation = (Eigen::AngleAxisd(0.4 * unit(rng), Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(0.15 * unit(rng), Eigen::Vector3d::UnitX()))
                          .toRotationMatrix();
      pose =
          roll * camrig::LookAtPlane(
                     look_at + distance * Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth),
                                                          std::sin(tilt) * std::sin(azimuth), std::cos(tilt)),
                     look_at);
    } while (camrig::ProjectBoardCorners(*board, truth, pose, 10).size() < 40);
    poses.push_back(pose);
    if (std::filesystem::exists(path)) continue;
    camrig::RenderOptions options;
    options.supersample = supersample;
    options.background = 0.4f;
    options.noise_sigma = 0.004;
    options.blur_sigma_px = 0.8;
    options.seed = static_cast<std::uint64_t>(v + 1);
    auto image = camrig::RenderExact(truth, pose, texture, 0.0, options);
    if (!image.ok() || !cv::imwrite(path, *image)) {
      std::fprintf(stderr, "rendering %s failed\n", path.c_str());
      return 1;
    }
    std::fprintf(stderr, "\rrendered %d/%d", v + 1, views);
  }
  std::fprintf(stderr, "\n");

  // camrig, end to end.
  auto start = std::chrono::steady_clock::now();
  camrig::calib::IntrinsicsOptions options;
  options.progress = false;
  const auto observations = camrig::calib::DetectViews(paths, *board, options);
  const double detect_s = Seconds(start);
  auto result = camrig::calib::CalibrateIntrinsics(observations, *board, options);
  const double camrig_s = Seconds(start);
  if (!result.ok()) {
    std::fprintf(stderr, "camrig calibration failed: %s\n", result.error().message().c_str());
    return 1;
  }
  // Straightforward single-threaded OpenCV.
  cv::setNumThreads(1);
  start = std::chrono::steady_clock::now();
  int opencv_views = 0;
  cv::Mat opencv_k;
  const double opencv_rms = OpenCvLoop(paths, *board, &opencv_views, &opencv_k);
  const double opencv_s = Seconds(start);

  // camrig's detected corners against the renderer's truth (not timed).
  int truth_corners = 0;
  double truth_sq = 0;
  for (std::size_t v = 0; v < observations.size(); ++v) {
    std::map<int, Eigen::Vector2d> projected;
    for (const auto& corner : camrig::ProjectBoardCorners(*board, truth, poses[v])) {
      projected[corner.id] = corner.pixel;
    }
    const auto& detection = observations[v].detection;
    for (std::size_t i = 0; i < detection.ids.size(); ++i) {
      const auto it = projected.find(detection.ids[i]);
      if (it == projected.end()) continue;
      truth_sq += (detection.corners_px[i] - it->second).squaredNorm();
      ++truth_corners;
    }
  }

  const auto& c = result->calibration.intrinsics;
  std::printf("views %d at %dx%d, %u hardware threads, OpenCV %s\n", views, width, height,
              std::thread::hardware_concurrency(), CV_VERSION);
  std::printf(
      "camrig:  %.2f s end to end (detection %.2f s, calibration %.2f s), views %d, RMS %.4f px, "
      "fx err %.4f %%, cx err %.3f px, cy err %.3f px\n",
      camrig_s, detect_s, camrig_s - detect_s, result->calibration.views_used, result->calibration.rms_px,
      100 * (c.fx - truth.fx) / truth.fx, c.cx - truth.cx, c.cy - truth.cy);
  std::printf("camrig corners: %d, RMS %.4f px from the renderer's truth\n", truth_corners,
              std::sqrt(truth_sq / std::max(1, truth_corners)));
  std::printf(
      "OpenCV single-threaded loop: %.2f s, views %d, RMS %.4f px, fx err %.4f %%, cx err %.3f px, "
      "cy err %.3f px\n",
      opencv_s, opencv_views, opencv_rms, 100 * (opencv_k.at<double>(0, 0) - truth.fx) / truth.fx,
      opencv_k.at<double>(0, 2) - truth.cx, opencv_k.at<double>(1, 2) - truth.cy);
  std::printf("speed-up %.2fx\n", opencv_s / camrig_s);
  return 0;
}
