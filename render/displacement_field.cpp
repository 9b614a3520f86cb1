#include "render/displacement_field.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace camrig {

DisplacementField DisplacementField::Translation(const Eigen::Vector2d& velocity_mm_per_s,
                                                 const Eigen::Vector2d& offset_mm) {
  DisplacementField field;
  field.velocity_ = velocity_mm_per_s;
  field.offset_ = offset_mm;
  return field;
}

DisplacementField& DisplacementField::WithShearBand(const ShearBand& band) {
  band_ = band;
  const double angle = band.angle_deg * std::numbers::pi / 180.0;
  band_direction_ = Eigen::Vector2d(std::cos(angle), std::sin(angle));
  band_normal_ = Eigen::Vector2d(-std::sin(angle), std::cos(angle));
  return *this;
}

bool DisplacementField::IsIdentity() const {
  const bool no_band = !band_ || (band_->slip_mm == 0 && band_->slip_mm_per_s == 0);
  return no_band && velocity_.isZero(0) && offset_.isZero(0);
}

Eigen::Vector2d DisplacementField::DisplacementAt(const Eigen::Vector2d& reference_mm, double t_s) const {
  const Eigen::Vector2d translation = Translation(t_s);
  Eigen::Vector2d u = translation;
  if (band_) {
    const double n = band_normal_.dot(reference_mm + translation - band_->point_mm);
    u += (band_->slip_mm + band_->slip_mm_per_s * t_s) * Ramp(n) * band_direction_;
  }
  return u;
}

}  // namespace camrig
