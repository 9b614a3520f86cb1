// Intensity centroid of a bright blob on a dark background, for comparing rendered dots with truth.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <opencv2/core.hpp>
#include <optional>

namespace camrig::testing {

// Centroid of (value - base) over a disc of radius `radius` around `guess`; nullopt near the border.
inline std::optional<Eigen::Vector2d> BlobCentroid(const cv::Mat& image, const Eigen::Vector2d& guess,
                                                   double radius, double base = 0) {
  const int u0 = static_cast<int>(std::floor(guess.x() - radius)),
            u1 = static_cast<int>(std::ceil(guess.x() + radius));
  const int v0 = static_cast<int>(std::floor(guess.y() - radius)),
            v1 = static_cast<int>(std::ceil(guess.y() + radius));
  if (u0 < 0 || v0 < 0 || u1 >= image.cols || v1 >= image.rows) return std::nullopt;
  double m00 = 0, m10 = 0, m01 = 0;
  for (int v = v0; v <= v1; ++v) {
    for (int u = u0; u <= u1; ++u) {
      if ((Eigen::Vector2d(u, v) - guess).norm() > radius) continue;
      double value = 0;
      switch (image.type()) {
        case CV_32FC1:
          value = image.at<float>(v, u);
          break;
        case CV_8UC1:
          value = image.at<std::uint8_t>(v, u) / 255.0;
          break;
        case CV_16UC1:
          value = image.at<std::uint16_t>(v, u) / 65535.0;
          break;
        default:
          return std::nullopt;
      }
      const double w = value - base;
      m00 += w;
      m10 += w * u;
      m01 += w * v;
    }
  }
  if (!(m00 > 0)) return std::nullopt;
  return Eigen::Vector2d(m10 / m00, m01 / m00);
}

}  // namespace camrig::testing
