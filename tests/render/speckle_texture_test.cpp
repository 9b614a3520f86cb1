// Speckle texture and displacement field: the dot centres are the truth, in the reference configuration
// and when moved.
#include "render/speckle_texture.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "render/exact_renderer.h"
#include "tests/render/dot_centroid.h"

namespace camrig {
namespace {

SpeckleSpec SparseSpec() {
  SpeckleSpec spec;
  spec.seed = 7;
  spec.density_per_mm2 = 0.05;
  spec.min_radius_mm = 0.35;
  spec.max_radius_mm = 0.45;
  spec.region_mm = {-15, -5, 25, 20};
  return spec;
}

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

// Dots with no other dot within `clearance` mm (their images do not overlap).
std::vector<std::size_t> IsolatedDots(const std::vector<Eigen::Vector2d>& centres, double clearance) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    bool alone = true;
    for (std::size_t j = 0; j < centres.size() && alone; ++j) {
      if (i != j && (centres[i] - centres[j]).norm() < clearance) alone = false;
    }
    if (alone) out.push_back(i);
  }
  return out;
}

// Mean and worst distance between the image centroids of isolated dots and their projected centres.
struct CentroidErrors {
  int dots = 0;
  double mean = 0, worst = 0;
};
// Dots within 2 mm of the region's edge are cut by it and left out.
CentroidErrors MeasureDots(const cv::Mat& image, const SpeckleTexture& texture,
                           const std::vector<Eigen::Vector2d>& centres_mm, const CameraIntrinsics& cam,
                           const Rigid3d& pose, double base) {
  CentroidErrors e;
  const PlaneRect r = texture.spec().region_mm;
  for (std::size_t i : IsolatedDots(centres_mm, 3.0)) {
    const Eigen::Vector2d& reference = texture.dots()[i].centre_mm;
    if (!PlaneRect{r.x0 + 2, r.y0 + 2, r.x1 - 2, r.y1 - 2}.Contains(reference.x(), reference.y())) continue;
    const auto truth = ProjectToPixel(cam, pose * Eigen::Vector3d(centres_mm[i].x(), centres_mm[i].y(), 0));
    if (!truth) continue;
    const auto centroid = testing::BlobCentroid(image, *truth, 5.0, base);
    if (!centroid) continue;
    const double error = (*centroid - *truth).norm();
    e.mean += error;
    e.worst = std::max(e.worst, error);
    ++e.dots;
  }
  if (e.dots > 0) e.mean /= e.dots;
  return e;
}

TEST(SpeckleTexture, SeededCountAndIntensities) {
  SpeckleSpec spec;
  spec.region_mm = {0, 0, 50, 40};
  auto a = SpeckleTexture::Create(spec);
  auto b = SpeckleTexture::Create(spec);
  spec.seed = 2;
  auto c = SpeckleTexture::Create(spec);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->dots().size(), static_cast<std::size_t>(2.0 * 50 * 40));
  ASSERT_EQ(a->dots().size(), b->dots().size());
  for (std::size_t i = 0; i < a->dots().size(); ++i) {
    EXPECT_EQ(a->dots()[i].centre_mm, b->dots()[i].centre_mm);
  }
  EXPECT_NE(a->dots()[0].centre_mm, c->dots()[0].centre_mm);
  for (const auto& d : a->dots()) {
    ASSERT_TRUE(spec.region_mm.Contains(d.centre_mm.x(), d.centre_mm.y()));
    ASSERT_GE(d.radius_mm, spec.min_radius_mm);
    ASSERT_LE(d.radius_mm, spec.max_radius_mm);
  }
  EXPECT_FALSE(a->IntensityAt(-0.1, 10, 0).has_value());
  // Intensity stays in [0, 1] even where dots overlap.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(0, 50), y(0, 40);
  for (int i = 0; i < 10000; ++i) {
    const float v = a->IntensityAt(x(rng), y(rng), 0).value();
    ASSERT_GE(v, 0.0f);
    ASSERT_LE(v, 1.0f);
  }
}

// The texture's grid lookup must not lose a dot: at an isolated dot's centre and at 1 sigma the profile
// is the Gaussian of that dot.
TEST(SpeckleTexture, IsolatedDotProfileIsItsGaussian) {
  SpeckleSpec spec = SparseSpec();
  spec.base_intensity = 0.1f;
  auto texture = SpeckleTexture::Create(spec);
  ASSERT_TRUE(texture.ok());
  std::vector<Eigen::Vector2d> centres;
  for (const auto& d : texture->dots()) centres.push_back(d.centre_mm);
  const auto isolated = IsolatedDots(centres, 3.0);
  ASSERT_GT(isolated.size(), 5u);
  for (std::size_t i : isolated) {
    const SpeckleDot& d = texture->dots()[i];
    const double sigma = d.radius_mm / 2;
    const double peak = 0.1 + 0.9 * d.intensity;
    EXPECT_NEAR(texture->IntensityAt(d.centre_mm.x(), d.centre_mm.y(), 0).value(), peak, 1e-6);
    const double one_sigma = 0.1 + 0.9 * d.intensity * std::exp(-0.5);
    const Eigen::Vector2d p = d.centre_mm + Eigen::Vector2d(sigma * 0.6, sigma * 0.8);
    if (!spec.region_mm.Contains(p.x(), p.y())) continue;
    EXPECT_NEAR(texture->IntensityAt(p.x(), p.y(), 0).value(), one_sigma, 1e-6);
  }
}

