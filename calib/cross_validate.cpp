#include "calib/cross_validate.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "geometry/camera_model.h"

namespace camrig::calib {
namespace {

std::optional<Eigen::Vector3d> Ray(const CameraIntrinsics& camera, const Eigen::Vector2d& pixel) {
  const auto normalized = PixelToNormalized(camera, pixel);
  if (!normalized) return std::nullopt;
  return Eigen::Vector3d(normalized->x(), normalized->y(), 1).normalized();
}

// The rotation R minimising sum |R a_i - b_i|^2 (Kabsch).
Eigen::Matrix3d BestRotation(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < a.size(); ++i) h += b[i] * a[i].transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace

Expected<CrossValidation> CrossValidate(const std::vector<ViewObservation>& views, const CharucoBoard& board,
                                        const IntrinsicsOptions& options, int cols) {
  const ScreenedViews screened = ScreenViews(views, board, options);
  std::vector<ViewObservation> halves[2];
  for (std::size_t i = 0, k = 0; i < views.size(); ++i) {
    if (screened.views[i].used) halves[k++ % 2].push_back(views[i]);
  }
  if (halves[1].size() < 2) {
    return Error(Errc::kInvalidArgument,
                 "--cross-validate: " + std::to_string(halves[0].size() + halves[1].size()) +
                     " usable views; two halves of at least 2 need 4");
  }
  IntrinsicsOptions quiet = options;
  quiet.progress = false;
  CrossValidation out;
  std::vector<double> distances;
  for (int h = 0; h < 2; ++h) {
    auto result = CalibrateIntrinsics(halves[h], board, quiet);
    if (!result.ok()) {
      return std::move(result).error().WithContext(std::string("--cross-validate: half ") + (h ? "B" : "A"));
    }
    (h ? out.half_b : out.half_a) = result->calibration.intrinsics;
    (h ? out.views_b : out.views_a) = result->calibration.views_used;
    for (const auto& view : result->views) {
      const Eigen::Vector3d centre(board.width_mm() / 2, board.height_mm() / 2, 0);
      if (view.used) distances.push_back((view.cam_from_board * centre).z());
    }
  }
  const CameraIntrinsics& a = out.half_a;
  const CameraIntrinsics& b = out.half_b;
  out.cols = std::max(1, cols);
  out.step_px = static_cast<double>(a.width) / out.cols;
  out.rows = std::max(1, static_cast<int>(std::lround(a.height / out.step_px)));
  std::vector<Eigen::Vector2d> pixels;
  std::vector<Eigen::Vector3d> rays_a, rays_b;
  std::vector<bool> valid;
  for (int r = 0; r < out.rows; ++r) {
    for (int c = 0; c < out.cols; ++c) {
      const Eigen::Vector2d pixel((c + 0.5) * out.step_px, (r + 0.5) * out.step_px);
      const auto ray_a = Ray(a, pixel);
      const auto ray_b = Ray(b, pixel);
      pixels.push_back(pixel);
      valid.push_back(ray_a && ray_b);
      rays_a.push_back(ray_a.value_or(Eigen::Vector3d::Zero()));
      rays_b.push_back(ray_b.value_or(Eigen::Vector3d::Zero()));
    }
  }
  const Eigen::Matrix3d rotation = BestRotation(rays_a, rays_b);  // invalid rays are zero: no weight
  out.disagreement_px.assign(pixels.size(), std::numeric_limits<double>::quiet_NaN());
  std::vector<double> finite;
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    if (!valid[i]) continue;
    const auto moved = ProjectToPixel(b, rotation * rays_a[i]);
    if (!moved) continue;
    out.disagreement_px[i] = (*moved - pixels[i]).norm();
    finite.push_back(out.disagreement_px[i]);
  }
  out.median_px = Median(finite);
  out.max_px = finite.empty() ? 0 : *std::max_element(finite.begin(), finite.end());
  out.distance_mm = Median(distances);
  out.mm_per_px = out.distance_mm / (0.5 * (a.fx + a.fy));
  return out;
}

}  // namespace camrig::calib
