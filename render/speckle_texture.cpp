#include "render/speckle_texture.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

namespace camrig {
namespace {

constexpr double kCutoffSigmas = 4.0;  // exp(-8) = 3e-4 of the peak: below 0.1 LSB at 8 bits

}  // namespace

Expected<SpeckleTexture> SpeckleTexture::Create(const SpeckleSpec& spec) {
  const PlaneRect& r = spec.region_mm;
  if (!(r.width() > 0 && r.height() > 0)) {
    return Error(Errc::kInvalidArgument, "speckle region must have positive width and height");
  }
  if (!(spec.density_per_mm2 > 0)) return Error(Errc::kInvalidArgument, "speckle density must be > 0");
  if (!(spec.min_radius_mm > 0 && spec.max_radius_mm >= spec.min_radius_mm)) {
    return Error(Errc::kInvalidArgument, "speckle dot radii must satisfy 0 < min <= max");
  }
  const auto in_unit = [](float v) { return v >= 0.0f && v <= 1.0f; };
  if (!in_unit(spec.min_intensity) || !in_unit(spec.max_intensity) ||
      spec.min_intensity > spec.max_intensity || !in_unit(spec.base_intensity)) {
    return Error(Errc::kInvalidArgument, "speckle intensities must lie in [0, 1] with min <= max");
  }
  const double count = std::round(spec.density_per_mm2 * r.width() * r.height());
  if (count > 5e7) {
    return Error(Errc::kInvalidArgument, "speckle would have " + std::to_string(count) +
                                             " dots (limit 5e7): lower density or region");
  }
  SpeckleTexture texture(spec);
  std::mt19937_64 rng(spec.seed);
  std::uniform_real_distribution<double> ux(r.x0, r.x1), uy(r.y0, r.y1);
  std::uniform_real_distribution<double> radius(spec.min_radius_mm, spec.max_radius_mm);
  std::uniform_real_distribution<float> intensity(spec.min_intensity, spec.max_intensity);
  texture.dots_.reserve(static_cast<std::size_t>(count));
  for (std::size_t i = 0; i < static_cast<std::size_t>(count); ++i) {
    SpeckleDot dot;
    dot.centre_mm = {ux(rng), uy(rng)};
    dot.radius_mm = radius(rng);
    dot.intensity = intensity(rng);
    texture.dots_.push_back(dot);
  }
  texture.BuildGrid();
  return texture;
}

void SpeckleTexture::BuildGrid() {
  const PlaneRect& r = spec_.region_mm;
  cell_mm_ = kCutoffSigmas * 0.5 * spec_.max_radius_mm;
  // Keep the grid to a sane size for huge regions of tiny dots.
  while ((r.width() / cell_mm_) * (r.height() / cell_mm_) > 4e7) cell_mm_ *= 2;
  cells_x_ = std::max(1, static_cast<int>(std::ceil(r.width() / cell_mm_)));
  cells_y_ = std::max(1, static_cast<int>(std::ceil(r.height() / cell_mm_)));
  const auto cell_of = [&](const SpeckleDot& d) {
    const int cx = std::clamp(static_cast<int>((d.centre_mm.x() - r.x0) / cell_mm_), 0, cells_x_ - 1);
    const int cy = std::clamp(static_cast<int>((d.centre_mm.y() - r.y0) / cell_mm_), 0, cells_y_ - 1);
    return static_cast<std::size_t>(cy) * cells_x_ + cx;
  };
  std::vector<std::uint32_t> counts(static_cast<std::size_t>(cells_x_) * cells_y_ + 1, 0);
  for (const auto& d : dots_) ++counts[cell_of(d) + 1];
  for (std::size_t c = 1; c < counts.size(); ++c) counts[c] += counts[c - 1];
  cell_start_ = counts;
  std::vector<SpeckleDot> sorted(dots_.size());
  for (const auto& d : dots_) sorted[counts[cell_of(d)]++] = d;
  dots_ = std::move(sorted);
}

std::optional<float> SpeckleTexture::IntensityAt(double x_mm, double y_mm, double /*t_s*/) const {
  const PlaneRect& r = spec_.region_mm;
  if (!r.Contains(x_mm, y_mm)) return std::nullopt;
  const int cx = std::min(static_cast<int>((x_mm - r.x0) / cell_mm_), cells_x_ - 1);
  const int cy = std::min(static_cast<int>((y_mm - r.y0) / cell_mm_), cells_y_ - 1);
  double dark = 1.0;  // prod (1 - a_i g_i)
  for (int gy = std::max(0, cy - 1); gy <= std::min(cells_y_ - 1, cy + 1); ++gy) {
    const std::size_t row = static_cast<std::size_t>(gy) * cells_x_;
    const std::uint32_t begin = cell_start_[row + std::max(0, cx - 1)];
    const std::uint32_t end = cell_start_[row + std::min(cells_x_ - 1, cx + 1) + 1];
    for (std::uint32_t i = begin; i < end; ++i) {
      const SpeckleDot& d = dots_[i];
      const double dx = x_mm - d.centre_mm.x();
      const double dy = y_mm - d.centre_mm.y();
      const double d2 = dx * dx + dy * dy;
      const double sigma = 0.5 * d.radius_mm;
      if (d2 > kCutoffSigmas * kCutoffSigmas * sigma * sigma) continue;
      dark *= 1.0 - d.intensity * std::exp(-d2 / (2 * sigma * sigma));
    }
  }
  const double base = spec_.base_intensity;
  return static_cast<float>(base + (1.0 - base) * (1.0 - dark));
}

void SpeckleTexture::SampleGrid(double x0_mm, double y0_mm, double step_mm, float outside,
                                cv::Mat* out) const {
  const int cols = out->cols, rows = out->rows;
  if (cols <= 0 || rows <= 0) return;
  const PlaneRect& r = spec_.region_mm;
  std::vector<double> dark(static_cast<std::size_t>(cols) * rows, 1.0);  // prod (1 - a_i g_i)
  // Only the cells whose dots can reach the grid (dots are sorted by cell, cells row-major).
  const double reach = kCutoffSigmas * 0.5 * spec_.max_radius_mm;
  const auto cell_index = [&](double v, double origin, int count) {
    return static_cast<int>(std::clamp(std::floor((v - origin) / cell_mm_), 0.0, count - 1.0));
  };
  const int cx0 = cell_index(x0_mm - reach, r.x0, cells_x_);
  const int cx1 = cell_index(x0_mm + (cols - 1) * step_mm + reach, r.x0, cells_x_);
  const int cy0 = cell_index(y0_mm - reach, r.y0, cells_y_);
  const int cy1 = cell_index(y0_mm + (rows - 1) * step_mm + reach, r.y0, cells_y_);
  std::vector<double> gx, dx2;
  for (int cy = cy0; cy <= cy1; ++cy) {
    const std::size_t row = static_cast<std::size_t>(cy) * cells_x_;
    for (std::uint32_t d = cell_start_[row + cx0]; d < cell_start_[row + cx1 + 1]; ++d) {
      const SpeckleDot& dot = dots_[d];
      const double sigma = 0.5 * dot.radius_mm;
      const double cut = kCutoffSigmas * sigma, cut2 = cut * cut;
      const double inv_two_var = 1.0 / (2 * sigma * sigma);
      const int i0 = std::max(0, static_cast<int>(std::ceil((dot.centre_mm.x() - cut - x0_mm) / step_mm)));
      const int i1 =
          std::min(cols - 1, static_cast<int>(std::floor((dot.centre_mm.x() + cut - x0_mm) / step_mm)));
      const int j0 = std::max(0, static_cast<int>(std::ceil((dot.centre_mm.y() - cut - y0_mm) / step_mm)));
      const int j1 =
          std::min(rows - 1, static_cast<int>(std::floor((dot.centre_mm.y() + cut - y0_mm) / step_mm)));
      if (i0 > i1 || j0 > j1) continue;
      // exp(-(dx^2 + dy^2) / 2 sigma^2) = exp(-dx^2 / 2 sigma^2) exp(-dy^2 / 2 sigma^2).
      gx.resize(static_cast<std::size_t>(i1 - i0 + 1));
      dx2.resize(gx.size());
      for (int i = i0; i <= i1; ++i) {
        const double dx = x0_mm + i * step_mm - dot.centre_mm.x();
        dx2[static_cast<std::size_t>(i - i0)] = dx * dx;
        gx[static_cast<std::size_t>(i - i0)] = std::exp(-dx * dx * inv_two_var);
      }
      for (int j = j0; j <= j1; ++j) {
        const double dy = y0_mm + j * step_mm - dot.centre_mm.y();
        const double dy2 = dy * dy;
        const double peak_gy = dot.intensity * std::exp(-dy2 * inv_two_var);
        double* dark_row = dark.data() + static_cast<std::size_t>(j) * cols;
        for (int i = i0; i <= i1; ++i) {
          const std::size_t k = static_cast<std::size_t>(i - i0);
          if (dx2[k] + dy2 > cut2) continue;  // the same cut-off as IntensityAt
          dark_row[i] *= 1.0 - peak_gy * gx[k];
        }
      }
    }
  }
  const double base = spec_.base_intensity;
  for (int j = 0; j < rows; ++j) {
    const double y = y0_mm + j * step_mm;
    const double* dark_row = dark.data() + static_cast<std::size_t>(j) * cols;
    float* row = out->ptr<float>(j);
    for (int i = 0; i < cols; ++i) {
      row[i] = r.Contains(x0_mm + i * step_mm, y)
                   ? static_cast<float>(base + (1.0 - base) * (1.0 - dark_row[i]))
                   : outside;
    }
  }
}

std::vector<Eigen::Vector2d> SpeckleTexture::DotCentresAt(const DisplacementField& motion, double t_s) const {
  std::vector<Eigen::Vector2d> out;
  out.reserve(dots_.size());
  for (const auto& d : dots_) out.push_back(motion.CurrentOf(d.centre_mm, t_s));
  return out;
}

}  // namespace camrig