TEST(SpeckleTexture, RejectsBadSpec) {
  SpeckleSpec spec;
  spec.density_per_mm2 = 0;
  EXPECT_FALSE(SpeckleTexture::Create(spec).ok());
  spec = {};
  spec.min_radius_mm = 0.5;
  spec.max_radius_mm = 0.2;
  EXPECT_FALSE(SpeckleTexture::Create(spec).ok());
  spec = {};
  spec.region_mm = {0, 0, 0, 10};
  EXPECT_FALSE(SpeckleTexture::Create(spec).ok());
  spec = {};
  spec.density_per_mm2 = 1000;
  spec.region_mm = {0, 0, 1000, 1000};
  EXPECT_FALSE(SpeckleTexture::Create(spec).ok());
}

TEST(DisplacementField, InverseIsExact) {
  DisplacementField field = DisplacementField::Translation({0.5, -0.2}, {0.01, 0.02});
  field.WithShearBand({{3, 4}, 30, 2.0, 0.05, 0.3});
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coord(-20, 20);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d x0(coord(rng), coord(rng));
    const double t = 0.1 * i;
    EXPECT_LT((field.ReferenceOf(field.CurrentOf(x0, t), t) - x0).norm(), 1e-9);
  }
}

TEST(DisplacementField, ShearBandSlipsAlongItsDirection) {
  DisplacementField field;
  field.WithShearBand({{0, 0}, 90, 2.0, 0.0, 0.5});          // band along +y; +n side is -x
  const double t = 4;                                        // slip 2 mm
  EXPECT_LT(field.DisplacementAt({5, 3}, t).norm(), 1e-12);  // +x side: still
  EXPECT_LT((field.DisplacementAt({-5, 3}, t) - Eigen::Vector2d(0, 2)).norm(), 1e-12);  // -x side: slipped
  EXPECT_LT((field.DisplacementAt({0, 3}, t) - Eigen::Vector2d(0, 1)).norm(), 1e-12);   // middle: half
  EXPECT_FALSE(field.IsIdentity());
  EXPECT_TRUE(DisplacementField().IsIdentity());
}

// Rendered through a tilted, distorted camera, each isolated dot's image centroid sits at the
// projection of its centre: in the reference configuration and after a known motion.
TEST(SpeckleTexture, DotCentroidsAtProjectedTruth) {
  auto texture = SpeckleTexture::Create(SparseSpec());
  ASSERT_TRUE(texture.ok());
  auto shared = std::make_shared<const SpeckleTexture>(std::move(*texture));
  RenderOptions options;
  options.supersample = 8;
  const CameraIntrinsics cam = Camera();
  const Rigid3d pose = Pose();

  auto reference = RenderIrradiance(cam, pose, *shared, 0, options);
  ASSERT_TRUE(reference.ok());
  const CentroidErrors still =
      MeasureDots(*reference, *shared, shared->DotCentresAt(DisplacementField(), 0), cam, pose, 0);
  std::printf("still: %d dots, centroid error mean %.5f px, worst %.5f px\n", still.dots, still.mean,
              still.worst);
  ASSERT_GE(still.dots, 10);
  EXPECT_LT(still.mean, 0.005);
  EXPECT_LT(still.worst, 0.01);

  const DisplacementField motion = DisplacementField::Translation({0.25, -0.1}, {0.0371, 0.0123});
  const DisplacedTexture moving(shared, motion);
  const double t = 3.0;
  auto moved = RenderIrradiance(cam, pose, moving, t, options);
  ASSERT_TRUE(moved.ok());
  const auto centres = shared->DotCentresAt(motion, t);
  EXPECT_NEAR((centres[0] - shared->dots()[0].centre_mm - Eigen::Vector2d(0.7871, -0.2877)).norm(), 0, 1e-12);
  const CentroidErrors after = MeasureDots(*moved, *shared, centres, cam, pose, 0);
  std::printf("moved: %d dots, centroid error mean %.5f px, worst %.5f px\n", after.dots, after.mean,
              after.worst);
  ASSERT_GE(after.dots, 10);
  EXPECT_LT(after.mean, 0.005);
  EXPECT_LT(after.worst, 0.01);
}

}  // namespace
}  // namespace camrig
