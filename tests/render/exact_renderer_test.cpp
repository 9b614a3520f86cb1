// The exact renderer against analytic truth: area fractions, straight-edge positions and area centroids
// under perspective and distortion, distortion against OpenCV's projectPoints, blur and noise statistics.
#include "render/exact_renderer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <vector>

#include "tests/render/test_textures.h"

namespace camrig {
namespace {

using testing::HalfPlaneTexture;
using testing::RectangleTexture;
using testing::UniformTexture;

// 1 mm on the plane = 1 px; world (x, y) -> pixel (cx + x, cy - y).
CameraIntrinsics FrontalCamera() {
  CameraIntrinsics c;
  c.width = 64;
  c.height = 48;
  c.fx = c.fy = 100;
  c.cx = 31.5;
  c.cy = 23.5;
  return c;
}
Rigid3d FrontalPose() {
  return LookAtPlane({0, 0, 100}, {0, 0, 0});
}

CameraIntrinsics DistortedCamera() {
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
Rigid3d TiltedPose() {
  return LookAtPlane({10, -20, 150}, {5, 5, 0});
}

Eigen::Vector2d Project(const CameraIntrinsics& c, const Rigid3d& cam_from_world, double x, double y) {
  return *ProjectToPixel(c, cam_from_world * Eigen::Vector3d(x, y, 0));
}

cv::Mat Irradiance(const CameraIntrinsics& c, const Rigid3d& pose, const PlaneTexture& t, int n) {
  RenderOptions options;
  options.supersample = n;
  auto image = RenderIrradiance(c, pose, t, 0.0, options);
  EXPECT_TRUE(image.ok()) << image.error().message();
  return image.ok() ? *image : cv::Mat();
}

TEST(ExactRenderer, HalfPlaneThroughPixelCentreGivesHalf) {
  const CameraIntrinsics cam = FrontalCamera();
  // Edge through the centre of pixel column 20.
  const HalfPlaneTexture edge(20 - cam.cx);
  for (int n : {2, 8, 16}) {
    const cv::Mat image = Irradiance(cam, FrontalPose(), edge, n);
    for (int v = 0; v < cam.height; ++v) {
      EXPECT_NEAR(image.at<float>(v, 20), 0.5f, 1e-6) << "N=" << n << " row " << v;
      EXPECT_EQ(image.at<float>(v, 19), 0.0f);
      EXPECT_EQ(image.at<float>(v, 21), 1.0f);
    }
  }
}

// The pixel value is the white fraction of its footprint, within the 1/(2N^2) resolution of N-rooks
// NxN sampling along an axis-aligned edge.
TEST(ExactRenderer, AreaFractionOfEdgePixel) {
  const CameraIntrinsics cam = FrontalCamera();
  for (int n : {8, 32}) {
    for (double f = -0.45; f < 0.5; f += 0.1) {
      const HalfPlaneTexture edge(20 + f - cam.cx);
      const cv::Mat image = Irradiance(cam, FrontalPose(), edge, n);
      EXPECT_NEAR(image.at<float>(10, 20), 0.5 - f, 0.5 / (n * n) + 1e-6)
          << "N=" << n << " edge offset " << f;
    }
  }
}

// Image x of the projected world line x = edge_x, as a function of image y (dense samples).
struct ProjectedLine {
  std::vector<double> v, u;  // sorted by v
  double UAt(double y) const {
    const auto it = std::lower_bound(v.begin(), v.end(), y);
    const std::size_t i = std::clamp<std::size_t>(static_cast<std::size_t>(it - v.begin()), 1, v.size() - 1);
    const double a = (y - v[i - 1]) / (v[i] - v[i - 1]);
    return u[i - 1] + a * (u[i] - u[i - 1]);
  }
};

// A straight edge seen through a tilted, distorted camera: the edge position recovered from each image
// row (white area in the row = distance from the edge to the window's end) against the projected line.
TEST(ExactRenderer, StraightEdgePositionUnderDistortionAndTilt) {
  const CameraIntrinsics cam = DistortedCamera();
  const Rigid3d pose = TiltedPose();
  const double edge_x = 5.3;
  ProjectedLine line;
  std::vector<std::pair<double, double>> points;
  for (double y = -60; y <= 60; y += 0.002) {
    const Eigen::Vector2d p = Project(cam, pose, edge_x, y);
    points.emplace_back(p.y(), p.x());
  }
  std::sort(points.begin(), points.end());
  for (const auto& [pv, pu] : points) {
    line.v.push_back(pv);
    line.u.push_back(pu);
  }
  const HalfPlaneTexture edge(edge_x);
  for (int n : {8, 16}) {
    const cv::Mat image = Irradiance(cam, pose, edge, n);
    double sum_error = 0, max_error = 0;
    int rows = 0;
    for (int v = 10; v < cam.height - 10; ++v) {
      double truth = 0;
      const int kSub = 200;
      for (int k = 0; k < kSub; ++k) truth += line.UAt(v - 0.5 + (k + 0.5) / kSub);
      truth /= kSub;
      const int u_end = static_cast<int>(std::ceil(truth)) + 6;
      const int u_begin = static_cast<int>(std::floor(truth)) - 6;
      ASSERT_GE(u_begin, 0);
      ASSERT_LT(u_end, cam.width);
      double white = 0;
      for (int u = u_begin; u <= u_end; ++u) white += image.at<float>(v, u);
      const double measured = u_end + 0.5 - white;
      const double error = measured - truth;
      sum_error += error;
      max_error = std::max(max_error, std::abs(error));
      ++rows;
    }
    const double mean_error = sum_error / rows;
    std::printf("N=%d: straight edge, %d rows: mean error %.5f px, max |error| %.5f px\n", n, rows,
                mean_error, max_error);
    EXPECT_LT(std::abs(mean_error), 0.002) << "N=" << n;
    // N-rooks sampling resolves an axis-aligned edge to 1/N^2 px; a slanted, curved one to about that.
    EXPECT_LT(max_error, 1.0 / (n * n)) << "N=" << n;
  }
}

// A white rectangle on black: the image's intensity centroid is the centroid of the projected (curved)
// quadrilateral, computed from its densely projected boundary.
TEST(ExactRenderer, SquareAreaCentroidUnderDistortionAndTilt) {
  const CameraIntrinsics cam = DistortedCamera();
  const Rigid3d pose = TiltedPose();
  const PlaneRect rect{-2.0, 1.0, 9.0, 10.0};
  std::vector<Eigen::Vector2d> polygon;
  const int kPerSide = 2000;
  const Eigen::Vector2d corners[4] = {
      {rect.x0, rect.y0}, {rect.x1, rect.y0}, {rect.x1, rect.y1}, {rect.x0, rect.y1}};
  for (int side = 0; side < 4; ++side) {
    for (int k = 0; k < kPerSide; ++k) {
      const Eigen::Vector2d w = corners[side] + (corners[(side + 1) % 4] - corners[side]) * k / kPerSide;
      polygon.push_back(Project(cam, pose, w.x(), w.y()));
    }
  }
  double area = 0;
  Eigen::Vector2d moment(0, 0);
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[(i + 1) % polygon.size()];
    const double cross = a.x() * b.y() - b.x() * a.y();
    area += 0.5 * cross;
    moment += (a + b) * cross / 6.0;
  }
  const Eigen::Vector2d truth = moment / area;

  const RectangleTexture square(rect);
  const cv::Mat image = Irradiance(cam, pose, square, 8);
  double m00 = 0, m10 = 0, m01 = 0;
  for (int v = 0; v < image.rows; ++v) {
    for (int u = 0; u < image.cols; ++u) {
      const double w = image.at<float>(v, u);
      m00 += w;
      m10 += w * u;
      m01 += w * v;
    }
  }
  const Eigen::Vector2d centroid(m10 / m00, m01 / m00);
  std::printf("square: area %.3f px^2 (image %.3f), centroid error (%.5f, %.5f) px\n", std::abs(area), m00,
              centroid.x() - truth.x(), centroid.y() - truth.y());
  EXPECT_NEAR(m00, std::abs(area), 1e-3 * std::abs(area));
  EXPECT_LT((centroid - truth).norm(), 0.01);
}

// Distortion direction and magnitude: a tiny bright square near the image corner lands where OpenCV's
// projectPoints puts its centre, not where the undistorted pinhole would.
TEST(ExactRenderer, DistortionMatchesOpenCvProjectPoints) {
  CameraIntrinsics cam = DistortedCamera();
  cam.fx = cam.fy = 300;  // a wide view, for a large distortion at the corner
  const Rigid3d pose = TiltedPose();
  const auto world = PixelToWorldPlane(cam, pose, {292.0, 221.0});
  ASSERT_TRUE(world.has_value());
  const double half = 0.12;  // mm: about a quarter of a pixel
  const RectangleTexture dot({world->x() - half, world->y() - half, world->x() + half, world->y() + half});
  const cv::Mat image = Irradiance(cam, pose, dot, 16);
  double m00 = 0, m10 = 0, m01 = 0;
  for (int v = 200; v < 240; ++v) {
    for (int u = 270; u < 320; ++u) {
      const double w = image.at<float>(v, u);
      m00 += w;
      m10 += w * u;
      m01 += w * v;
    }
  }
  ASSERT_GT(m00, 0.0);
  const Eigen::Vector2d centroid(m10 / m00, m01 / m00);

  const Eigen::Vector3d rvec = pose.Rodrigues();
  const cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(cam.distortion.data()));
  const std::vector<cv::Point3d> object{{world->x(), world->y(), 0}};
  std::vector<cv::Point2d> projected, pinhole;
  const cv::Vec3d r(rvec.x(), rvec.y(), rvec.z()),
      t(pose.translation.x(), pose.translation.y(), pose.translation.z());
  cv::projectPoints(object, r, t, K, dist, projected);
  cv::projectPoints(object, r, t, K, cv::Mat(), pinhole);
  const Eigen::Vector2d opencv(projected[0].x, projected[0].y);
  const Eigen::Vector2d undistorted(pinhole[0].x, pinhole[0].y);
  EXPECT_LT((centroid - opencv).norm(), 0.01)
      << "centroid " << centroid.transpose() << " vs " << opencv.transpose();
  EXPECT_GT((opencv - undistorted).norm(), 1.0) << "test needs a visible distortion";
}

TEST(ExactRenderer, NoiseSigmaAsSetAndSeeded) {
  CameraIntrinsics cam = FrontalCamera();
  cam.width = 256;
  cam.height = 256;
  cam.cx = cam.cy = 127.5;
  const UniformTexture grey(0.5f);
  RenderOptions options;
  options.supersample = 1;
  options.noise_sigma = 0.004;
  options.bit_depth = 16;
  options.seed = 42;
  auto a = RenderExact(cam, FrontalPose(), grey, 0, options);
  auto b = RenderExact(cam, FrontalPose(), grey, 0, options);
  options.seed = 43;
  auto c = RenderExact(cam, FrontalPose(), grey, 0, options);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  ASSERT_EQ(a->type(), CV_16UC1);
  cv::Scalar mean, stddev;
  cv::meanStdDev(*a, mean, stddev);
  EXPECT_NEAR(mean[0] / 65535.0, 0.5, 1e-4);
  // 65536 samples: the sample sigma is within ~0.3 % of the true one.
  EXPECT_NEAR(stddev[0] / 65535.0, 0.004, 0.004 * 0.02);
  EXPECT_EQ(cv::norm(*a, *b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(*a, *c, cv::NORM_INF), 0.0);
}

// Line-spread variance of an edge along image row 24 (from the differences of neighbouring pixels).
std::pair<double, double> EdgeSpread(const cv::Mat& image) {
  double s0 = 0, s1 = 0, s2 = 0;
  for (int u = 1; u < image.cols; ++u) {
    const double d = (image.at<std::uint16_t>(24, u) - image.at<std::uint16_t>(24, u - 1)) / 65535.0;
    const double x = u - 0.5;
    s0 += d;
    s1 += d * x;
    s2 += d * x * x;
  }
  const double mean = s1 / s0;
  return {mean, s2 / s0 - mean * mean};
}

// Optical blur: convolution adds the Gaussian's variance sigma^2 to the edge's line spread and keeps
// its position.
TEST(ExactRenderer, BlurWidensEdgeAsSet) {
  CameraIntrinsics cam = FrontalCamera();
  const HalfPlaneTexture edge(20.37 - cam.cx);
  RenderOptions options;
  options.supersample = 16;
  options.bit_depth = 16;
  auto sharp = RenderExact(cam, FrontalPose(), edge, 0, options);
  options.blur_sigma_px = 2.0;
  auto blurred = RenderExact(cam, FrontalPose(), edge, 0, options);
  ASSERT_TRUE(sharp.ok() && blurred.ok());
  const auto [sharp_mean, sharp_variance] = EdgeSpread(*sharp);
  const auto [blurred_mean, blurred_variance] = EdgeSpread(*blurred);
  EXPECT_NEAR(sharp_mean, 20.37, 0.01);
  EXPECT_NEAR(blurred_mean, 20.37, 0.01);
  EXPECT_NEAR(blurred_variance - sharp_variance, 4.0, 0.02);
}

TEST(ExactRenderer, RejectsBadOptions) {
  const UniformTexture grey(0.5f);
  RenderOptions options;
  options.supersample = 0;
  EXPECT_FALSE(RenderExact(FrontalCamera(), FrontalPose(), grey, 0, options).ok());
  options = {};
  options.bit_depth = 12;
  auto r = RenderExact(FrontalCamera(), FrontalPose(), grey, 0, options);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message().find("bit depth"), std::string::npos);
  CameraIntrinsics bad = FrontalCamera();
  bad.fx = 0;
  EXPECT_FALSE(RenderExact(bad, FrontalPose(), grey, 0, RenderOptions{}).ok());
}

TEST(ExactRenderer, BackgroundWhereThePlaneIsNotSeen) {
  // A camera looking at the horizon sees the plane only in the lower part of the image.
  const CameraIntrinsics cam = FrontalCamera();
  Rigid3d pose = LookAtPlane({0, -200, 10}, {0, 0, 10});
  const UniformTexture white(1.0f);
  RenderOptions options;
  options.supersample = 2;
  options.background = 0.25f;
  auto image = RenderIrradiance(cam, pose, white, 0, options);
  ASSERT_TRUE(image.ok());
  EXPECT_FLOAT_EQ(image->at<float>(0, 32), 0.25f);
  EXPECT_FLOAT_EQ(image->at<float>(47, 32), 1.0f);
}

}  // namespace
}  // namespace camrig
