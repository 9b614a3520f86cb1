// The streaming renderer against the exact renderer and the truth.
#include "render/streaming_renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "render/exact_renderer.h"
#include "render/speckle_texture.h"
#include "tests/render/dot_centroid.h"

namespace camrig {
namespace {

CameraIntrinsics Camera() {
  CameraIntrinsics c;
  c.width = 320;
  c.height = 240;
  c.fx = 600;
  c.fy = 597;
  c.cx = 161.2;
  c.cy = 118.7;
  c.distortion = {0.12, -0.25, 0.001, -0.0008, 0.1};
  return c;
}
Rigid3d Pose() {
  return LookAtPlane({10, -20, 150}, {5, 5, 0});
}

std::shared_ptr<const SpeckleTexture> Speckle(double density, double min_r, double max_r) {
  SpeckleSpec spec;
  spec.seed = 11;
  spec.density_per_mm2 = density;
  spec.min_radius_mm = min_r;
  spec.max_radius_mm = max_r;
  spec.region_mm = {-20, -10, 30, 25};
  auto texture = SpeckleTexture::Create(spec);
  EXPECT_TRUE(texture.ok());
  return std::make_shared<const SpeckleTexture>(std::move(*texture));
}

TEST(StreamingRenderer, StaticSceneIsTheExactRenderPlusNoise) {
  const auto speckle = Speckle(1.0, 0.2, 0.4);
  StreamingOptions options;
  options.static_supersample = 4;
  options.background = 0.3f;
  auto renderer = StreamingRenderer::Create(Camera(), Pose(), speckle, options);
  ASSERT_TRUE(renderer.ok()) << renderer.error().message();
  EXPECT_TRUE((*renderer)->is_static());
  cv::Mat frame;
  ASSERT_TRUE((*renderer)->Render(5.0, 1, &frame).ok());
  RenderOptions exact;
  exact.supersample = 4;
  exact.background = 0.3f;
  auto truth = RenderExact(Camera(), Pose(), *speckle, 0, exact);
  ASSERT_TRUE(truth.ok());
  EXPECT_EQ(cv::norm(frame, *truth, cv::NORM_INF), 0.0);
}

TEST(StreamingRenderer, NoiseIsPerFrameSeeded) {
  StreamingOptions options;
  options.noise_sigma = 0.004;
  options.bit_depth = 16;
  auto renderer = StreamingRenderer::Create(Camera(), Pose(), Speckle(1.0, 0.2, 0.4), options);
  ASSERT_TRUE(renderer.ok());
  cv::Mat a, b, c;
  ASSERT_TRUE((*renderer)->Render(0, 1, &a).ok());
  ASSERT_TRUE((*renderer)->Render(0, 1, &b).ok());
  ASSERT_TRUE((*renderer)->Render(0, 2, &c).ok());
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  cv::Mat difference;
  cv::subtract(a, c, difference, cv::noArray(), CV_64F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(difference, mean, stddev);
  // Two independent noise draws: the difference has sigma * sqrt(2) (clipping at 0 and 1 aside: the
  // speckle's dark base is clipped, so only compare where the image is mid-grey).
  cv::Mat mask = (a > 0.2 * 65535) & (a < 0.8 * 65535);
  ASSERT_GT(cv::countNonZero(mask), 1000);
  cv::meanStdDev(difference, mean, stddev, mask);
  EXPECT_NEAR(stddev[0] / 65535.0, 0.004 * std::sqrt(2.0), 0.004 * std::sqrt(2.0) * 0.1);
}

// A moving speckle: each isolated dot's centroid in the streaming frame sits at the projection of the
// moved truth, and the frame agrees with the exact render of the same instant.
TEST(StreamingRenderer, MovingSpeckleMatchesTruthAndExactRenderer) {
  const auto sparse = Speckle(0.05, 0.35, 0.45);
  DisplacementField motion = DisplacementField::Translation({0.25, -0.1}, {0.0371, 0.0123});
  const auto moving = std::make_shared<const DisplacedTexture>(sparse, motion);
  StreamingOptions options;
  options.bit_depth = 16;
  auto renderer = StreamingRenderer::Create(Camera(), Pose(), moving, options);
  ASSERT_TRUE(renderer.ok()) << renderer.error().message();
  EXPECT_FALSE((*renderer)->is_static());
  const double t = 2.5;
  cv::Mat frame;
  ASSERT_TRUE((*renderer)->Render(t, 1, &frame).ok());

  const auto centres = sparse->DotCentresAt(motion, t);
  int dots = 0;
  double sum = 0, worst = 0;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    bool alone = true;
    for (std::size_t j = 0; j < centres.size(); ++j)
      alone &= i == j || (centres[i] - centres[j]).norm() > 3.0;
    const Eigen::Vector2d& reference = sparse->dots()[i].centre_mm;
    const PlaneRect r = sparse->spec().region_mm;
    if (!alone || !PlaneRect{r.x0 + 2, r.y0 + 2, r.x1 - 2, r.y1 - 2}.Contains(reference.x(), reference.y()))
      continue;
    const auto truth = ProjectToPixel(Camera(), Pose() * Eigen::Vector3d(centres[i].x(), centres[i].y(), 0));
    const auto centroid = testing::BlobCentroid(frame, *truth, 5.0);
    if (!centroid) continue;
    const double error = (*centroid - *truth).norm();
    sum += error;
    worst = std::max(worst, error);
    ++dots;
  }
  ASSERT_GE(dots, 10);
  std::printf("streaming: %d dots, centroid error mean %.4f px, worst %.4f px\n", dots, sum / dots, worst);
  EXPECT_LT(sum / dots, 0.02);
  EXPECT_LT(worst, 0.05);

  RenderOptions exact;
  exact.supersample = 8;
  exact.bit_depth = 16;
  auto truth_image = RenderExact(Camera(), Pose(), *moving, t, exact);
  ASSERT_TRUE(truth_image.ok());
  cv::Mat difference;
  cv::subtract(frame, *truth_image, difference, cv::noArray(), CV_64F);
  const double rms = cv::norm(difference, cv::NORM_L2) / std::sqrt(difference.total()) / 65535.0;
  double peak = 0;
  cv::minMaxLoc(*truth_image, nullptr, &peak);
  std::printf("streaming vs exact: rms difference %.5f of full scale (peak %.3f)\n", rms, peak / 65535.0);
  EXPECT_LT(rms, 0.01);
}

// The speckle's splatted grid (the moving raster's fast path) is IntensityAt point by point, including
// overlapping dots, the cut-off and samples outside the region.
TEST(StreamingRenderer, SpeckleSampleGridIsIntensityAt) {
  const auto dense = Speckle(3.0, 0.15, 0.5);
  cv::Mat grid(180, 260, CV_32FC1);
  const double x0 = -22.3, y0 = -11.7, step = 0.0731;  // overlaps the region's corner
  dense->SampleGrid(x0, y0, step, 0.25f, &grid);
  double worst = 0;
  int outside = 0;
  for (int j = 0; j < grid.rows; ++j) {
    for (int i = 0; i < grid.cols; ++i) {
      const auto value = dense->IntensityAt(x0 + i * step, y0 + j * step, 0.0);
      outside += !value;
      worst = std::max(worst, std::abs(static_cast<double>(grid.at<float>(j, i)) - value.value_or(0.25f)));
    }
  }
  EXPECT_GT(outside, 1000);
  EXPECT_LT(worst, 1e-6);
}

// A texture the renderer does not know as a speckle takes the generic IntensityAt raster path.
class ForwardingTexture final : public PlaneTexture {
 public:
  explicit ForwardingTexture(std::shared_ptr<const PlaneTexture> inner) : inner_(std::move(inner)) {}
  std::optional<float> IntensityAt(double x_mm, double y_mm, double t_s) const override {
    return inner_->IntensityAt(x_mm, y_mm, t_s);
  }
  PlaneRect Bounds() const override { return inner_->Bounds(); }

