// Lossless TIFF for 8- and 16-bit grey frames through libtiff, written to memory.
//
// Uncompressed is the default: it writes at the disk's speed. Deflate with the horizontal
// differencing predictor is the compressed choice. LZW is only there because some tools expect it:
// on sensor noise it finds no repeated strings, so files come out larger than raw at many times the
// encode time (TiffCompressionCost says so; the node warns when it is configured).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "codec/grey_image.h"
#include "common/status.h"

namespace camrig {

enum class TiffCompression { kNone, kDeflate, kLzw };

struct TiffOptions {
  TiffCompression compression = TiffCompression::kNone;
  int deflate_level = 1;  // 1..9 (libtiff ZIPQUALITY)
  int rows_per_strip = 64;
};

std::string_view TiffCompressionName(TiffCompression compression);
// What the choice costs on noisy frames, or "" when there is nothing to say.
std::string TiffCompressionCost(TiffCompression compression);

Expected<std::vector<std::uint8_t>> EncodeTiff(const GreyImageView& image, const TiffOptions& options);

}  // namespace camrig
