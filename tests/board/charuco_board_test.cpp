// The analytic board must be the board OpenCV draws and detects: same squares, markers, bits and corner ids.
#include "board/charuco_board.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>

#include "board/opencv_board.h"
#include "tests/support/temp_dir_test.h"

namespace camrig {
namespace {

CharucoBoardSpec Spec(int sx, int sy, bool legacy = false) {
  CharucoBoardSpec spec;
  spec.squares_x = sx;
  spec.squares_y = sy;
  spec.square_mm = 10.0;
  spec.marker_mm = 7.0;  // 7 cells of 1 mm for a 5x5 dictionary
  spec.dictionary = "DICT_5X5_100";
  spec.legacy_pattern = legacy;
  return spec;
}

// OpenCV's drawn board image (OpenCV frame: row 0 at the top of the printed board).
cv::Mat DrawWithOpenCv(const cv::aruco::CharucoBoard& cv_board, cv::Size size) {
  cv::Mat image;
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
  cv_board.generateImage(size, image, 0, 1);
#else
  const_cast<cv::aruco::CharucoBoard&>(cv_board).draw(size, image, 0, 1);
#endif
  return image;
}

// Distance (mm) from x to the nearest multiple of `step`.
double DistanceToGrid(double x, double step) {
  const double r = std::fmod(x, step);
  return std::min(r, step - r);
}

void ExpectAppearanceMatchesOpenCv(const CharucoBoardSpec& spec) {
  auto board = CharucoBoard::Create(spec);
  ASSERT_TRUE(board.ok()) << board.error().message();
  auto cv_board = MakeOpenCvBoard(*board);
  ASSERT_TRUE(cv_board.ok()) << cv_board.error().message();
  constexpr int kPixelsPerMm = 10;  // 100 px per square, 10 px per marker cell: integer everywhere
  const cv::Size size(static_cast<int>(board->width_mm()) * kPixelsPerMm,
                      static_cast<int>(board->height_mm()) * kPixelsPerMm);
  // OpenCV 4.6's draw() hard-codes the new black squares, so legacy layouts are compared only where
  // OpenCV itself can draw them (4.8+).
  const cv::Mat drawn = DrawWithOpenCv(**cv_board, size);
  ASSERT_EQ(drawn.size(), size);
  const double inset = 0.5 * (spec.square_mm - spec.marker_mm);
  const double cell = spec.marker_mm / board->marker_cells();
  int compared = 0, mismatched = 0;
  for (int v = 0; v < size.height; ++v) {
    for (int u = 0; u < size.width; ++u) {
      // Pixel centre in OpenCV board mm, then in the world frame.
      const double x_cv = (u + 0.5) / kPixelsPerMm;
      const double y_cv = (v + 0.5) / kPixelsPerMm;
      // Skip pixels next to any edge (square, marker or cell), where rasterisation rules may differ.
      const double margin = 1.5 / kPixelsPerMm;
      if (DistanceToGrid(x_cv, spec.square_mm) < margin || DistanceToGrid(y_cv, spec.square_mm) < margin)
        continue;
      const double mx = std::fmod(x_cv, spec.square_mm) - inset;
      const double my = std::fmod(y_cv, spec.square_mm) - inset;
      if (DistanceToGrid(mx + cell * 100, cell) < margin || DistanceToGrid(my + cell * 100, cell) < margin)
        continue;
      const Eigen::Vector3d world = board->WorldFromOpenCvBoard() * Eigen::Vector3d(x_cv, y_cv, 0);
      const float ours = board->IntensityAt(world.x(), world.y());
      const float theirs = drawn.at<std::uint8_t>(v, u) / 255.0f;
      ++compared;
      if (std::abs(ours - theirs) > 0.01f) ++mismatched;
    }
  }
  EXPECT_GT(compared, size.area() / 3);
  EXPECT_EQ(mismatched, 0) << "of " << compared << " pixels compared";
}

TEST(CharucoBoard, AppearanceEqualsOpenCvDrawingOddRows) {
  ExpectAppearanceMatchesOpenCv(Spec(7, 5));
}
TEST(CharucoBoard, AppearanceEqualsOpenCvDrawingEvenRows) {
  ExpectAppearanceMatchesOpenCv(Spec(6, 4));
}
#if CAMRIG_OPENCV_OBJDETECT_ARUCO && (CV_VERSION_MAJOR > 4 || CV_VERSION_MINOR >= 8)
TEST(CharucoBoard, AppearanceEqualsOpenCvDrawingLegacyEvenRows) {
  ExpectAppearanceMatchesOpenCv(Spec(6, 4, true));
}
#endif

TEST(CharucoBoard, LegacyLayoutDiffersOnlyForEvenRows) {
  auto odd_new = CharucoBoard::Create(Spec(5, 5));
  auto odd_legacy = CharucoBoard::Create(Spec(5, 5, true));
  auto even_new = CharucoBoard::Create(Spec(5, 4));
  auto even_legacy = CharucoBoard::Create(Spec(5, 4, true));
  ASSERT_TRUE(odd_new.ok() && odd_legacy.ok() && even_new.ok() && even_legacy.ok());
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 5; ++c) EXPECT_EQ(odd_new->MarkerIdAt(r, c), odd_legacy->MarkerIdAt(r, c));
  }
  EXPECT_TRUE(even_new->IsBlackSquare(0, 0));
  EXPECT_FALSE(even_legacy->IsBlackSquare(0, 0));
  // Legacy boards started black at the bottom-left (the old origin) whatever the row count.
  EXPECT_TRUE(even_legacy->IsBlackSquare(3, 0));
  EXPECT_TRUE(odd_legacy->IsBlackSquare(4, 0));
  // The printed bottom-left corner of the world frame: the square just inside (0.5, 0.5) mm.
  EXPECT_EQ(even_legacy->IntensityAt(0.5, 0.5), 0.0f);
  EXPECT_EQ(even_new->IntensityAt(0.5, 0.5), 1.0f);  // white square, outside its marker
}