 private:
  std::shared_ptr<const PlaneTexture> inner_;
};

TEST(StreamingRenderer, SplattedSpeckleRasterMatchesGenericRaster) {
  const auto speckle = Speckle(2.0, 0.2, 0.4);
  const DisplacementField motion = DisplacementField::Translation({0.3, 0.2});
  StreamingOptions options;
  options.bit_depth = 16;
  options.background = 0.1f;
  auto splatted = StreamingRenderer::Create(
      Camera(), Pose(), std::make_shared<const DisplacedTexture>(speckle, motion), options);
  auto generic = StreamingRenderer::Create(
      Camera(), Pose(),
      std::make_shared<const DisplacedTexture>(std::make_shared<const ForwardingTexture>(speckle), motion),
      options);
  ASSERT_TRUE(splatted.ok() && generic.ok());
  cv::Mat a, b;
  ASSERT_TRUE((*splatted)->Render(1.5, 1, &a).ok());
  ASSERT_TRUE((*generic)->Render(1.5, 1, &b).ok());
  EXPECT_LE(cv::norm(a, b, cv::NORM_INF), 1.0);  // one LSB at 16 bits: float rounding only
}

TEST(StreamingRenderer, RefusesCameraThatMissesThePlane) {
  DisplacementField motion = DisplacementField::Translation({1, 0});
  const auto moving = std::make_shared<const DisplacedTexture>(Speckle(0.5, 0.2, 0.3), motion);
  // Looking up, away from the plane.
  const Rigid3d pose = LookAtPlane({0, 0, 100}, {0, 0, 200});
  auto renderer = StreamingRenderer::Create(Camera(), pose, moving, StreamingOptions{});
  EXPECT_FALSE(renderer.ok());
}

}  // namespace
}  // namespace camrig
