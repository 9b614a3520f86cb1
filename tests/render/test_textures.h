// Analytic textures for testing the renderers against geometric truth.
#pragma once

#include "render/plane_texture.h"

namespace camrig::testing {

// White where x >= edge_x, black elsewhere: a straight edge on the plane.
class HalfPlaneTexture final : public PlaneTexture {
 public:
  explicit HalfPlaneTexture(double edge_x) : edge_x_(edge_x) {}
  std::optional<float> IntensityAt(double x, double, double) const override {
    return x >= edge_x_ ? 1.0f : 0.0f;
  }
  PlaneRect Bounds() const override { return {-1e6, -1e6, 1e6, 1e6}; }

 private:
  double edge_x_;
};

// A white axis-aligned rectangle on black; texture exists everywhere.
class RectangleTexture final : public PlaneTexture {
 public:
  explicit RectangleTexture(PlaneRect rect, float inside = 1.0f, float outside = 0.0f)
      : rect_(rect), inside_(inside), outside_(outside) {}
  std::optional<float> IntensityAt(double x, double y, double) const override {
    return rect_.Contains(x, y) ? inside_ : outside_;
  }
  PlaneRect Bounds() const override { return {-1e6, -1e6, 1e6, 1e6}; }

 private:
  PlaneRect rect_;
  float inside_, outside_;
};

class UniformTexture final : public PlaneTexture {
 public:
  explicit UniformTexture(float value) : value_(value) {}
  std::optional<float> IntensityAt(double, double, double) const override { return value_; }
  PlaneRect Bounds() const override { return {-1e6, -1e6, 1e6, 1e6}; }

 private:
  float value_;
};

}  // namespace camrig::testing
