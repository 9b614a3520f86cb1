// Diagnosis before and after the solve, against rendered truth (small images, few views, so it stays fast):
// a board.yaml that does not describe the print is named from the marker ids before any solve; one warped
// view among good ones is flagged, and dropping it brings fx back to the truth; a duplicated image is
// refused; the majority image size wins; a handful of views calibrates with a warning; missing tilt is warned
// about.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>

#include "board/charuco_board.h"
#include "calib/board_check.h"
#include "calib/cli.h"
#include "calib/file_hash.h"
#include "calib/intrinsics.h"
#include "calib/pose.h"
#include "calib/report.h"
#include "calib/report_figures.h"
#include "calib/uncertainty.h"
#include "render/charuco_texture.h"
#include "render/exact_renderer.h"

namespace camrig::calib {
namespace {

CharucoBoard MakeBoard(int squares_x, int squares_y, const std::string& dictionary = "DICT_5X5_100") {
  CharucoBoardSpec spec;
  spec.squares_x = squares_x;
  spec.squares_y = squares_y;
  spec.square_mm = 15;
  spec.marker_mm = 10.5;
  spec.dictionary = dictionary;
  auto board = CharucoBoard::Create(spec);
  EXPECT_TRUE(board.ok()) << board.error().message();
  return *board;
}

CameraIntrinsics SmallCamera() {
  CameraIntrinsics camera;
  camera.width = 480;
  camera.height = 360;
  camera.fx = 452.5;
  camera.fy = 451.2;
  camera.cx = 243.1;
  camera.cy = 176.4;
  camera.distortion = {-0.12, 0.08, 0.0008, -0.0006, -0.02};
  return camera;
}

// Board poses tilted up to ~35° in every direction (frontal_only: within ~3°), the board moved about the
// image.
std::vector<Rigid3d> Poses(const CharucoBoard& board, int count, std::uint32_t seed,
                           bool frontal_only = false) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const Eigen::Vector3d centre(board.width_mm() / 2, board.height_mm() / 2, 0);
  std::vector<Rigid3d> poses;
  while (static_cast<int>(poses.size()) < count) {
    const double tilt = frontal_only ? 0.05 * std::abs(unit(rng)) : 0.25 + 0.35 * std::abs(unit(rng));
    const double azimuth = M_PI * unit(rng);
    const double distance = 230 + 40 * unit(rng);
    const Eigen::Vector3d look_at = centre + Eigen::Vector3d(30 * unit(rng), 20 * unit(rng), 0);
    const Eigen::Vector3d position =
        look_at + distance * Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth),
                                             std::sin(tilt) * std::sin(azimuth), std::cos(tilt));
    Rigid3d turn;  // roll, and a pan/tilt that moves the board across the image (and tilts it)
    const double pan = frontal_only ? 0.02 : 1.0;
    turn.rotation = (Eigen::AngleAxisd(0.4 * unit(rng), Eigen::Vector3d::UnitZ()) *
                     Eigen::AngleAxisd(0.15 * pan * unit(rng), Eigen::Vector3d::UnitX()) *
                     Eigen::AngleAxisd(0.2 * pan * unit(rng), Eigen::Vector3d::UnitY()))
                        .toRotationMatrix();
    const Rigid3d pose = turn * LookAtPlane(position, look_at);
    if (ProjectBoardCorners(board, SmallCamera(), pose, 4.0).size() < 20) continue;
    poses.push_back(pose);
  }
  return poses;
}

cv::Mat Render(const CharucoBoard& board, const Rigid3d& pose, std::uint64_t seed) {
  const CharucoTexture texture(board, 10.0);
  RenderOptions options;
  options.supersample = 3;
  options.background = 0.45f;
  options.noise_sigma = 0.004;
  options.seed = seed;
  auto image = RenderExact(SmallCamera(), pose, texture, 0.0, options);
  EXPECT_TRUE(image.ok()) << image.error().message();
  return *image;
}

ViewObservation Observe(const cv::Mat& image, const CharucoBoard& board, const std::string& name) {
  ViewObservation view;
  view.source = name;
  view.width = image.cols;
  view.height = image.rows;
  view.sha256 = Sha256Hex(std::string_view(reinterpret_cast<const char*>(image.data), image.total()));
  auto detection = DetectCharuco(image, board, {}, &view.markers);
  if (detection.ok()) {
    view.detection = *detection;
  } else {
    view.error = detection.error().message();
  }
  return view;
}

