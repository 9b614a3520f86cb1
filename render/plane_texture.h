// What the renderer draws: a texture on the world plane z = 0 (paper's world frame: x right, y up,
// z towards the camera, millimetres), possibly moving with time.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>

#include "render/displacement_field.h"

namespace camrig {

// An axis-aligned rectangle on the plane, [x0, x1] x [y0, y1] in mm.
struct PlaneRect {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;

  double width() const { return x1 - x0; }
  double height() const { return y1 - y0; }
  bool Contains(double x, double y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

class PlaneTexture {
 public:
  virtual ~PlaneTexture() = default;

  // Intensity in [0, 1] at the world point (x_mm, y_mm) at scene time t_s (seconds); nullopt where
  // the texture does not exist (the renderer draws its background there). Static textures ignore t_s.
  // Must be safe to call concurrently (the renderers call it from several threads).
  virtual std::optional<float> IntensityAt(double x_mm, double y_mm, double t_s) const = 0;

  // Where the texture exists at t = 0; IntensityAt is nullopt outside.
  virtual PlaneRect Bounds() const = 0;

  // How the texture moves; nullptr for a static texture. A moving texture is a static reference
  // texture carried by a displacement field: IntensityAt(X, t) = reference(field.ReferenceOf(X, t)).
  virtual const DisplacementField* Motion() const { return nullptr; }
  virtual const PlaneTexture* Reference() const { return this; }
};

// A static reference texture carried by a displacement field (see PlaneTexture::Motion).
class DisplacedTexture final : public PlaneTexture {
 public:
  DisplacedTexture(std::shared_ptr<const PlaneTexture> reference, DisplacementField motion)
      : reference_(std::move(reference)), motion_(std::move(motion)) {}

  std::optional<float> IntensityAt(double x_mm, double y_mm, double t_s) const override {
    const Eigen::Vector2d x0 = motion_.ReferenceOf({x_mm, y_mm}, t_s);
    return reference_->IntensityAt(x0.x(), x0.y(), 0.0);
  }
  PlaneRect Bounds() const override { return reference_->Bounds(); }
  const DisplacementField* Motion() const override { return &motion_; }
  const PlaneTexture* Reference() const override { return reference_.get(); }

 private:
  std::shared_ptr<const PlaneTexture> reference_;
  DisplacementField motion_;
};

}  // namespace camrig
