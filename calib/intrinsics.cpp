#include "calib/intrinsics.h"

#include <ceres/ceres.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <thread>

#include "calib/covariance.h"
#include "calib/reprojection_cost.h"

namespace camrig::calib {
namespace {

bool IsImageFile(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  static const std::set<std::string> kImageExtensions{".png",  ".jpg", ".jpeg", ".tif",
                                                      ".tiff", ".pgm", ".bmp"};
  return kImageExtensions.count(ext) > 0;
}

ViewObservation DetectOne(const std::string& path, const CharucoBoard& board) {
  ViewObservation view;
  view.source = path;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    view.error = std::filesystem::exists(path, ec) ? "not a regular file" : "no such file";
    return view;
  }
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_GRAYSCALE | cv::IMREAD_ANYDEPTH);
  } catch (const cv::Exception& e) {
    view.error = std::string("unreadable image: ") + e.what();
    return view;
  }
  if (image.empty()) {
    view.error = "unreadable image";
    return view;
  }
  view.width = image.cols;
  view.height = image.rows;
  auto detection = DetectCharuco(image, board);
  if (!detection.ok()) {
    view.error = detection.error().message();
    return view;
  }
  view.detection = std::move(detection).value();
  return view;
}

// Whether the corners span at least two board rows and two board columns (else the view's homography, and
// so its pose, is undetermined).
bool SpansTwoDimensions(const std::vector<int>& ids, int corners_per_row) {
  std::set<int> rows, cols;
  for (int id : ids) {
    rows.insert(id / corners_per_row);
    cols.insert(id % corners_per_row);
  }
  return rows.size() >= 2 && cols.size() >= 2;
}

struct ViewParameters {
  std::array<double, 3> rotation{};
  std::array<double, 3> translation{};
};

// Adds every (inlier) corner of the used views; returns the number of corners added.
int BuildProblem(ceres::Problem* problem, const CharucoBoard& board, std::vector<ViewResult>& views,
                 std::vector<ViewParameters>& poses, double* intrinsics, double* distortion,
                 double huber_px) {
  int corners = 0;
  for (std::size_t v = 0; v < views.size(); ++v) {
    if (!views[v].used) continue;
    for (std::size_t i = 0; i < views[v].ids.size(); ++i) {
      if (!views[v].inlier[i]) continue;
      const Eigen::Vector3d& point = board.CornersWorld()[static_cast<std::size_t>(views[v].ids[i])];
      ceres::LossFunction* loss = huber_px > 0 ? new ceres::HuberLoss(huber_px) : nullptr;
      problem->AddResidualBlock(BoardReprojectionCost::Create(views[v].corners_px[i], point), loss,
                                intrinsics, distortion, poses[v].rotation.data(),
                                poses[v].translation.data());
      ++corners;
    }
  }
  return corners;
}

// The robust pass only has to find the outliers, so it stops early; the final pass (warm-started from it)
// converges fully.
enum class SolvePass { kRobust, kFinal };

Status Solve(ceres::Problem* problem, SolvePass pass) {
  ceres::Solver::Options options;
  // Every residual touches the intrinsics and one view's pose: with the poses eliminated, the reduced
  // system is the 9 x 9 intrinsics block, which a dense Schur complement handles best.
  options.linear_solver_type = ceres::DENSE_SCHUR;
  const double tolerance = pass == SolvePass::kRobust ? 1e-8 : 1e-12;
  options.max_num_iterations = pass == SolvePass::kRobust ? 50 : 200;
  options.function_tolerance = tolerance;
  options.parameter_tolerance = tolerance;
  options.gradient_tolerance = tolerance;
  options.num_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  ceres::Solver::Summary summary;
  ceres::Solve(options, problem, &summary);
  if (!summary.IsSolutionUsable()) {
    return Error(Errc::kInternal, "intrinsics: Ceres refinement failed: " + summary.message);
  }
  return OkStatus();
}

