#include "capture/frame_writer.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <random>

namespace camrig {
namespace {

// A speckle-like image with every value of the depth's range likely present.
cv::Mat RandomImage(int type, int width, int height, unsigned seed) {
  cv::Mat image(height, width, type);
  std::mt19937 rng(seed);
  if (type == CV_8UC1) {
    std::uniform_int_distribution<int> v(0, 255);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) image.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(v(rng));
  } else {
    std::uniform_int_distribution<int> v(0, 65535);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) image.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(v(rng));
  }
  return image;
}

struct Case {
  ImageFormat format;
  int type;
};

class EncodeRoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(EncodeRoundTrip, DecodesToIdenticalPixels) {
  const Case c = GetParam();
  const cv::Mat image = RandomImage(c.type, 321, 243, 7);  // odd sizes catch stride mistakes
  auto bytes = EncodeImage(image, c.format, 3);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message();
  const cv::Mat decoded = cv::imdecode(*bytes, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(decoded.empty());
  ASSERT_EQ(decoded.type(), image.type());
  ASSERT_EQ(decoded.size(), image.size());
  EXPECT_EQ(cv::norm(decoded, image, cv::NORM_INF), 0.0);
}

INSTANTIATE_TEST_SUITE_P(
    Formats, EncodeRoundTrip,
    ::testing::Values(Case{ImageFormat::kPng, CV_8UC1}, Case{ImageFormat::kPng, CV_16UC1},
                      Case{ImageFormat::kTiff, CV_8UC1}, Case{ImageFormat::kTiff, CV_16UC1},
                      Case{ImageFormat::kPgm, CV_8UC1}, Case{ImageFormat::kPgm, CV_16UC1}));

// Every configurable encoder path decodes to the same pixels (the codec's own tests cover the
// readers and sizes; this covers the node's choices reaching the codec).
TEST(FrameEncoder, EveryChoiceRoundTrips) {
  struct Choice {
    ImageFormat format;
    PngBackend backend;
    TiffCompression tiff;
    int threads;
  };
  const Choice choices[] = {{ImageFormat::kPng, PngBackend::kCamrig, TiffCompression::kNone, 1},
                            {ImageFormat::kPng, PngBackend::kCamrig, TiffCompression::kNone, 3},
                            {ImageFormat::kPng, PngBackend::kCamrig, TiffCompression::kNone, 0},
                            {ImageFormat::kPng, PngBackend::kOpenCv, TiffCompression::kNone, 1},
                            {ImageFormat::kTiff, PngBackend::kCamrig, TiffCompression::kNone, 1},
                            {ImageFormat::kTiff, PngBackend::kCamrig, TiffCompression::kDeflate, 1},
                            {ImageFormat::kTiff, PngBackend::kCamrig, TiffCompression::kLzw, 1},
                            {ImageFormat::kPgm, PngBackend::kCamrig, TiffCompression::kNone, 1}};
  for (const int type : {CV_8UC1, CV_16UC1}) {
    const cv::Mat image = RandomImage(type, 199, 101, 3);
    for (const Choice& c : choices) {
      EncodeOptions options;
      options.format = c.format;
      options.encoder.png_encoder = c.backend;
      options.encoder.tiff_compression = c.tiff;
      options.encoder.threads = c.threads;
      const FrameEncoder encoder(options);
      auto bytes = encoder.Encode(image);
      ASSERT_TRUE(bytes.ok()) << bytes.error().message();
      const cv::Mat decoded = cv::imdecode(*bytes, cv::IMREAD_UNCHANGED);
      ASSERT_EQ(decoded.type(), image.type()) << ImageFormatExtension(c.format);
      EXPECT_EQ(cv::norm(decoded, image, cv::NORM_INF), 0.0)
          << ImageFormatExtension(c.format) << " " << TiffCompressionName(c.tiff) << " threads " << c.threads;
    }
  }
}

TEST(FrameEncoder, ThreadsDefaultToTheAvailableCoresAndLzwIsWarnedAbout) {
  EncodeOptions options;
  EXPECT_EQ(FrameEncoder(options).png_threads(), AvailableCores());
  options.format = ImageFormat::kTiff;
  EXPECT_EQ(FrameEncoder(options).png_threads(), 1);  // no idle PNG workers for a TIFF node
  EXPECT_TRUE(EncoderWarnings(options).empty());
  options.encoder.tiff_compression = TiffCompression::kLzw;
  ASSERT_EQ(EncoderWarnings(options).size(), 1u);
  EXPECT_NE(EncoderWarnings(options)[0].find("larger"), std::string::npos);
}

TEST(EncodePgm, HeaderAndBigEndianSamples) {
  cv::Mat image(1, 2, CV_16UC1);
  image.at<std::uint16_t>(0, 0) = 0x1234;
  image.at<std::uint16_t>(0, 1) = 0xABCD;
  auto bytes = EncodePgm(image);
  ASSERT_TRUE(bytes.ok());
  const std::string text(bytes->begin(), bytes->end());
  const std::string header = "P5\n2 1\n65535\n";
  ASSERT_EQ(text.substr(0, header.size()), header);
  EXPECT_EQ(text.substr(header.size()), std::string("\x12\x34\xAB\xCD", 4));
}

TEST(EncodeImage, RejectsColourAndEmpty) {
  EXPECT_FALSE(EncodeImage(cv::Mat(), ImageFormat::kPng, 1).ok());
  EXPECT_FALSE(EncodeImage(cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(0)), ImageFormat::kPgm, 1).ok());
  EXPECT_FALSE(EncodeImage(cv::Mat(4, 4, CV_32FC1, cv::Scalar::all(0)), ImageFormat::kPng, 1).ok());
}

