#include "render/scene_config.h"

#include <gtest/gtest.h>

namespace camrig {
namespace {

Expected<SceneConfig> Parse(const std::string& text) {
  CAMRIG_ASSIGN_OR_RETURN(YamlNode root, LoadYamlString(text, "node.yaml"));
  CAMRIG_ASSIGN_OR_RETURN(YamlNode section, root.Child("synthetic"));
  SceneConfig config;
  CAMRIG_RETURN_IF_ERROR(ParseSceneConfig(section, 1640, 1232, &config));
  return config;
}

TEST(SceneConfig, ParsesTheDocumentedExample) {
  auto config = Parse(R"(
synthetic:
  scene: speckle
  speckle: {seed: 3, density_per_mm2: 1.5, dot_radius_mm: [0.15, 0.35], region_mm: [0, 0, 300, 200]}
  displacement: {translation_mm_per_s: [0.5, 0.0], shear_band: {point_mm: [150, 100], angle_deg: 30, width_mm: 10, slip_mm_per_s: 0.2}}
  intrinsics: {fx: 1357, fy: 1358, cx: 819.5, cy: 615.5, distortion: [0.1, -0.2, 0, 0, 0.05]}
  pose: {position_mm: [75, 50, 400], look_at_mm: [75, 50, 0]}
  noise_sigma: 0.004
)");
  ASSERT_TRUE(config.ok()) << config.error().message();
  EXPECT_EQ(config->speckle.seed, 3u);
  EXPECT_DOUBLE_EQ(config->speckle.density_per_mm2, 1.5);
  EXPECT_DOUBLE_EQ(config->speckle.region_mm.x1, 300);
  EXPECT_DOUBLE_EQ(config->motion.velocity_mm_per_s().x(), 0.5);
  ASSERT_TRUE(config->motion.shear_band().has_value());
  EXPECT_DOUBLE_EQ(config->motion.shear_band()->width_mm, 10);
  EXPECT_DOUBLE_EQ(config->camera.fy, 1358);
  EXPECT_DOUBLE_EQ(config->camera.distortion[4], 0.05);
  EXPECT_EQ(config->camera.width, 1640);
  ASSERT_TRUE(config->cam_from_world.has_value());
  EXPECT_LT((config->cam_from_world->SourceOrigin() - Eigen::Vector3d(75, 50, 400)).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(config->render.noise_sigma, 0.004);
}

TEST(SceneConfig, DefaultsToPiCameraFramingTheSpeckle) {
  SceneConfig config;
  ASSERT_TRUE(
      ParseSceneConfig(YamlNode(YAML::Node(), "camera.synthetic", std::make_shared<std::string>("x.yaml")),
                       1640, 1232, &config)
          .ok());
  EXPECT_NEAR(config.camera.fx, 1357.1, 0.1);  // 3.04 mm / 1.12 um, 2x2 binned
  auto scene = BuildScene(config);
  ASSERT_TRUE(scene.ok()) << scene.error().message();
  // The region's corners are all in view.
  const PlaneRect r = config.speckle.region_mm;
  for (const auto& [x, y] : {std::pair{r.x0, r.y0}, {r.x1, r.y0}, {r.x0, r.y1}, {r.x1, r.y1}}) {
    const auto p = ProjectToPixel(scene->camera, scene->cam_from_world * Eigen::Vector3d(x, y, 0));
    ASSERT_TRUE(p.has_value());
    EXPECT_GE(p->x(), 0);
    EXPECT_LE(p->x(), 1639);
    EXPECT_GE(p->y(), 0);
    EXPECT_LE(p->y(), 1231);
  }
  EXPECT_TRUE(scene->speckle != nullptr);
}

TEST(SceneConfig, ErrorsNameTheKey) {
  const struct {
    const char* yaml;
    const char* expected;
  } cases[] = {
      {"synthetic: {scene: sand}", "synthetic.scene"},
      {"synthetic: {speckle: {density: 2}}", "synthetic.speckle.density"},
      {"synthetic: {speckle: {dot_radius_mm: [0.3]}}", "synthetic.speckle.dot_radius_mm"},
      {"synthetic: {speckle: {region_mm: [0, 0, -1, 5]}}", "synthetic.speckle.region_mm"},
      {"synthetic: {displacement: {shear_band: {point_mm: [1, 2], angle_deg: 30}}}", "width_mm"},
      {"synthetic: {intrinsics: {fx: -3}}", "synthetic.intrinsics.fx"},
      {"synthetic: {intrinsics: {distortion: [0.1, 0.2]}}", "synthetic.intrinsics.distortion"},
      {"synthetic: {pose: {position_mm: [0, 0, 100]}}", "look_at_mm"},
      {"synthetic: {pose: {position_mm: [0, 0, 100], look_at_mm: [0, 0, 0], rvec: [0, 0, 0]}}",
       "synthetic.pose"},
      {"synthetic: {noise_sigma: lots}", "synthetic.noise_sigma"},
      {"synthetic: {bit_depth: 12}", "synthetic.bit_depth"},
      {"synthetic: {board: b.yaml}", "synthetic.board"},
  };
  for (const auto& c : cases) {
    auto config = Parse(c.yaml);
    ASSERT_FALSE(config.ok()) << c.yaml;
    EXPECT_NE(config.error().message().find(c.expected), std::string::npos)
        << c.yaml << " -> " << config.error().message();
    EXPECT_NE(config.error().message().find("node.yaml:"), std::string::npos) << config.error().message();
  }
}

}  // namespace
}  // namespace camrig