// Residuals of every corner of every used view at the current parameters.
void ComputeResiduals(const CharucoBoard& board, std::vector<ViewResult>& views,
                      const std::vector<ViewParameters>& poses, const double* intrinsics,
                      const double* distortion) {
  for (std::size_t v = 0; v < views.size(); ++v) {
    if (!views[v].used) continue;
    auto& view = views[v];
    view.residuals_px.assign(view.ids.size(), Eigen::Vector2d::Zero());
    for (std::size_t i = 0; i < view.ids.size(); ++i) {
      const BoardReprojectionCost cost(view.corners_px[i],
                                       board.CornersWorld()[static_cast<std::size_t>(view.ids[i])]);
      double r[2] = {0, 0};
      if (cost(intrinsics, distortion, poses[v].rotation.data(), poses[v].translation.data(), r)) {
        view.residuals_px[i] = Eigen::Vector2d(r[0], r[1]);
      } else {
        view.residuals_px[i] = Eigen::Vector2d::Constant(1e9);  // behind the camera: an outlier for sure
      }
    }
  }
}

}  // namespace

Expected<std::vector<std::string>> ExpandImageInputs(const std::vector<std::string>& inputs) {
  std::vector<std::string> out;
  for (const auto& input : inputs) {
    std::error_code ec;
    if (std::filesystem::is_directory(input, ec)) {
      std::vector<std::string> files;
      for (const auto& entry : std::filesystem::directory_iterator(input, ec)) {
        if (entry.is_regular_file() && IsImageFile(entry.path()) &&
            entry.path().filename().string()[0] != '.') {
          files.push_back(entry.path().string());
        }
      }
      if (ec) return Error(Errc::kIo, "listing " + input + ": " + ec.message());
      std::sort(files.begin(), files.end());
      out.insert(out.end(), files.begin(), files.end());
    } else {
      out.push_back(input);
    }
  }
  if (out.empty()) return Error(Errc::kInvalidArgument, "no images given (directories held no image files)");
  return out;
}