TEST(CharucoBoard, LegacyOpenCvBoardMarkersMatchOurLayout) {
  auto board = CharucoBoard::Create(Spec(5, 4, true));
  ASSERT_TRUE(board.ok());
  auto cv_board = MakeOpenCvBoard(*board);
  ASSERT_TRUE(cv_board.ok()) << cv_board.error().message();
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
  const auto& obj_points = (*cv_board)->getObjPoints();
  const auto& ids = (*cv_board)->getIds();
#else
  const auto& obj_points = (*cv_board)->objPoints;
  const auto& ids = (*cv_board)->ids;
#endif
  ASSERT_EQ(static_cast<int>(ids.size()), board->num_markers());
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const cv::Point3f centre = (obj_points[i][0] + obj_points[i][2]) * 0.5f;
    const int col = static_cast<int>(centre.x / 10.0f);
    const int row = static_cast<int>(centre.y / 10.0f);
    EXPECT_EQ(board->MarkerIdAt(row, col), ids[i]) << "marker " << i;
  }
}

TEST(CharucoBoard, CornersEqualOpenCvChessboardCornersAfterFrameConversion) {
  for (const auto& spec : {Spec(7, 5), Spec(6, 4), Spec(6, 4, true)}) {
    auto board = CharucoBoard::Create(spec);
    ASSERT_TRUE(board.ok());
    auto cv_board = MakeOpenCvBoard(*board);
    ASSERT_TRUE(cv_board.ok()) << cv_board.error().message();
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
    const std::vector<cv::Point3f> cv_corners = (*cv_board)->getChessboardCorners();
#else
    const std::vector<cv::Point3f> cv_corners = (*cv_board)->chessboardCorners;
#endif
    ASSERT_EQ(static_cast<int>(cv_corners.size()), board->num_corners());
    ASSERT_EQ(board->num_corners(), (spec.squares_x - 1) * (spec.squares_y - 1));
    const Rigid3d world_from_cv = board->WorldFromOpenCvBoard();
    for (int id = 0; id < board->num_corners(); ++id) {
      const auto& p = cv_corners[static_cast<std::size_t>(id)];
      const Eigen::Vector3d expected = world_from_cv * Eigen::Vector3d(p.x, p.y, p.z);
      EXPECT_LT((board->CornersWorld()[static_cast<std::size_t>(id)] - expected).norm(), 1e-4)
          << "corner " << id;
    }
  }
}

