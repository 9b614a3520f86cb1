// GeoPIV-RG .mat input: a [patches x (1 + images) x 3] array, 1-based MATLAB pixel positions.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "calib/field_io.h"

namespace camrig::calib {
namespace {

class FieldIoGeoPiv : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!GeoPivSupported()) GTEST_SKIP() << "built without matio";
    dir_ = std::filesystem::temp_directory_path() /
           ("camrig_field_io_geopiv_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  std::filesystem::path dir_;
};

TEST_F(FieldIoGeoPiv, ConvertsOneBasedPositionsAndDropsNaNPatches) {
  // 3 patches, 3 images; patch 2 lost in image 3.
  const std::vector<std::vector<double>> x = {{11, 11.5, 12.25}, {41, 41, NAN}, {71, 70.5, 70}};
  const std::vector<std::vector<double>> y = {{21, 21.5, 22}, {21, 21, 21}, {51, 51.25, 51.5}};
  const std::string path = (dir_ / "piv.mat").string();
  ASSERT_TRUE(WriteGeoPivMat(path, "data", x, y).ok());

  const auto field = ReadGeoPivMat(path, {});
  ASSERT_TRUE(field.ok()) << field.error().message();
  EXPECT_TRUE(field->has_displacement);
  EXPECT_EQ(field->dropped, 1);
  ASSERT_EQ(field->points.size(), 2u);
  // MATLAB's (1, 1) is our (0, 0).
  EXPECT_EQ(field->points[0].pixel, Eigen::Vector2d(10, 20));
  EXPECT_EQ(*field->points[0].displacement_px, Eigen::Vector2d(1.25, 1.0));  // image 1 -> last image
  EXPECT_EQ(field->points[1].pixel, Eigen::Vector2d(70, 50));
  EXPECT_EQ(field->points[1].source_line, 3);
  EXPECT_EQ(field->points[1].fields[0], "3");  // patch number

  GeoPivOptions pair;
  pair.reference_image = 1;
  pair.deformed_image = 2;
  const auto first_pair = ReadGeoPivMat(path, pair);
  ASSERT_TRUE(first_pair.ok()) << first_pair.error().message();
  EXPECT_EQ(first_pair->points.size(), 3u);
  EXPECT_EQ(*first_pair->points[2].displacement_px, Eigen::Vector2d(-0.5, 0.25));
}

TEST_F(FieldIoGeoPiv, BadRequestsAreClearErrors) {
  const std::string path = (dir_ / "piv.mat").string();
  ASSERT_TRUE(WriteGeoPivMat(path, "results", {{1, 2}}, {{3, 4}}).ok());
  // Found as the file's only 3-D array when neither data nor uvdata exists.
  EXPECT_TRUE(ReadGeoPivMat(path, {}).ok());
  GeoPivOptions missing;
  missing.variable = "uvdata";
  auto no_var = ReadGeoPivMat(path, missing);
  ASSERT_FALSE(no_var.ok());
  EXPECT_NE(no_var.error().message().find("uvdata"), std::string::npos);
  GeoPivOptions out_of_range;
  out_of_range.deformed_image = 5;
  auto range = ReadGeoPivMat(path, out_of_range);
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.error().message().find("1..2"), std::string::npos) << range.error().message();
  auto not_mat = ReadGeoPivMat((dir_ / "absent.mat").string(), {});
  EXPECT_FALSE(not_mat.ok());
}

}  // namespace
}  // namespace camrig::calib
