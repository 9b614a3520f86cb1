// Preview copies and focus figures against images whose truth we make: a known blur must lower the
// figure, a clipped region must show up as saturation, 16-bit frames scale to 8 bits.
#include "capture/frame_preview.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace camrig {
namespace {

cv::Mat Speckle(int w, int h) {
  cv::Mat m(h, w, CV_8UC1);
  cv::RNG rng(42);
  rng.fill(m, cv::RNG::UNIFORM, 0, 200);
  return m;
}

TEST(FramePreviewTest, FocusFallsWithEveryStepOfBlur) {
  const cv::Mat sharp = Speckle(400, 300);
  double last = ComputeFocus(sharp, 1).frame;
  for (const double sigma : {0.7, 1.5, 3.0}) {
    cv::Mat blurred;
    cv::GaussianBlur(sharp, blurred, cv::Size(), sigma);
    const double f = ComputeFocus(blurred, 1).frame;
    EXPECT_LT(f, 0.7 * last) << "sigma " << sigma;
    last = f;
  }
}

TEST(FramePreviewTest, TilesLocateTheBlurredRegion) {
  cv::Mat image = Speckle(400, 400);
  cv::Mat right = image(cv::Rect(200, 0, 200, 400));
  cv::GaussianBlur(right.clone(), right, cv::Size(), 2.0);
  const FocusFigures f = ComputeFocus(image, 2);
  ASSERT_EQ(f.tile_values.size(), 4u);
  EXPECT_GT(f.tile_values[0], 3 * f.tile_values[1]);  // top-left sharp, top-right blurred
  EXPECT_GT(f.tile_values[2], 3 * f.tile_values[3]);
}

TEST(FramePreviewTest, CopyCountsSaturationAndScales16Bit) {
  Frame frame;
  frame.image = cv::Mat(100, 200, CV_16UC1, cv::Scalar(1000));
  frame.image(cv::Rect(0, 0, 50, 100)).setTo(65535);  // a quarter clipped
  const PreviewFrame p = MakePreviewFrame(frame, 100);
  EXPECT_NEAR(p.saturated_fraction, 0.25, 1e-9);
  EXPECT_EQ(p.image.type(), CV_8UC1);
  EXPECT_EQ(p.image.cols, 100);
  EXPECT_EQ(p.image.rows, 50);
  EXPECT_EQ(p.full_width, 200);
  EXPECT_EQ(p.image.at<unsigned char>(25, 90), cvRound(1000 / 256.0));
}

TEST(FramePreviewTest, JpegHasTheAskedWidthAndNeverUpscales) {
  Frame frame;
  frame.image = Speckle(320, 240);
  const PreviewFrame p = MakePreviewFrame(frame, 1920);
  for (const auto& [asked, expected] : std::vector<std::pair<int, int>>{{160, 160}, {1000, 320}}) {
    auto jpeg = EncodePreviewJpeg(p, asked, true);
    ASSERT_TRUE(jpeg.ok());
    const cv::Mat decoded = cv::imdecode(*jpeg, cv::IMREAD_COLOR);
    EXPECT_EQ(decoded.cols, expected);
  }
  EXPECT_FALSE(EncodePreviewJpeg(PreviewFrame{}, 100, false).ok());
}

}  // namespace
}  // namespace camrig