// Ten 9 x 7 views, rendered once for the binary.
const std::vector<ViewObservation>& GoodViews() {
  static const std::vector<ViewObservation> views = [] {
    const CharucoBoard board = MakeBoard(9, 7);
    std::vector<ViewObservation> out;
    std::uint64_t seed = 11;
    for (const Rigid3d& pose : Poses(board, 10, 5)) {
      out.push_back(Observe(Render(board, pose, seed), board, "view" + std::to_string(seed)));
      ++seed;
    }
    return out;
  }();
  return views;
}

IntrinsicsOptions Quiet() {
  IntrinsicsOptions options;
  options.progress = false;
  return options;
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("camrig_diagnosis_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  // CAMRIG_TEST_KEEP=1 keeps the directory (the report's pictures) for a look.
  void TearDown() override {
    if (std::getenv("CAMRIG_TEST_KEEP") == nullptr) std::filesystem::remove_all(dir_);
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::filesystem::path dir_;
};

TEST(BoardCheck, ConfiguredLayoutMatchesTheRenderedBoard) {
  std::vector<MarkerSightings> sightings;
  for (const auto& view : GoodViews()) sightings.push_back(view.markers);
  const BoardCheck check = CheckBoardLayout(MakeBoard(9, 7), sightings);
  EXPECT_FALSE(check.mismatch) << check.message;
  EXPECT_EQ(check.views_judged, 10);
  ASSERT_TRUE(check.best && check.configured);
  EXPECT_EQ(check.best->squares_x, 9);
  std::printf("correct layout: fit error %.4f marker sides; best wrong-or-right %.4f\n",
              check.configured->error_markers, check.best->error_markers);
  EXPECT_LT(check.configured->error_markers, 0.05);
}

TEST(BoardCheck, WrongAndSwappedBoardSizeIsNamedBeforeAnySolve) {
  // The print is 7 x 5; board.yaml says 9 x 7, or 5 x 7 (x and y swapped).
  const CharucoBoard printed = MakeBoard(7, 5);
  std::vector<MarkerSightings> sightings;
  std::uint64_t seed = 40;
  for (const Rigid3d& pose : Poses(printed, 3, 17)) {
    MarkerSightings markers;
    (void)DetectCharuco(Render(printed, pose, seed++), printed, {}, &markers);
    sightings.push_back(markers);
  }
  for (const auto& [x, y] : {std::pair{9, 7}, std::pair{5, 7}}) {
    const BoardCheck check = CheckBoardLayout(MakeBoard(x, y), sightings);
    EXPECT_TRUE(check.mismatch) << x << "x" << y;
    EXPECT_NE(check.message.find("squares_x 7, squares_y >= 5"), std::string::npos) << check.message;
    std::printf("%dx%d configured: %s\n", x, y, check.message.c_str());
  }
  EXPECT_FALSE(CheckBoardLayout(printed, sightings).mismatch);
}

TEST_F(TempDir, CliNamesTheBoardSizeAndTheDictionaryAndKeepsCeresQuiet) {
  const CharucoBoard printed = MakeBoard(7, 5);
  std::uint64_t seed = 60;
  std::filesystem::create_directories(Path("img"));
  for (const Rigid3d& pose : Poses(printed, 3, 23)) {
    ASSERT_TRUE(cv::imwrite(Path("img/" + std::to_string(seed) + ".png"), Render(printed, pose, seed)));
    ++seed;
  }
  auto run = [&](const CharucoBoardSpec& spec, std::string* err) {
    EXPECT_TRUE(WriteBoardYaml(Path("board.yaml"), spec).ok());
    CLI::App app{"test"};
    int exit_code = 0;
    AddIntrinsicsCommand(app, exit_code);
    const std::vector<std::string> args{"camrig-calib", "intrinsics",     "--board",  Path("board.yaml"),
                                        "--out",        Path("cam.yaml"), Path("img")};
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    ::testing::internal::CaptureStderr();
    app.parse(static_cast<int>(argv.size()), const_cast<char**>(argv.data()));
    *err = ::testing::internal::GetCapturedStderr();
    return exit_code;
  };
  CharucoBoardSpec wrong = printed.spec();
  wrong.squares_x = 9;
  wrong.squares_y = 7;
  std::string err;
  EXPECT_EQ(run(wrong, &err), 2);
  EXPECT_NE(err.find("squares_x 7"), std::string::npos) << err;
  EXPECT_NE(err.find("board.yaml"), std::string::npos) << err;
  EXPECT_EQ(err.find("Jacobian"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(Path("cam.yaml")));

  CharucoBoardSpec wrong_dictionary = printed.spec();
  wrong_dictionary.dictionary = "DICT_4X4_50";
  EXPECT_EQ(run(wrong_dictionary, &err), 2);
  EXPECT_NE(err.find("DICT_5X5_50 finds"), std::string::npos) << err;
}

TEST(BoardCheck, PoseNamesTheBoardSize) {
  const CharucoBoard printed = MakeBoard(7, 5);
  const cv::Mat image = Render(printed, Poses(printed, 1, 31)[0], 3);
  auto pose = EstimateWindowPoseFromImage(image, MakeBoard(9, 7), SmallCamera(), {});
  ASSERT_FALSE(pose.ok());
  EXPECT_NE(pose.error().message().find("squares_x 7"), std::string::npos) << pose.error().message();
}

TEST(PosePicture, WorldAxesAreDrawnAndAnUpsideDownBoardIsNoticed) {
  const CharucoBoard board = MakeBoard(9, 7);
  const Rigid3d upright = Poses(board, 1, 77)[0];
  Rigid3d flipped = upright;  // the camera rolled by 180°: the board appears upside down
  flipped.rotation = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix() * upright.rotation;
  flipped.translation =
      Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix() * upright.translation;
  for (const auto& [truth, upside_down] : {std::pair{upright, false}, std::pair{flipped, true}}) {
    const cv::Mat photo = Render(board, truth, 5);
    auto pose = EstimateWindowPoseFromImage(photo, board, SmallCamera(), {});
    ASSERT_TRUE(pose.ok()) << pose.error().message();
    EXPECT_EQ(BoardLooksUpsideDown(SmallCamera(), pose->cam_from_world, board), upside_down);
    const cv::Mat picture = PosePicture(photo, SmallCamera(), pose->cam_from_world, board);
    ASSERT_EQ(picture.size(), photo.size());
    // The x axis is drawn red from the origin: the pixel a third of the way along it is red.
    const auto at = [&](double x, double y) {
      const auto p = ProjectToPixel(SmallCamera(), truth * Eigen::Vector3d(x, y, 0));
      return picture.at<cv::Vec3b>(static_cast<int>(std::lround(p->y())),
                                   static_cast<int>(std::lround(p->x())));
    };
    const cv::Vec3b on_x = at(board.height_mm() / 6, 0);
    EXPECT_GT(on_x[2], 180) << on_x;
    EXPECT_LT(on_x[1], 100) << on_x;
    const cv::Vec3b on_y = at(0, board.height_mm() / 6);
    EXPECT_GT(on_y[1], 120) << on_y;
    EXPECT_LT(on_y[2], 100) << on_y;
  }
}

// A board that was not flat in one photo: its corners pushed radially by up to 3 px (3 sin(π ρ) px, ρ the
// distance from the corners' centroid over its maximum).
ViewObservation Warped(ViewObservation view) {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& p : view.detection.corners_px) centroid += p;
  centroid /= static_cast<double>(view.detection.corners_px.size());
  double reach = 0;
  for (const auto& p : view.detection.corners_px) reach = std::max(reach, (p - centroid).norm());
  for (auto& p : view.detection.corners_px) {
    const Eigen::Vector2d d = p - centroid;
    if (d.norm() > 0) p += 3.0 * std::sin(M_PI * d.norm() / reach) * d.normalized();
  }
  view.source += "-warped";
  view.sha256 += "-warped";
  return view;
}

TEST_F(TempDir, WarpedViewIsFlaggedDrawnAmongTheWorstAndDroppingItRestoresFx) {
  const CharucoBoard board = MakeBoard(9, 7);
  const CameraIntrinsics truth = SmallCamera();
  // Control: the good views flag nothing.
  auto clean = CalibrateIntrinsics(GoodViews(), board, Quiet());
  ASSERT_TRUE(clean.ok()) << clean.error().message();
  EXPECT_TRUE(clean->bad_views.empty());
  const double clean_sd = clean->calibration.stddev.at("fx");
  std::printf("clean: fx %.3f (truth %.3f, err %.3f = %.2f sd), RMS %.4f px\n",
              clean->calibration.intrinsics.fx, truth.fx, clean->calibration.intrinsics.fx - truth.fx,
              (clean->calibration.intrinsics.fx - truth.fx) / clean_sd, clean->calibration.rms_px);

  std::vector<ViewObservation> views = GoodViews();
  views[4] = Warped(views[4]);
  auto flagged = CalibrateIntrinsics(views, board, Quiet());
  ASSERT_TRUE(flagged.ok()) << flagged.error().message();
  ASSERT_EQ(flagged->bad_views, std::vector<int>{4});
  const double kept_error = flagged->calibration.intrinsics.fx - truth.fx;
  const double kept_sd = flagged->calibration.stddev.at("fx");
  std::printf("warped view kept: fx err %.3f = %.2f sd, view z %.1f, RMS %.3f vs median %.3f px\n",
              kept_error, kept_error / kept_sd, flagged->views[4].robust_z, flagged->views[4].rms_all_px,
              flagged->median_view_rms_px);
  bool warned = false;
  for (const auto& w : flagged->warnings)
    warned = warned || w.find("-warped is an outlier") != std::string::npos;
  EXPECT_TRUE(warned);
  // The report's pictures: the warped view is the worst one drawn, and every figure has its size.
  ASSERT_TRUE(WriteIntrinsicsReport(Path("report"), *flagged).ok());
  EXPECT_EQ(WorstViewIndices(*flagged),
            (std::vector<int>{4, WorstViewIndices(*flagged)[1], WorstViewIndices(*flagged)[2]}));
  const cv::Mat worst = cv::imread(Path("report/worst_views.png"));
  EXPECT_EQ(worst.cols, 3 * (480 + 20) + 20);
  EXPECT_EQ(worst.rows, 360 + 110);
  // The first panel holds the warped view's exaggerated residuals: many red pixels, more than the third.
  const auto red_pixels = [&](int panel) {
    int n = 0;
    const cv::Rect area(20 + panel * 500, 60, 480, 360);
    for (int y = area.y; y < area.br().y; ++y) {
      for (int x = area.x; x < area.br().x; ++x) {
        const cv::Vec3b p = worst.at<cv::Vec3b>(y, x);
        n += (p[2] > 180 && p[1] < 90 && p[0] < 90) ? 1 : 0;
      }
    }
    return n;
  };
  EXPECT_GT(red_pixels(0), 2 * red_pixels(2));
  for (const char* name : {"views.png", "residual_field.png", "coverage.png", "residuals.png"}) {
    const cv::Mat figure = cv::imread(Path(std::string("report/") + name));
    EXPECT_GT(figure.cols, 400) << name;
    EXPECT_GT(figure.rows, 300) << name;
  }
  std::ifstream html_file(Path("report/report.html"));
  std::stringstream html;
  html << html_file.rdbuf();
  for (const char* name : {"views.png", "worst_views.png", "residual_field.png", "coverage.png"}) {
    EXPECT_NE(html.str().find(std::string("src=\"") + name), std::string::npos) << name;
  }

  IntrinsicsOptions drop = Quiet();
  drop.drop_bad_views = true;
  auto dropped = CalibrateIntrinsics(views, board, drop);
  ASSERT_TRUE(dropped.ok()) << dropped.error().message();
  EXPECT_EQ(dropped->dropped_views, std::vector<int>{4});
  EXPECT_FALSE(dropped->views[4].used);
  EXPECT_EQ(dropped->calibration.views_used, 9);
  const double error = dropped->calibration.intrinsics.fx - truth.fx;
  const double sd = dropped->calibration.stddev.at("fx");
  std::printf("warped view dropped: fx err %.3f = %.2f sd (sd %.3f)\n", error, error / sd, sd);
  // Kept, the warped view moves fx by several of the clean calibration's σ (its own σ grows with the residual
  // variance, so it hides the damage); dropped, fx is back within its σ.
  EXPECT_GT(std::abs(kept_error), 3 * clean_sd);
  EXPECT_LT(std::abs(error), sd);
}

TEST_F(TempDir, DuplicateImageIsRefusedAndMajoritySizeWins) {
  const CharucoBoard board = MakeBoard(9, 7);
  const auto poses = Poses(board, 3, 5);
  std::vector<std::string> paths;
  for (int i = 0; i < 3; ++i) {
    paths.push_back(Path("v" + std::to_string(i) + ".png"));
    ASSERT_TRUE(cv::imwrite(paths.back(), Render(board, poses[static_cast<std::size_t>(i)], 70 + i)));
  }
  std::filesystem::copy_file(paths[1], Path("copy.png"));
  paths.push_back(Path("copy.png"));
  cv::Mat small;
  cv::resize(cv::imread(paths[0], cv::IMREAD_GRAYSCALE), small, cv::Size(400, 300));
  ASSERT_TRUE(cv::imwrite(Path("small.png"), small));
  paths.push_back(Path("small.png"));
  const auto observations = DetectViews(paths, board, Quiet());
  const ScreenedViews screened = ScreenViews(observations, board, Quiet());
  EXPECT_EQ(screened.width, 480);
  ASSERT_EQ(screened.views.size(), 5u);
  EXPECT_TRUE(screened.views[1].used);
  EXPECT_FALSE(screened.views[3].used);
  EXPECT_NE(screened.views[3].skip_reason.find("exact duplicate of " + paths[1]), std::string::npos)
      << screened.views[3].skip_reason;
  EXPECT_NE(screened.views[4].skip_reason.find("differs from the majority size 480x360"), std::string::npos)
      << screened.views[4].skip_reason;
  // Three views are enough (with the few-views warning).
  auto result = CalibrateIntrinsics(observations, board, Quiet());
  ASSERT_TRUE(result.ok()) << result.error().message();
  EXPECT_EQ(result->calibration.views_used, 3);
  bool few = false, duplicate = false;
  for (const auto& w : result->warnings) {
    few = few || w.find("fewer than 5") != std::string::npos;
    duplicate = duplicate || w.find("duplicate") != std::string::npos;
  }
  EXPECT_TRUE(few);
  EXPECT_TRUE(duplicate);
  std::printf("3 views: fx %.2f +- %.2f (truth %.2f)\n", result->calibration.intrinsics.fx,
              result->calibration.stddev.at("fx"), SmallCamera().fx);
  EXPECT_LT(std::abs(result->calibration.intrinsics.fx - SmallCamera().fx),
            4 * result->calibration.stddev.at("fx"));
}

// The uncertainty map (calib/uncertainty.h): the ten rendered views' covariance, a pose photo, the map drawn.
// Far from the board and the calibration's corners the mapped position is less certain than at the centre.
TEST_F(TempDir, UncertaintyMapGrowsTowardsTheImageCorners) {
  const CharucoBoard board = MakeBoard(9, 7);
  auto result = CalibrateIntrinsics(GoodViews(), board, Quiet());
  ASSERT_TRUE(result.ok()) << result.error().message();
  ASSERT_TRUE(result->calibration.covariance.has_value());
  PoseOptions options;
  options.intrinsics_covariance = result->calibration.covariance;
  const cv::Mat photo = Render(board, LookAtPlane({70, 50, 230}, {67, 52, 0}), 41);
  auto pose = EstimateWindowPoseFromImage(photo, board, result->calibration.intrinsics, options);
  ASSERT_TRUE(pose.ok()) << pose.error().message();
  ASSERT_TRUE(pose->mapping_covariance.has_value());
  const CameraIntrinsics& camera = result->calibration.intrinsics;
  const UncertaintyGrid grid =
      ComputeUncertaintyGrid(camera, pose->cam_from_world, std::nullopt, *pose->mapping_covariance, 24);
  ASSERT_EQ(grid.sigma_mm.size(), static_cast<std::size_t>(grid.cols * grid.rows));
  const double centre = grid.sigma_mm[static_cast<std::size_t>((grid.rows / 2) * grid.cols + grid.cols / 2)];
  const double corner = grid.sigma_mm.front();
  std::printf("mapped-position sigma: image centre %.4f mm, top-left corner %.4f mm\n", centre, corner);
  EXPECT_GT(centre, 0);
  EXPECT_LT(centre, 0.05);
  EXPECT_GT(corner, centre);
  const cv::Mat map = UncertaintyMap(grid, camera);
  EXPECT_GT(map.cols, camera.width);  // the image frame at full size, plus axes and the colour bar
  EXPECT_GT(map.rows, camera.height);
  ASSERT_TRUE(cv::imwrite(Path("uncertainty.png"), map));
}

TEST(ViewDiagnosis, FrontalViewsGetTheMissingTiltWarning) {
  const CharucoBoard board = MakeBoard(9, 7);
  std::vector<ViewObservation> views;
  std::uint64_t seed = 90;
  for (const Rigid3d& pose : Poses(board, 5, 41, /*frontal_only=*/true)) {
    views.push_back(Observe(Render(board, pose, seed), board, "frontal" + std::to_string(seed)));
    ++seed;
  }
  auto result = CalibrateIntrinsics(views, board, Quiet());
  ASSERT_TRUE(result.ok()) << result.error().message();
  bool tilt = false;
  for (const auto& w : result->warnings) tilt = tilt || w.find("missing tilt") != std::string::npos;
  EXPECT_TRUE(tilt);
  // The varied views do not get it.
  auto varied = CalibrateIntrinsics(GoodViews(), board, Quiet());
  ASSERT_TRUE(varied.ok());
  for (const auto& w : varied->warnings) EXPECT_EQ(w.find("missing tilt"), std::string::npos) << w;
}

}  // namespace
}  // namespace camrig::calib
