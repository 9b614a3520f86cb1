// "Seeded sand": Gaussian dots with seeded random positions, radii and intensities on a dark base, as in
// the synthetic images the paper's DIC noise floors were measured on (white Gaussian dots on black).
// The dot centres are the truth. Static (the reference configuration); wrap it in a DisplacedTexture
// to move it, and take the moved truth from DotCentresAt().
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "common/status.h"
#include "render/displacement_field.h"
#include "render/plane_texture.h"

namespace camrig {

struct SpeckleSpec {
  std::uint64_t seed = 1;
  double density_per_mm2 = 2.0;  // dots per mm^2 of the region
  double min_radius_mm = 0.15;   // radius = 2 sigma of the Gaussian profile
  double max_radius_mm = 0.35;
  float min_intensity = 0.6f;  // peak intensity of a dot, uniform in [min, max]
  float max_intensity = 1.0f;
  float base_intensity = 0.0f;          // between the dots
  PlaneRect region_mm{0, 0, 300, 200};  // dots are placed and the texture exists here
};

struct SpeckleDot {
  Eigen::Vector2d centre_mm;
  double radius_mm;  // 2 sigma
  float intensity;   // peak
};

class SpeckleTexture final : public PlaneTexture {
 public:
  // Validates the spec (positive sizes, intensities in [0, 1], at most 50 million dots).
  static Expected<SpeckleTexture> Create(const SpeckleSpec& spec);

  // I = base + (1 - base) * (1 - prod_i (1 - a_i g_i)), g_i = exp(-d^2 / (2 sigma_i^2)) cut at 4 sigma:
  // overlapping dots saturate smoothly at 1. Inside the region only.
  std::optional<float> IntensityAt(double x_mm, double y_mm, double t_s) const override;
  PlaneRect Bounds() const override { return spec_.region_mm; }

  // IntensityAt on a regular grid: (*out)(j, i) = IntensityAt(x0 + i * step, y0 + j * step), or `outside`
  // where that point is outside the region; out is CV_32FC1, its size sets the grid, step_mm > 0. Splats each
  // dot into the samples within its cut-off with a separable Gaussian, so the cost grows with the dots, not
  // with samples x neighbouring dots (the streaming renderer rasterises millions of samples this way).
  void SampleGrid(double x0_mm, double y0_mm, double step_mm, float outside, cv::Mat* out) const;

  const SpeckleSpec& spec() const { return spec_; }
  const std::vector<SpeckleDot>& dots() const { return dots_; }
  // Truth: the dot centres carried by `motion` to time t.
  std::vector<Eigen::Vector2d> DotCentresAt(const DisplacementField& motion, double t_s) const;

 private:
  explicit SpeckleTexture(const SpeckleSpec& spec) : spec_(spec) {}
  void BuildGrid();

  SpeckleSpec spec_;
  std::vector<SpeckleDot> dots_;  // sorted by grid cell
  // Uniform grid of cell size >= the dots' cut-off radius: a point sees dots of its 3x3 cells only.
  double cell_mm_ = 1;
  int cells_x_ = 1, cells_y_ = 1;
  std::vector<std::uint32_t> cell_start_;  // dots of cell c: [cell_start_[c], cell_start_[c + 1])
};

}  // namespace camrig
