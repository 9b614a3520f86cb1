#include "codec/tiff_encoder.h"

#include <gtest/gtest.h>
#include <tiffio.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "tests/codec/codec_test_image.h"
#include "tests/support/temp_dir_test.h"

namespace camrig {
namespace {

using testing_support::NoisyGreyImage;
using testing_support::ViewOf;

class TiffEncoderTest : public testing_support::TempDirTest {
 protected:
  // Reads the file back with libtiff directly: samples, and the tags the encoder promised.
  cv::Mat ReadWithLibtiff(const std::vector<std::uint8_t>& bytes, std::uint16_t* compression,
                          std::uint16_t* predictor) {
    const std::string path = (dir_ / "read.tiff").string();
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    TIFF* tif = TIFFOpen(path.c_str(), "r");
    if (tif == nullptr) return {};
    std::uint32_t width = 0, height = 0;
    std::uint16_t bits = 0;
    TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width);
    TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height);
    TIFFGetField(tif, TIFFTAG_BITSPERSAMPLE, &bits);
    TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, compression);
    *predictor = PREDICTOR_NONE;  // only compressed files have the tag (libtiff refuses to read it else)
    if (*compression != COMPRESSION_NONE) TIFFGetFieldDefaulted(tif, TIFFTAG_PREDICTOR, predictor);
    cv::Mat image(static_cast<int>(height), static_cast<int>(width), bits == 16 ? CV_16UC1 : CV_8UC1);
    for (std::uint32_t y = 0; y < height; ++y) {
      if (TIFFReadScanline(tif, image.ptr(static_cast<int>(y)), y) != 1) {
        TIFFClose(tif);
        return {};
      }
    }
    TIFFClose(tif);
    return image;
  }
};

bool SameSamples(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

TEST_F(TiffEncoderTest, EachCompressionRoundTripsThroughLibtiffAndOpenCv) {
  const struct {
    TiffCompression compression;
    std::uint16_t tag, predictor;
  } cases[] = {{TiffCompression::kNone, COMPRESSION_NONE, PREDICTOR_NONE},
               {TiffCompression::kDeflate, COMPRESSION_ADOBE_DEFLATE, PREDICTOR_HORIZONTAL},
               {TiffCompression::kLzw, COMPRESSION_LZW, PREDICTOR_HORIZONTAL}};
  for (const int depth : {8, 16}) {
    for (const auto& c : cases) {
      for (const auto& [w, h] : {std::pair{1, 1}, std::pair{1, 70}, std::pair{91, 1}, std::pair{157, 133}}) {
        const cv::Mat image = NoisyGreyImage(w, h, depth, 31u * w + h);
        TiffOptions options;
        options.compression = c.compression;
        options.rows_per_strip = 16;
        auto bytes = EncodeTiff(ViewOf(image), options);
        ASSERT_TRUE(bytes.ok()) << bytes.error().message();
        std::uint16_t compression = 0, predictor = 0;
        const std::string what = std::to_string(depth) + "-bit " +
                                 std::string(TiffCompressionName(c.compression)) + " " + std::to_string(w) +
                                 "x" + std::to_string(h);
        EXPECT_TRUE(SameSamples(ReadWithLibtiff(*bytes, &compression, &predictor), image)) << what;
        EXPECT_EQ(compression, c.tag) << what;
        EXPECT_EQ(predictor, c.predictor) << what;
        EXPECT_TRUE(SameSamples(cv::imdecode(*bytes, cv::IMREAD_UNCHANGED), image)) << what << " (OpenCV)";
      }
    }
  }
}

TEST(TiffEncoder, DeflateIsSmallerThanRawOnSmoothFramesAndLzwCostIsStated) {
  const cv::Mat image = NoisyGreyImage(256, 256, 8, 1);
  TiffOptions options;
  auto raw = EncodeTiff(ViewOf(image), options);
  options.compression = TiffCompression::kDeflate;
  auto deflated = EncodeTiff(ViewOf(image), options);
  ASSERT_TRUE(raw.ok() && deflated.ok());
  EXPECT_GE(raw->size(), image.total());
  EXPECT_LT(deflated->size(), raw->size());
  EXPECT_EQ(TiffCompressionCost(TiffCompression::kNone), "");
  EXPECT_NE(TiffCompressionCost(TiffCompression::kLzw).find("larger"), std::string::npos);
}

TEST(TiffEncoder, RejectsBadImages) {
  EXPECT_EQ(EncodeTiff(GreyImageView{}, TiffOptions{}).error().code(), Errc::kInvalidArgument);
}

}  // namespace
}  // namespace camrig
