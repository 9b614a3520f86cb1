// A read-only view of a grey image in memory: what the encoders take, so that codec/ needs no
// image library (the capture side hands in a cv::Mat's rows; tests hand in plain buffers).
#pragma once

#include <cstddef>
#include <cstdint>

namespace camrig {

struct GreyImageView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::size_t stride = 0;  // bytes from one row to the next
  int bit_depth = 8;       // 8, or 16 with native-endian std::uint16_t samples

  const std::uint8_t* row(int y) const { return data + static_cast<std::size_t>(y) * stride; }
  std::size_t row_bytes() const { return static_cast<std::size_t>(width) * (bit_depth == 16 ? 2 : 1); }
  std::size_t sample_bytes() const { return static_cast<std::size_t>(bit_depth == 16 ? 2 : 1); }
};

}  // namespace camrig