std::vector<ViewObservation> DetectViews(const std::vector<std::string>& image_paths,
                                         const CharucoBoard& board, const IntrinsicsOptions& options) {
  std::vector<ViewObservation> views(image_paths.size());
  const unsigned hardware = std::max(1u, std::thread::hardware_concurrency());
  const unsigned threads =
      std::min<unsigned>(options.threads > 0 ? static_cast<unsigned>(options.threads) : hardware,
                         static_cast<unsigned>(std::max<std::size_t>(1, image_paths.size())));
  const bool show_progress = options.progress && isatty(STDERR_FILENO) != 0;
  std::atomic<std::size_t> next{0};
  std::atomic<std::size_t> done{0};
  std::mutex progress_mutex;
  auto worker = [&] {
    for (std::size_t i = next++; i < image_paths.size(); i = next++) {
      views[i] = DetectOne(image_paths[i], board);
      const std::size_t finished = ++done;
      if (show_progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        std::fprintf(stderr, "\rdetecting ChArUco corners: %zu/%zu", finished, image_paths.size());
        std::fflush(stderr);
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& thread : pool) thread.join();
  if (show_progress) std::fprintf(stderr, "\n");
  return views;
}

Expected<IntrinsicsResult> CalibrateIntrinsics(const std::vector<ViewObservation>& observations,
                                               const CharucoBoard& board, const IntrinsicsOptions& options) {
  IntrinsicsResult result;
  const int corners_per_row = board.spec().squares_x - 1;
  int width = 0, height = 0;
  for (const auto& observation : observations) {
    ViewResult view;
    view.source = observation.source;
    view.corners_detected = static_cast<int>(observation.detection.ids.size());
    if (!observation.error.empty()) {
      view.skip_reason = observation.error;
    } else if (view.corners_detected < options.min_corners_per_view) {
      view.skip_reason = "too few corners (" + std::to_string(view.corners_detected) + " < " +
                         std::to_string(options.min_corners_per_view) + ")";
    } else if (!SpansTwoDimensions(observation.detection.ids, corners_per_row)) {
      view.skip_reason = "corners all in one board row or column";
    } else if (width != 0 && (observation.width != width || observation.height != height)) {
      view.skip_reason = "image size " + std::to_string(observation.width) + "x" +
                         std::to_string(observation.height) + " differs from " + std::to_string(width) + "x" +
                         std::to_string(height);
    } else {
      width = observation.width;
      height = observation.height;
      view.used = true;
      view.ids = observation.detection.ids;
      view.corners_px = observation.detection.corners_px;
      view.inlier.assign(view.ids.size(), true);
    }
    result.views.push_back(std::move(view));
  }
  const int usable = static_cast<int>(
      std::count_if(result.views.begin(), result.views.end(), [](const ViewResult& v) { return v.used; }));
  if (usable < options.min_views) {
    return Error(Errc::kInvalidArgument, "intrinsics: only " + std::to_string(usable) +
                                             " usable view(s) of " + std::to_string(observations.size()) +
                                             " (need at least " + std::to_string(options.min_views) + ")");
  }
  if (usable < options.recommended_views) {
    result.warnings.push_back("only " + std::to_string(usable) +
                              " views used; the paper recommends at least " +
                              std::to_string(options.recommended_views));
  }

  // First estimate: OpenCV on the world-frame corners (planar, z = 0).
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  for (const auto& view : result.views) {
    if (!view.used) continue;
    auto& obj = object_points.emplace_back();
    auto& img = image_points.emplace_back();
    for (std::size_t i = 0; i < view.ids.size(); ++i) {
      const Eigen::Vector3d& p = board.CornersWorld()[static_cast<std::size_t>(view.ids[i])];
      obj.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      img.emplace_back(static_cast<float>(view.corners_px[i].x()),
                       static_cast<float>(view.corners_px[i].y()));
    }
  }
  cv::Mat camera_matrix, dist_coeffs, std_intrinsics, std_extrinsics, per_view_errors;
  std::vector<cv::Mat> rvecs, tvecs;
  // Ceres refines it, so OpenCV need not converge tightly: each of its iterations solves the dense normal
  // equations of all 9 + 6 x views parameters by SVD, and 100 iterations at 1e-12 took ~2.5 s for 50 views.
  try {
    result.opencv_rms_px =
        cv::calibrateCamera(object_points, image_points, cv::Size(width, height), camera_matrix, dist_coeffs,
                            rvecs, tvecs, std_intrinsics, std_extrinsics, per_view_errors, 0,
                            cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 1e-6));
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, std::string("intrinsics: OpenCV first estimate failed: ") + e.what());
  }
  CameraIntrinsics& camera = result.calibration.intrinsics;
  camera.width = width;
  camera.height = height;
  std::array<double, 4> intrinsics{camera_matrix.at<double>(0, 0), camera_matrix.at<double>(1, 1),
                                   camera_matrix.at<double>(0, 2), camera_matrix.at<double>(1, 2)};
  std::array<double, 5> distortion{};
  for (int i = 0; i < 5; ++i) distortion[static_cast<std::size_t>(i)] = dist_coeffs.at<double>(i);
  result.opencv_intrinsics = camera;
  result.opencv_intrinsics.fx = intrinsics[0];
  result.opencv_intrinsics.fy = intrinsics[1];
  result.opencv_intrinsics.cx = intrinsics[2];
  result.opencv_intrinsics.cy = intrinsics[3];
  result.opencv_intrinsics.distortion = distortion;
  // OpenCV's order: fx fy cx cy k1 k2 p1 p2 k3 ...
  for (std::size_t i = 0; i < IntrinsicParameterNames().size(); ++i) {
    result.opencv_stddev[IntrinsicParameterNames()[i]] = std_intrinsics.at<double>(static_cast<int>(i));
  }

  std::vector<ViewParameters> poses(result.views.size());
  for (std::size_t v = 0, k = 0; v < result.views.size(); ++v) {
    if (!result.views[v].used) continue;
    for (int j = 0; j < 3; ++j) {
      poses[v].rotation[static_cast<std::size_t>(j)] = rvecs[k].at<double>(j);
      poses[v].translation[static_cast<std::size_t>(j)] = tvecs[k].at<double>(j);
    }
    ++k;
  }

  // Robust joint refinement.
  {
    ceres::Problem problem;
    BuildProblem(&problem, board, result.views, poses, intrinsics.data(), distortion.data(),
                 options.huber_px);
    CAMRIG_RETURN_IF_ERROR(Solve(&problem, SolvePass::kRobust));
  }
  // Outlier rejection against the robust solution's residual scale (median-based, so outliers do not
  // inflate it), then a plain least-squares solve on the inliers.
  ComputeResiduals(board, result.views, poses, intrinsics.data(), distortion.data());
  std::vector<double> norms;
  for (const auto& view : result.views) {
    for (const auto& r : view.residuals_px) norms.push_back(r.norm());
  }
  std::nth_element(norms.begin(), norms.begin() + static_cast<std::ptrdiff_t>(norms.size() / 2), norms.end());
  // For 2-D Gaussian residuals with per-axis σ the norm is Rayleigh: median = σ sqrt(2 ln 2).
  const double sigma = norms[norms.size() / 2] / std::sqrt(2.0 * std::log(2.0));
  const double threshold =
      std::max(options.outlier_sigmas * sigma * std::sqrt(2.0), options.outlier_floor_px);
  for (auto& view : result.views) {
    for (std::size_t i = 0; i < view.ids.size(); ++i) {
      if (view.residuals_px[i].norm() > threshold) {
        view.inlier[i] = false;
        ++result.corners_rejected;
      }
    }
  }

  ceres::Problem problem;
  const int corners =
      BuildProblem(&problem, board, result.views, poses, intrinsics.data(), distortion.data(), 0.0);
  CAMRIG_RETURN_IF_ERROR(Solve(&problem, SolvePass::kFinal));
  CAMRIG_ASSIGN_OR_RETURN(const double variance, ResidualVariance(problem));
  CAMRIG_ASSIGN_OR_RETURN(
      const Eigen::MatrixXd covariance,
      ScaledCovariance(problem, {{intrinsics.data(), 4}, {distortion.data(), 5}}, variance));
  ComputeResiduals(board, result.views, poses, intrinsics.data(), distortion.data());

  camera.fx = intrinsics[0];
  camera.fy = intrinsics[1];
  camera.cx = intrinsics[2];
  camera.cy = intrinsics[3];
  camera.distortion = distortion;
  for (std::size_t i = 0; i < IntrinsicParameterNames().size(); ++i) {
    const Eigen::Index k = static_cast<Eigen::Index>(i);
    result.calibration.stddev[IntrinsicParameterNames()[i]] = std::sqrt(covariance(k, k));
  }
  double sum_sq = 0;
  for (std::size_t v = 0; v < result.views.size(); ++v) {
    auto& view = result.views[v];
    if (!view.used) continue;
    view.cam_from_board = Rigid3d::FromRodrigues(Eigen::Vector3d(poses[v].rotation.data()),
                                                 Eigen::Vector3d(poses[v].translation.data()));
    double view_sq = 0;
    for (std::size_t i = 0; i < view.ids.size(); ++i) {
      if (!view.inlier[i]) continue;
      view_sq += view.residuals_px[i].squaredNorm();
      ++view.corners_used;
    }
    view.rms_px = view.corners_used > 0 ? std::sqrt(view_sq / view.corners_used) : 0.0;
    sum_sq += view_sq;
  }
  result.calibration.rms_px = std::sqrt(sum_sq / std::max(1, corners));
  result.calibration.views_used = usable;
  result.calibration.corners_used = corners;
  return result;
}

}  // namespace camrig::calib
