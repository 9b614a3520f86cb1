// The `board` and `intrinsics` subcommands, run in-process through CLI11: files written, exit codes, and
// errors that name the file or flag.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>

#include "board/charuco_board.h"
#include "calib/board_print.h"
#include "calib/cli.h"

namespace camrig::calib {
namespace {

class CliIntrinsics : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("camrig_cli_intrinsics_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Runs the subcommands as camrig-calib's main does; returns the exit code (2 for a flag parse error).
  int Run(std::vector<std::string> args) {
    CLI::App app{"test"};
    app.require_subcommand(1);
    int exit_code = 0;
    AddBoardCommand(app, exit_code);
    AddIntrinsicsCommand(app, exit_code);
    std::vector<const char*> argv{"camrig-calib"};
    for (const auto& a : args) argv.push_back(a.c_str());
    try {
      app.parse(static_cast<int>(argv.size()), const_cast<char**>(argv.data()));
    } catch (const CLI::ParseError& e) {
      return e.get_exit_code() == 0 ? 0 : 2;
    }
    return exit_code;
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

TEST_F(CliIntrinsics, BoardWritesYamlTrueSizeSvgAndPreviewAndWarnsAboutEvenRows) {
  ::testing::internal::CaptureStderr();
  const int code = Run({"board", "--squares-x", "7", "--squares-y", "6", "--square-mm", "25", "--marker-mm",
                        "18", "--dictionary", "DICT_5X5_100", "--margin-mm", "10", "--out", Path("out")});
  const std::string err = ::testing::internal::GetCapturedStderr();
  ASSERT_EQ(code, 0) << err;
  EXPECT_NE(err.find("even number of rows"), std::string::npos) << err;
  EXPECT_NE(err.find("calipers"), std::string::npos) << err;
  auto spec = ReadBoardYaml(Path("out/board.yaml"));
  ASSERT_TRUE(spec.ok()) << spec.error().message();
  EXPECT_EQ(spec->squares_y, 6);
  EXPECT_EQ(spec->square_mm, 25.0);
  std::ifstream svg_file(Path("out/board.svg"));
  std::stringstream svg;
  svg << svg_file.rdbuf();
  // 7 x 25 + 2 x 10 = 195 mm by 6 x 25 + 2 x 10 + 28 (the strip of marks) = 198 mm, user units = mm.
  EXPECT_NE(svg.str().find("width=\"195mm\" height=\"198mm\" viewBox=\"0 0 195 198\""), std::string::npos);
  EXPECT_NE(svg.str().find("THIS EDGE DOWN"), std::string::npos);
  EXPECT_NE(svg.str().find("PRINT AT 100 %"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(Path("out/board.pdf")));
  const cv::Mat preview = cv::imread(Path("out/board.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(preview.empty());
  EXPECT_NEAR(static_cast<double>(preview.cols) / preview.rows, 195.0 / 170.0, 0.01);
}

TEST_F(CliIntrinsics, OddRowBoardHasNoLayoutWarning) {
  ::testing::internal::CaptureStderr();
  const int code = Run({"board", "--squares-x", "9", "--squares-y", "7", "--square-mm", "20", "--marker-mm",
                        "14", "--out", Path("odd")});
  const std::string err = ::testing::internal::GetCapturedStderr();
  ASSERT_EQ(code, 0) << err;
  EXPECT_EQ(err.find("even number of rows"), std::string::npos) << err;
}

TEST_F(CliIntrinsics, BadInputExitsWithTwoAndNamesTheProblem) {
  ::testing::internal::CaptureStderr();
  int code = Run({"intrinsics", "--board", Path("absent.yaml"), "--out", Path("camera.yaml"), Path("img")});
  std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find("absent.yaml"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(Path("camera.yaml")));

  // Unknown flag and missing required flag: CLI11 parse errors.
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Run({"intrinsics", "--bored", "x", "--out", "y", "z"}), 2);
  EXPECT_EQ(Run({"board", "--squares-x", "5", "--out", Path("b")}), 2);
  EXPECT_EQ(Run({"board", "--squares-x", "five", "--squares-y", "5", "--square-mm", "1", "--marker-mm", "0.5",
                 "--out", Path("b")}),
            2);
  ::testing::internal::GetCapturedStderr();

  // A bad board spec and an unknown dictionary are bad input too.
  ::testing::internal::CaptureStderr();
  code = Run({"board", "--squares-x", "5", "--squares-y", "5", "--square-mm", "10", "--marker-mm", "12",
              "--out", Path("b")});
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find("marker_mm"), std::string::npos) << err;
  ::testing::internal::CaptureStderr();
  code = Run({"board", "--squares-x", "5", "--squares-y", "5", "--square-mm", "10", "--marker-mm", "7",
              "--dictionary", "DICT_5X5", "--out", Path("b")});
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find("DICT_5X5"), std::string::npos) << err;

  // Images that hold no board: too few usable views, listed.
  ASSERT_EQ(Run({"board", "--squares-x", "5", "--squares-y", "5", "--square-mm", "10", "--marker-mm", "7",
                 "--out", Path("b")}),
            0);
  std::filesystem::create_directories(Path("img"));
  for (int i = 0; i < 3; ++i) {
    cv::imwrite(Path("img/blank" + std::to_string(i) + ".png"), cv::Mat(60, 80, CV_8UC1, cv::Scalar(200)));
  }
  ::testing::internal::CaptureStderr();
  code = Run({"intrinsics", "--board", Path("b/board.yaml"), "--out", Path("camera.yaml"), Path("img")});
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 2);
  EXPECT_NE(err.find("blank1.png"), std::string::npos) << err;
  EXPECT_NE(err.find("only 0 usable view"), std::string::npos) << err;
}

// Runs a shell command; its exit status.
int Shell(const std::string& command) {
  return std::system(command.c_str());
}

TEST_F(CliIntrinsics, PdfRastersToTheAnalyticBoardOnA4WithLabelScaleBarAndOriginMark) {
  if (Shell("command -v pdftoppm >/dev/null && command -v pdftotext >/dev/null") != 0) {
    GTEST_SKIP() << "pdftoppm/pdftotext (poppler-utils) not installed";
  }
  // 9 x 7 squares of 18 mm, markers of 14 mm = 7 cells of 2 mm: every edge at a whole millimetre.
  ASSERT_EQ(Run({"board", "--squares-x", "9", "--squares-y", "7", "--square-mm", "18", "--marker-mm", "14",
                 "--paper", "a4", "--out", Path("pdf")}),
            0);
  ASSERT_EQ(Shell("pdftoppm -r 127 -gray -png -singlefile " + Path("pdf/board.pdf") + " " + Path("page")), 0);
  ASSERT_EQ(Shell("pdftotext " + Path("pdf/board.pdf") + " " + Path("page.txt")), 0);
  const cv::Mat page = cv::imread(Path("page.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(page.empty());
  constexpr double kPxPerMm = 127 / 25.4;
  EXPECT_NEAR(page.cols / kPxPerMm, 210, 0.5);  // A4 portrait
  EXPECT_NEAR(page.rows / kPxPerMm, 297, 0.5);
  CharucoBoardSpec spec{9, 7, 18, 14};
  auto board = CharucoBoard::Create(spec);
  ASSERT_TRUE(board.ok());
  const SheetLayout sheet = LayoutSheet(*board, 10);
  const double left = (210 - sheet.width_mm) / 2 + sheet.board_left_mm;
  const double top = (297 - sheet.height_mm) / 2 + sheet.board_top_mm;
  const auto grey_at = [&](double x_mm, double y_mm) {
    return page.at<std::uint8_t>(static_cast<int>(y_mm * kPxPerMm), static_cast<int>(x_mm * kPxPerMm));
  };
  int samples = 0, mismatched = 0;
  for (double x = 0.5; x < board->width_mm(); x += 1) {
    for (double y = 0.5; y < board->height_mm(); y += 1, ++samples) {
      const bool white = board->IntensityAt(x, y) > 0.5f;  // world: y up from the lower-left corner
      const bool printed_white = grey_at(left + x, top + board->height_mm() - y) > 128;
      if (white != printed_white) ++mismatched;
    }
  }
  EXPECT_EQ(mismatched, 0) << "of " << samples;
  // The x axis of the origin mark runs 4 mm below the bottom edge, from the corner to the right.
  int dark = 0;
  for (double x = 2; x < 25; x += 1) dark += grey_at(left + x, top + board->height_mm() + 4) < 128 ? 1 : 0;
  EXPECT_GT(dark, 20);
  std::ifstream text_file(Path("page.txt"));
  std::stringstream text;
  text << text_file.rdbuf();
  EXPECT_NE(text.str().find("PRINT AT 100 %"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("9 x 7 squares, square 18 mm, marker 14 mm, DICT_5X5_100"), std::string::npos)
      << text.str();
  EXPECT_NE(text.str().find("THIS EDGE DOWN"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("100 mm"), std::string::npos) << text.str();
}

TEST_F(CliIntrinsics, BoardTooBigForThePaperIsWarned) {
  ::testing::internal::CaptureStderr();
  ASSERT_EQ(Run({"board", "--squares-x", "15", "--squares-y", "11", "--square-mm", "20", "--marker-mm", "15",
                 "--out", Path("big")}),
            0);
  std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("does not fit on A4"), std::string::npos) << err;
  ::testing::internal::CaptureStderr();
  ASSERT_EQ(Run({"board", "--squares-x", "15", "--squares-y", "11", "--square-mm", "20", "--marker-mm", "15",
                 "--paper", "A3", "--out", Path("big")}),
            0);
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err.find("does not fit"), std::string::npos) << err;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(Run({"board", "--squares-x", "5", "--squares-y", "5", "--square-mm", "20", "--marker-mm", "15",
                 "--paper", "B5", "--out", Path("big")}),
            2);
  err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("B5"), std::string::npos) << err;
}

TEST(BoardPrint, SvgRectanglesAreTheAnalyticBoard) {
  CharucoBoardSpec spec;
  spec.squares_x = 6;
  spec.squares_y = 5;
  spec.square_mm = 30;
  spec.marker_mm = 21;
  auto board = CharucoBoard::Create(spec);
  ASSERT_TRUE(board.ok());
  constexpr double kMargin = 5;
  const std::string svg = BoardSvg(*board, kMargin);
  // Paint the rectangles in document order on a 0.5 mm raster and compare with IntensityAt.
  constexpr double kStep = 0.5;
  const int w = static_cast<int>((board->width_mm() + 2 * kMargin) / kStep);
  const int h = static_cast<int>((board->height_mm() + 2 * kMargin) / kStep);
  cv::Mat painted(h, w, CV_8UC1, cv::Scalar(128));
  const std::regex rect(
      "<rect x=\"([0-9.]+)\" y=\"([0-9.]+)\" width=\"([0-9.]+)\" height=\"([0-9.]+)\" "
      "fill=\"#(000000|ffffff)\"/>");
  int rects = 0;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), rect); it != std::sregex_iterator();
       ++it, ++rects) {
    const double x = std::stod((*it)[1]), y = std::stod((*it)[2]);
    const double rw = std::stod((*it)[3]), rh = std::stod((*it)[4]);
    const std::uint8_t value = (*it)[5] == "000000" ? 0 : 255;
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const double px = (u + 0.5) * kStep, py = (v + 0.5) * kStep;
        if (px >= x && px < x + rw && py >= y && py < y + rh) painted.at<std::uint8_t>(v, u) = value;
      }
    }
  }
  EXPECT_GT(rects, 15);
  int mismatched = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const double x_world = (u + 0.5) * kStep - kMargin;
      const double y_world = board->height_mm() + kMargin - (v + 0.5) * kStep;
      const std::uint8_t expected = board->IntensityAt(x_world, y_world) > 0.5f ? 255 : 0;
      if (painted.at<std::uint8_t>(v, u) != expected) ++mismatched;
    }
  }
  EXPECT_EQ(mismatched, 0) << "of " << w * h;
}

}  // namespace
}  // namespace camrig::calib
