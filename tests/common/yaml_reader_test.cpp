#include "common/yaml_reader.h"

#include <gtest/gtest.h>

namespace camrig {
namespace {

TEST(YamlReader, ReadsValuesAndDefaults) {
  auto doc = LoadYamlString("camera:\n  width: 640\n  gain: 2.5\n  id: cam0\n", "node.yaml");
  ASSERT_TRUE(doc.ok()) << doc.error().message();
  auto camera = doc->Child("camera");
  ASSERT_TRUE(camera.ok());
  int width = 0;
  double gain = 0;
  std::string id;
  int height = 480;
  EXPECT_TRUE(camera->Get("width", &width).ok());
  EXPECT_TRUE(camera->Get("gain", &gain).ok());
  EXPECT_TRUE(camera->Get("id", &id).ok());
  EXPECT_TRUE(camera->GetOptional("height", &height).ok());
  EXPECT_EQ(width, 640);
  EXPECT_DOUBLE_EQ(gain, 2.5);
  EXPECT_EQ(id, "cam0");
  EXPECT_EQ(height, 480);
}

TEST(YamlReader, ErrorNamesFileLineKeyAndExpectation) {
  auto doc = LoadYamlString("camera:\n  width: 640\n  exposure_us: fast\n", "rig/node.yaml");
  ASSERT_TRUE(doc.ok());
  auto camera = doc->Child("camera");
  ASSERT_TRUE(camera.ok());
  std::int64_t exposure = 0;
  const Status s = camera->GetInRange("exposure_us", std::int64_t{1}, std::int64_t{1000000}, &exposure, true);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().message(),
            "rig/node.yaml:3: camera.exposure_us: expected an integer in [1, 1000000], got 'fast'");
}

TEST(YamlReader, MissingKeyAndUnknownKey) {
  auto doc = LoadYamlString("camera:\n  widht: 640\n", "n.yaml");
  ASSERT_TRUE(doc.ok());
  auto camera = doc->Child("camera");
  int width = 0;
  const Status missing = camera->Get("width", &width);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message().find("camera: missing required key 'width'"), std::string::npos);
  const Status unknown = camera->CheckKnownKeys({"width", "height"});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().message().find("n.yaml:2: camera.widht: unknown key"), std::string::npos)
      << unknown.error().message();
}

TEST(YamlReader, ChoiceAndSyntaxError) {
  auto doc = LoadYamlString("mode: strobe\n", "n.yaml");
  ASSERT_TRUE(doc.ok());
  std::string mode = "still";
  const Status s = doc->GetChoice("mode", {"still", "burst", "gate"}, &mode, true);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message().find("expected one of {still, burst, gate}, got 'strobe'"),
            std::string::npos);

  auto bad = LoadYamlString("a: [1, 2\nb: 3\n", "broken.yaml");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code(), Errc::kParse);
  EXPECT_NE(bad.error().message().find("broken.yaml:"), std::string::npos);
}

TEST(YamlReader, MissingFileIsNotFound) {
  auto doc = LoadYamlFile("/nonexistent/camrig.yaml");
  ASSERT_FALSE(doc.ok());
  EXPECT_EQ(doc.error().code(), Errc::kNotFound);
  EXPECT_NE(doc.error().message().find("/nonexistent/camrig.yaml"), std::string::npos);
}

TEST(YamlReader, DuplicateKeysAreErrorsNamingBothLines) {
  auto doc = LoadYamlString("camera:\n  width: 640\n  height: 480\n  width: 320\n", "node.yaml");
  ASSERT_FALSE(doc.ok());
  EXPECT_NE(doc.error().message().find("node.yaml:4: camera.width: duplicate key (first at line 2)"),
            std::string::npos)
      << doc.error().message();
  auto top = LoadYamlString("a: 1\nb: 2\na: 3\n", "n.yaml");
  ASSERT_FALSE(top.ok());
  EXPECT_NE(top.error().message().find("n.yaml:3: a: duplicate key (first at line 1)"), std::string::npos)
      << top.error().message();
  auto in_list = LoadYamlString("nodes:\n  - id: a\n    id: b\n", "rig.yaml");
  ASSERT_FALSE(in_list.ok());
  EXPECT_NE(in_list.error().message().find("rig.yaml:3: nodes[0].id: duplicate key (first at line 2)"),
            std::string::npos)
      << in_list.error().message();
  EXPECT_TRUE(LoadYamlString("a:\n  x: 1\nb:\n  x: 2\n", "n.yaml").ok())
      << "same key in two mappings is fine";
}

}  // namespace
}  // namespace camrig