TEST(CharucoBoard, WorldFrameIsLowerLeftYUpZTowardsViewer) {
  auto board = CharucoBoard::Create(Spec(7, 5));
  ASSERT_TRUE(board.ok());
  const Rigid3d world_from_cv = board->WorldFromOpenCvBoard();
  EXPECT_NEAR(world_from_cv.rotation.determinant(), 1.0, 1e-12);
  // OpenCV's top-left origin is our (0, H); its bottom-left (0, H) is our origin; its +z (into the board,
  // away from the camera) is our -z.
  EXPECT_LT((world_from_cv * Eigen::Vector3d(0, 0, 0) - Eigen::Vector3d(0, 50, 0)).norm(), 1e-12);
  EXPECT_LT((world_from_cv * Eigen::Vector3d(0, 50, 0)).norm(), 1e-12);
  EXPECT_LT((world_from_cv * Eigen::Vector3d(0, 0, 1) - Eigen::Vector3d(0, 50, -1)).norm(), 1e-12);
  // Corner 0 is the top-left inner corner as printed: (square, H - square) in the world frame.
  EXPECT_LT((board->CornersWorld()[0] - Eigen::Vector3d(10, 40, 0)).norm(), 1e-12);
  // Outside the board is white margin.
  EXPECT_EQ(board->IntensityAt(-1, 10), 1.0f);
  EXPECT_EQ(board->IntensityAt(10, 51), 1.0f);
  // Top-left square (world y in (40, 50)) is black in the new layout.
  EXPECT_EQ(board->IntensityAt(5, 45), 0.0f);
}

TEST(CharucoBoard, RejectsBadSpecs) {
  auto bad_dictionary = Spec(5, 5);
  bad_dictionary.dictionary = "DICT_5X5_101";
  auto result = CharucoBoard::Create(bad_dictionary);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.error().message().find("DICT_5X5_101"), std::string::npos) << result.error().message();

  auto big_marker = Spec(5, 5);
  big_marker.marker_mm = 10.0;
  EXPECT_FALSE(CharucoBoard::Create(big_marker).ok());

  auto too_many = Spec(20, 20);  // 200 markers
  too_many.dictionary = "DICT_4X4_50";
  result = CharucoBoard::Create(too_many);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.error().message().find("has only 50"), std::string::npos) << result.error().message();

  EXPECT_FALSE(CharucoBoard::Create(Spec(1, 5)).ok());
}

class BoardYaml : public testing_support::TempDirTest {};

TEST_F(BoardYaml, RoundTrip) {
  CharucoBoardSpec spec = Spec(9, 6, true);
  spec.square_mm = 24.987654321;
  spec.marker_mm = 18.25;
  spec.dictionary = "DICT_6X6_250";
  const std::string path = (dir_ / "board.yaml").string();
  ASSERT_TRUE(WriteBoardYaml(path, spec).ok());
  auto read = ReadBoardYaml(path);
  ASSERT_TRUE(read.ok()) << read.error().message();
  EXPECT_EQ(read->squares_x, 9);
  EXPECT_EQ(read->squares_y, 6);
  EXPECT_EQ(read->square_mm, spec.square_mm);
  EXPECT_EQ(read->marker_mm, spec.marker_mm);
  EXPECT_EQ(read->dictionary, "DICT_6X6_250");
  EXPECT_TRUE(read->legacy_pattern);
}

TEST_F(BoardYaml, ErrorsNameFileLineAndKey) {
  const std::string base = "squares_x: 7\nsquares_y: 5\nsquare_mm: 10\nmarker_mm: 7\n";
  struct Case {
    std::string text, expect_key, expect_line;
  };
  const Case cases[] = {
      {base + "dictionary: DICT_9X9_1\n", "dictionary", ":5"},
      {"squares_x: seven\nsquares_y: 5\nsquare_mm: 10\nmarker_mm: 7\ndictionary: DICT_5X5_100\n", "squares_x",
       ":1"},
      {"squares_x: 7\nsquares_y: 5\nsquare_mm: 10\nmarker_mm: 12\ndictionary: DICT_5X5_100\n", "marker_mm",
       ":4"},
      {base + "dictionary: DICT_5X5_100\nsquare_size: 3\n", "square_size", ""},
      {"squares_x: 7\nsquares_y: 5\nsquare_mm: 10\ndictionary: DICT_5X5_100\n", "marker_mm", ""},
  };
  for (const auto& c : cases) {
    const std::string path = Write("bad.yaml", c.text);
    auto read = ReadBoardYaml(path);
    ASSERT_FALSE(read.ok()) << c.text;
    const std::string& msg = read.error().message();
    EXPECT_NE(msg.find("bad.yaml"), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.expect_key), std::string::npos) << msg;
    if (!c.expect_line.empty()) {
      EXPECT_NE(msg.find("bad.yaml" + c.expect_line), std::string::npos) << msg;
    }
  }
  auto missing = ReadBoardYaml((dir_ / "absent.yaml").string());
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().message().find("absent.yaml"), std::string::npos);
}

}  // namespace
}  // namespace camrig