TEST(Sidecar, CarriesTheContractFields) {
  FrameRecord r;
  r.session = "slope-01";
  r.camera_id = "cam2";
  r.host = "node2";
  r.mode = CaptureMode::kBurst;
  r.format = ImageFormat::kTiff;
  r.stem = "cam2_000005";
  r.frame_index = 5;
  r.trigger_index = 2;
  r.trigger_sequence = 17;
  r.burst_index = 1;
  r.edge_timestamp = 1'000;
  r.edge_realtime = 5'000;
  r.sensor_realtime = 5'300;
  r.metadata.sequence = 901;
  r.metadata.sensor_timestamp = 1'300;
  r.metadata.exposure_us = 4000;
  r.metadata.analogue_gain = 2.0;
  r.metadata.frame_duration = 100'000'000;
  r.image = cv::Mat(240, 320, CV_16UC1, cv::Scalar::all(0));
  CounterValues c;
  c.triggers = 3;
  c.saved = 6;
  const auto j = SidecarJson(r, true, c);
  EXPECT_EQ(j["camrig_sidecar"], 1);
  EXPECT_EQ(j["camera_id"], "cam2");
  EXPECT_EQ(j["session"], "slope-01");
  EXPECT_EQ(j["frame_index"], 5);
  EXPECT_EQ(j["trigger_index"], 2);
  EXPECT_EQ(j["trigger_sequence"], 17);
  EXPECT_EQ(j["burst_index"], 1);
  EXPECT_EQ(j["mode"], "burst");
  EXPECT_EQ(j["edge_to_frame_ns"], 300);
  EXPECT_EQ(j["sensor_realtime_ns"], 5'300);
  EXPECT_EQ(j["sensor_sequence"], 901);
  EXPECT_EQ(j["width"], 320);
  EXPECT_EQ(j["height"], 240);
  EXPECT_EQ(j["bit_depth"], 16);
  EXPECT_EQ(j["format"], "tiff");
  EXPECT_EQ(j["file"], "cam2_000005.tiff");
  EXPECT_EQ(j["spooled"], true);
  EXPECT_EQ(j["counters"]["triggers"], 3);
  EXPECT_EQ(j["counters"]["saved"], 6);
  for (const char* key :
       {"spooled", "dropped", "locked_out", "missed_edges", "failed_triggers", "sensor_drops"}) {
    EXPECT_TRUE(j["counters"].contains(key)) << key;
  }
}

}  // namespace
}  // namespace camrig
