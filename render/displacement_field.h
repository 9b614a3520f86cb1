// Known motion of the observed material: the truth a DIC measurement is compared with.
//
// The field maps a material point's reference position X0 (at t = 0 with zero offset) to its position
// at time t:  X = X0 + u(X0, t), with
//   u(X0, t) = offset + velocity * t                              (rigid translation)
//            + slip(t) * ramp(n . (X0 + translation - p)) * d     (shear band, optional)
// where the band runs through p along d = (cos angle, sin angle), n = (-sin angle, cos angle),
// ramp goes linearly from 0 (n-coordinate <= -width/2) to 1 (>= +width/2), and
// slip(t) = slip_mm + slip_mm_per_s * t. Material on the +n side slides along +d.
// Because the band slip is along d (perpendicular to n), the inverse is exact in closed form.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <optional>

namespace camrig {

struct ShearBand {
  Eigen::Vector2d point_mm{0, 0};
  double angle_deg = 0;
  double width_mm = 1;  // > 0
  double slip_mm = 0;   // slip at t = 0
  double slip_mm_per_s = 0;
};

class DisplacementField {
 public:
  DisplacementField() = default;

  static DisplacementField Translation(const Eigen::Vector2d& velocity_mm_per_s,
                                       const Eigen::Vector2d& offset_mm = Eigen::Vector2d::Zero());
  DisplacementField& WithShearBand(const ShearBand& band);

  const Eigen::Vector2d& velocity_mm_per_s() const { return velocity_; }
  const Eigen::Vector2d& offset_mm() const { return offset_; }
  const std::optional<ShearBand>& shear_band() const { return band_; }

  // True if u is zero for all t (the renderers then render once and only add noise).
  bool IsIdentity() const;

  // u(X0, t): displacement of the material point whose reference position is X0.
  Eigen::Vector2d DisplacementAt(const Eigen::Vector2d& reference_mm, double t_s) const;
  // X0 + u(X0, t).
  Eigen::Vector2d CurrentOf(const Eigen::Vector2d& reference_mm, double t_s) const {
    return reference_mm + DisplacementAt(reference_mm, t_s);
  }
  // The exact inverse: the reference position X0 of the material at X at time t. Inline: the streaming
  // renderer calls it for every pixel of every frame.
  Eigen::Vector2d ReferenceOf(const Eigen::Vector2d& current_mm, double t_s) const {
    // X = X0 + T + s * ramp(n.(X0 + T - p)) * d, and n.d = 0, so n.(X0 + T) = n.X.
    Eigen::Vector2d reference = current_mm - Translation(t_s);
    if (band_) {
      const double n = band_normal_.dot(current_mm - band_->point_mm);
      reference -= (band_->slip_mm + band_->slip_mm_per_s * t_s) * Ramp(n) * band_direction_;
    }
    return reference;
  }

 private:
  Eigen::Vector2d Translation(double t_s) const { return offset_ + velocity_ * t_s; }
  double Ramp(double n_coordinate) const {
    const double half = 0.5 * band_->width_mm;
    return std::clamp((n_coordinate + half) / band_->width_mm, 0.0, 1.0);
  }

  Eigen::Vector2d velocity_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d offset_ = Eigen::Vector2d::Zero();
  std::optional<ShearBand> band_;
  Eigen::Vector2d band_direction_ = Eigen::Vector2d::UnitX();
  Eigen::Vector2d band_normal_ = Eigen::Vector2d::UnitY();
};

}  // namespace camrig
