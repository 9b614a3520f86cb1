#include "codec/tiff_encoder.h"

#include <tiffio.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "codec/png_encoder.h"

namespace camrig {
namespace {

// A growable memory file for TIFFClientOpen. libtiff seeks back to patch the header and directory
// offsets, so it is a buffer with a position, not an append-only stream.
struct MemoryFile {
  std::vector<std::uint8_t> bytes;
  std::size_t pos = 0;
  std::string error;
};

tmsize_t MemRead(thandle_t h, void* buf, tmsize_t size) {
  auto* f = static_cast<MemoryFile*>(h);
  const std::size_t n =
      std::min(static_cast<std::size_t>(size), f->bytes.size() - std::min(f->pos, f->bytes.size()));
  if (n > 0) std::memcpy(buf, f->bytes.data() + f->pos, n);
  f->pos += n;
  return static_cast<tmsize_t>(n);
}

tmsize_t MemWrite(thandle_t h, void* buf, tmsize_t size) {
  auto* f = static_cast<MemoryFile*>(h);
  const auto n = static_cast<std::size_t>(size);
  if (f->pos + n > f->bytes.size()) f->bytes.resize(f->pos + n);
  std::memcpy(f->bytes.data() + f->pos, buf, n);
  f->pos += n;
  return size;
}

toff_t MemSeek(thandle_t h, toff_t offset, int whence) {
  auto* f = static_cast<MemoryFile*>(h);
  const std::size_t base = whence == SEEK_CUR ? f->pos : whence == SEEK_END ? f->bytes.size() : 0;
  f->pos = base + static_cast<std::size_t>(offset);
  return f->pos;
}

int MemClose(thandle_t) {
  return 0;
}
toff_t MemSize(thandle_t h) {
  return static_cast<MemoryFile*>(h)->bytes.size();
}
int MemMap(thandle_t, void**, toff_t*) {
  return 0;
}
void MemUnmap(thandle_t, void*, toff_t) {}

// libtiff reports errors through a handler: the per-file one (TIFFOpenOptions, libtiff 4.5 and later)
// keeps the first message with the file, so concurrent writers never share an error.
int ErrorHandler(TIFF*, void* user_data, const char* module, const char* fmt, va_list ap) {
  auto* f = static_cast<MemoryFile*>(user_data);
  char text[512];
  std::vsnprintf(text, sizeof text, fmt, ap);
  if (f->error.empty()) f->error = std::string(module ? module : "libtiff") + ": " + text;
  return 1;
}

}  // namespace

std::string_view TiffCompressionName(TiffCompression compression) {
  return compression == TiffCompression::kNone      ? "none"
         : compression == TiffCompression::kDeflate ? "deflate"
                                                    : "lzw";
}

std::string TiffCompressionCost(TiffCompression compression) {
  if (compression != TiffCompression::kLzw) return "";
  return "LZW finds no repeated strings in sensor noise: on speckle frames its files come out about as large "
         "as "
         "raw (3 % larger measured) at ~70x the encode time of uncompressed TIFF; use tiff_compression: none "
         "(disk speed) or deflate (predictor + deflate, smaller)";
}

Expected<std::vector<std::uint8_t>> EncodeTiff(const GreyImageView& image, const TiffOptions& options) {
  CAMRIG_RETURN_IF_ERROR(CheckGreyImage(image));
  MemoryFile file;
  file.bytes.reserve(image.row_bytes() * static_cast<std::size_t>(image.height) + 4096);
  TIFFOpenOptions* open_options = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(open_options, ErrorHandler, &file);
  TIFF* tif = TIFFClientOpenExt("memory", "w", &file, MemRead, MemWrite, MemSeek, MemClose, MemSize, MemMap,
                                MemUnmap, open_options);
  TIFFOpenOptionsFree(open_options);
  if (tif == nullptr) return Error(Errc::kInternal, "libtiff could not open a memory file: " + file.error);

  const int rows_per_strip = std::clamp(options.rows_per_strip, 1, image.height);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(image.width));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(image.height));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, static_cast<std::uint16_t>(image.bit_depth));
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, static_cast<std::uint16_t>(1));
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, static_cast<std::uint16_t>(PHOTOMETRIC_MINISBLACK));
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, static_cast<std::uint16_t>(PLANARCONFIG_CONTIG));
  TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, static_cast<std::uint32_t>(rows_per_strip));
  switch (options.compression) {
    case TiffCompression::kNone:
      TIFFSetField(tif, TIFFTAG_COMPRESSION, static_cast<std::uint16_t>(COMPRESSION_NONE));
      break;
    case TiffCompression::kDeflate:
      TIFFSetField(tif, TIFFTAG_COMPRESSION, static_cast<std::uint16_t>(COMPRESSION_ADOBE_DEFLATE));
      TIFFSetField(tif, TIFFTAG_PREDICTOR, static_cast<std::uint16_t>(PREDICTOR_HORIZONTAL));
      TIFFSetField(tif, TIFFTAG_ZIPQUALITY, std::clamp(options.deflate_level, 1, 9));
      break;
    case TiffCompression::kLzw:
      TIFFSetField(tif, TIFFTAG_COMPRESSION, static_cast<std::uint16_t>(COMPRESSION_LZW));
      TIFFSetField(tif, TIFFTAG_PREDICTOR, static_cast<std::uint16_t>(PREDICTOR_HORIZONTAL));
      break;
  }
  // libtiff's predictor works in place on the strip it is given, so strips go through a copy.
  std::vector<std::uint8_t> strip(image.row_bytes() * static_cast<std::size_t>(rows_per_strip));
  bool ok = true;
  for (int y0 = 0, s = 0; y0 < image.height && ok; y0 += rows_per_strip, ++s) {
    const int rows = std::min(rows_per_strip, image.height - y0);
    for (int r = 0; r < rows; ++r) {
      std::memcpy(strip.data() + image.row_bytes() * static_cast<std::size_t>(r), image.row(y0 + r),
                  image.row_bytes());
    }
    const auto size = static_cast<tmsize_t>(image.row_bytes() * static_cast<std::size_t>(rows));
    ok = TIFFWriteEncodedStrip(tif, static_cast<std::uint32_t>(s), strip.data(), size) == size;
  }
  ok = ok && TIFFWriteDirectory(tif) == 1;
  TIFFClose(tif);
  if (!ok || !file.error.empty()) {
    return Error(Errc::kInternal, "libtiff could not encode the image: " + file.error);
  }
  return std::move(file.bytes);
}

}  // namespace camrig
