// Test images for tests/codec: deterministic noise over the full sample range (so that every filter
// wraps around 0 and 255/65535) with smooth speckle-like blobs, and the view the encoders take.
#pragma once

#include <opencv2/core.hpp>
#include <random>

#include "codec/grey_image.h"

namespace camrig::testing_support {

inline cv::Mat NoisyGreyImage(int width, int height, int bit_depth, unsigned seed) {
  std::mt19937 rng(seed);
  const int max = bit_depth == 16 ? 65535 : 255;
  std::uniform_int_distribution<int> noise(-max / 16, max / 16);
  std::uniform_int_distribution<int> wild(0, max);
  cv::Mat image(height, width, bit_depth == 16 ? CV_16UC1 : CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const double blob = 0.5 + 0.5 * std::sin(0.7 * x) * std::cos(0.5 * y);
      int v = static_cast<int>(blob * max) + noise(rng);
      if ((x * 7 + y * 3) % 29 == 0) v = wild(rng);  // isolated extremes
      v = std::clamp(v, 0, max);
      if (bit_depth == 16) {
        image.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(v);
      } else {
        image.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(v);
      }
    }
  }
  return image;
}

inline GreyImageView ViewOf(const cv::Mat& m) {
  return GreyImageView{m.data, m.cols, m.rows, m.step[0], m.depth() == CV_16U ? 16 : 8};
}

}  // namespace camrig::testing_support
