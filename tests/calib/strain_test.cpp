// Strain on merge's grid against fields whose strain is known analytically: the soil moves by a known
// displacement field, two cameras (real lens distortion) see it as DIC would (pixel positions and pixel
// displacements of points on the window), `transform` maps them to mm and `merge` puts them on the grid.
// Truth is the field's analytic gradient, never the code's own formula.
#include "calib/strain.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <utility>

#include "calib/cli.h"
#include "calib/field_io.h"
#include "calib/merge.h"
#include "calib/report_figures.h"
#include "calib/transform.h"
#include "common/atomic_file.h"
#include "common/cli.h"
#include "geometry/camera_model.h"
#include "render/displacement_field.h"

namespace camrig::calib {
namespace {

CameraIntrinsics PiCamera() {
  CameraIntrinsics c;
  c.width = 1640;
  c.height = 1232;
  c.fx = 1357.1;
  c.fy = 1356.4;
  c.cx = 823.3;
  c.cy = 613.7;
  c.distortion = {0.18, -0.45, 0.0012, -0.0008, 0.30};
  return c;
}

// A displacement field (mm) and its analytic gradient J = d(u)/d(x).
struct Field {
  std::function<Eigen::Vector2d(const Eigen::Vector2d&)> u;
  std::function<Eigen::Matrix2d(const Eigen::Vector2d&)> gradient;
};

Field Homogeneous() {
  Eigen::Matrix2d j;
  j << 0.005, 0.003, 0.005, -0.010;  // exx 0.5 %, eyy -1 %, gxy 0.8 %
  const Eigen::Vector2d t(0.7, -0.4);
  return {[=](const Eigen::Vector2d& x) { return Eigen::Vector2d(t + j * x); },
          [=](const Eigen::Vector2d&) { return j; }};
}

// A smooth non-uniform field: cells of a 150 mm wavelength, strains up to ~1.3 %.
Field Waves() {
  constexpr double kA = 0.3, kB = 0.2, kK = 2 * M_PI / 150;
  return {[](const Eigen::Vector2d& x) {
            return Eigen::Vector2d(kA * std::sin(kK * x.x()) * std::cos(kK * x.y()),
                                   kB * std::cos(kK * x.x()) * std::sin(kK * x.y()));
          },
          [](const Eigen::Vector2d& x) {
            const double sx = std::sin(kK * x.x()), cx = std::cos(kK * x.x());
            const double sy = std::sin(kK * x.y()), cy = std::cos(kK * x.y());
            Eigen::Matrix2d j;
            j << kA * kK * cx * cy, -kA * kK * sx * sy, -kB * kK * sx * sy, kB * kK * cx * cy;
            return j;
          }};
}

// One camera's DIC-like samples every `step` px (minus a hole, in mm on the window, if given), mapped to the
// world with the camera's calibration as `transform` does.
std::vector<WorldSample> SeeField(const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                                  const Field& field, double step,
                                  std::function<bool(const Eigen::Vector2d&)> in_hole = nullptr) {
  PixelField pixels;
  pixels.has_displacement = true;
  for (double u = 40; u < camera.width - 40; u += step) {
    for (double v = 40; v < camera.height - 40; v += step) {
      const auto start = PixelToWorldPlane(camera, cam_from_world, {u, v});
      if (!start || (in_hole && in_hole(*start))) continue;
      const Eigen::Vector2d moved = *start + field.u(*start);
      const auto end = ProjectToPixel(camera, cam_from_world * Eigen::Vector3d(moved.x(), moved.y(), 0));
      if (!end) continue;
      PixelPoint point;
      point.source_line = static_cast<int>(pixels.points.size()) + 2;
      point.pixel = {u, v};
      point.displacement_px = *end - Eigen::Vector2d(u, v);
      pixels.points.push_back(point);
    }
  }
  const TransformResult result = TransformField(pixels, PixelToPlaneMapper::Ray(camera, cam_from_world));
  std::vector<WorldSample> samples;
  for (std::size_t i = 0; i < result.mapped.size(); ++i) {
    if (!result.mapped[i]) continue;
    samples.push_back(
        {pixels.points[i].source_line, result.mapped[i]->position_mm, *result.mapped[i]->displacement_mm});
  }
  return samples;
}

MergeResult MergeTwoCameras(const Field& field, double grid_mm, double step,
                            std::function<bool(const Eigen::Vector2d&)> in_hole = nullptr) {
  const CameraIntrinsics camera = PiCamera();
  const Rigid3d left = LookAtPlane({110, 100, 300}, {130, 100, 0});
  const Rigid3d right = LookAtPlane({290, 100, 300}, {270, 100, 0});
  auto merged = MergeFields(
      {SeeField(camera, left, field, step, in_hole), SeeField(camera, right, field, step, in_hole)}, grid_mm);
  EXPECT_TRUE(merged.ok()) << merged.error().message();
  return merged.ok() ? *merged : MergeResult{};
}

struct StrainError {
  // Largest |strain component - truth| over: interior cells whose 8 neighbours are interior too ("deep"),
  // the other interior cells (next to the edge ring), edge cells; and the peak |strain| of the truth.
  double deep = 0, interior = 0, edge = 0, peak = 0;
};

StrainError CompareWithTruth(const StrainField& strain, const Field& field) {
  std::map<std::pair<long, long>, StrainFlag> flags;
  for (const StrainCell& cell : strain.cells) flags[{cell.ix, cell.iy}] = cell.flag;
  const auto deep = [&](const StrainCell& cell) {
    for (long dy = -1; dy <= 1; ++dy) {
      for (long dx = -1; dx <= 1; ++dx) {
        const auto found = flags.find({cell.ix + dx, cell.iy + dy});
        if (found == flags.end() || found->second != StrainFlag::kInterior) return false;
      }
    }
    return true;
  };
  StrainError error;
  for (const StrainCell& cell : strain.cells) {
    if (cell.flag == StrainFlag::kUndetermined) continue;
    const Eigen::Matrix2d j = field.gradient(cell.at_mm);  // where the fit applies (calib/strain.h)
    const double truth[] = {j(0, 0), j(1, 1), j(0, 1) + j(1, 0),
                            std::hypot(j(0, 0) - j(1, 1), j(0, 1) + j(1, 0)), j(0, 0) + j(1, 1)};
    const double got[] = {cell.exx, cell.eyy, cell.gxy, cell.gmax, cell.evol};
    double& worst = cell.flag == StrainFlag::kEdge ? error.edge : deep(cell) ? error.deep : error.interior;
    for (int k = 0; k < 5; ++k) {
      worst = std::max(worst, std::abs(got[k] - truth[k]));
      error.peak = std::max(error.peak, std::abs(truth[k]));
    }
  }
  return error;
}

TEST(Strain, HomogeneousFieldIsExactEverywhereDetermined) {
  const Field field = Homogeneous();
  const auto strain = ComputeStrain(MergeTwoCameras(field, 4.0, 8));
  ASSERT_TRUE(strain.ok()) << strain.error().message();
  const StrainError error = CompareWithTruth(*strain, field);
  std::printf(
      "homogeneous: %d interior, %d edge, %d undetermined cells; worst error %.3g (interior), %.3g "
      "(edge) of peak %.3g\n",
      strain->interior, strain->edge, strain->undetermined, std::max(error.deep, error.interior), error.edge,
      error.peak);
  EXPECT_GT(strain->interior, 1000);
  EXPECT_GT(strain->edge, 50);
  // A linear field is fitted exactly, one-sided or not: only the mapping's round-off is left.
  EXPECT_LT(std::max(error.deep, error.interior), 1e-7);
  EXPECT_LT(error.edge, 1e-7);
}

TEST(Strain, SmoothFieldConvergesAtSecondOrder) {
  const Field field = Waves();
  StrainError errors[3];
  const double grids[3] = {8.0, 4.0, 2.0};
  for (int g = 0; g < 3; ++g) {
    const auto strain = ComputeStrain(MergeTwoCameras(field, grids[g], 4));
    ASSERT_TRUE(strain.ok()) << strain.error().message();
    errors[g] = CompareWithTruth(*strain, field);
    const double peak = errors[g].peak;
    std::printf(
        "waves, %.0f mm grid: worst error, %% of the peak strain %.4f: deep interior %.2f, next to the "
        "edge ring %.2f, edge %.2f\n",
        grids[g], peak, 100 * errors[g].deep / peak, 100 * errors[g].interior / peak,
        100 * errors[g].edge / peak);
    if (const char* keep = std::getenv("CAMRIG_STRAIN_PICTURE"); keep != nullptr && g == 1) {
      cv::imwrite(keep, StrainMap(*strain, StrainComponent::kGmax));
    }
  }
  // Away from the field's edges the 3x3 fit of a wave of wavenumber k over +-G errs by about (kG)^2/6 of the
  // strain along the difference and (kG)^2/3 across it (the average over three rows), plus (kG)^2/12 from
  // averaging the displacement over a cell: ~7.5 % of the peak at G = 8 mm and ~1.9 % at 4 mm with
  // k = 2 pi / 150 mm; halving G quarters it.
  EXPECT_LT(errors[0].deep, 0.10 * errors[0].peak);
  EXPECT_LT(errors[1].deep, 0.03 * errors[1].peak);
  EXPECT_GT(errors[0].deep / errors[1].deep, 2.5);
  // At G = 2 mm a cell holds only ~2 x 2 DIC points (0.9 mm apart here): their uneven placement leaves an
  // error floor of about 1 % of the peak (measured 1.2 %), no longer second order.
  EXPECT_LT(errors[2].deep, 0.02 * errors[2].peak);
  // Next to the edge ring the block holds partly covered cells (centroids up to G / 2 off their centres):
  // less symmetric, still within a few % of the peak.
  for (int g = 0; g < 3; ++g) EXPECT_LT(errors[g].interior, 0.12 * errors[g].peak) << grids[g] << " mm";
}

// The renderer's shear band (render/displacement_field.h): slip s across a band of width w. Inside the band
// the field is linear with J = (s / w) d n^T, so gmax = s / w and evol = 0 exactly; outside it is a rigid
// translation. Cells whose 3 x 3 block lies wholly on one side are exact; the ones straddling a band edge
// blend the two and stay between.
TEST(Strain, RenderersShearBand) {
  ShearBand band;
  band.point_mm = {200, 100};
  band.angle_deg = 30;
  band.width_mm = 20;
  band.slip_mm = 0.5;
  const DisplacementField motion =
      DisplacementField::Translation(Eigen::Vector2d::Zero(), {0.3, -0.2}).WithShearBand(band);
  const Field field{[&](const Eigen::Vector2d& x) { return motion.DisplacementAt(x, 0); }, nullptr};
  const double grid = 2.0;
  const auto strain = ComputeStrain(MergeTwoCameras(field, grid, 4));
  ASSERT_TRUE(strain.ok()) << strain.error().message();
  const double angle = band.angle_deg * M_PI / 180;
  const Eigen::Vector2d normal(-std::sin(angle), std::cos(angle));
  const double expected = band.slip_mm / band.width_mm;  // 2.5 %
  // The block's samples reach 1.5 G from the cell centre along x and y: up to 2.2 G along the normal.
  const double margin = 2.5 * grid;
  double worst_inside = 0, worst_outside = 0, worst_evol = 0, largest = 0;
  int inside = 0, outside = 0;
  for (const StrainCell& cell : strain->cells) {
    if (cell.flag != StrainFlag::kInterior) continue;
    const double n = std::abs(normal.dot(cell.centre_mm - band.point_mm));
    largest = std::max(largest, cell.gmax);
    if (n < band.width_mm / 2 - margin) {
      ++inside;
      worst_inside = std::max(worst_inside, std::abs(cell.gmax - expected));
      worst_evol = std::max(worst_evol, std::abs(cell.evol));
    } else if (n > band.width_mm / 2 + margin) {
      ++outside;
      worst_outside = std::max(worst_outside, cell.gmax);
    }
  }
  std::printf(
      "shear band s/w = %.4f: %d cells inside, gmax error %.3g, |evol| %.3g; %d outside, gmax %.3g; "
      "largest gmax %.5f\n",
      expected, inside, worst_inside, worst_evol, outside, worst_outside, largest);
  EXPECT_GT(inside, 200);
  EXPECT_GT(outside, 1000);
  EXPECT_LT(worst_inside, 1e-7);
  EXPECT_LT(worst_evol, 1e-7);
  EXPECT_LT(worst_outside, 1e-7);
  // The blend at the band's edges does not overshoot (a 1-D least-squares slope of a clipped ramp cannot;
  // in 2-D the uneven centroids allow a little).
  EXPECT_LT(largest, expected * 1.02);
}

// A hand-made grid: a 7 x 5 block with a hole, an isolated cell, a one-cell strip and an L of three cells,
// all on one linear field.
TEST(Strain, EdgesHolesAndLinesAreFlagged) {
  const Field field = Homogeneous();
  MergeResult merged;
  merged.grid_mm = 2.0;
  const auto add = [&](long ix, long iy) {
    MergedCell cell;
    cell.ix = ix;
    cell.iy = iy;
    cell.centre_mm = {(ix + 0.5) * 2.0, (iy + 0.5) * 2.0};
    cell.centroid_mm = cell.centre_mm + Eigen::Vector2d(0.1 * (ix % 3), -0.07 * (iy % 2));
    cell.displacement_mm = field.u(cell.centroid_mm);
    cell.n_cameras = cell.n_samples = 1;
    merged.cells.push_back(cell);
  };
  for (long iy = 0; iy < 5; ++iy) {
    for (long ix = 0; ix < 7; ++ix) {
      if (ix != 3 || iy != 2) add(ix, iy);  // the hole at (3, 2)
    }
  }
  add(20, 20);                                   // isolated
  for (long ix = 30; ix < 35; ++ix) add(ix, 0);  // a strip one cell high
  add(40, 0);                                    // an L
  add(41, 0);
  add(40, 1);
  const auto strain = ComputeStrain(merged);
  ASSERT_TRUE(strain.ok());
  const auto find = [&](long ix, long iy) -> const StrainCell& {
    for (const StrainCell& c : strain->cells) {
      if (c.ix == ix && c.iy == iy) return c;
    }
    ADD_FAILURE() << "no cell " << ix << "," << iy;
    return strain->cells.front();
  };
  // Interior of the block: (1..5) x (1..3) minus the hole and its 8 neighbours.
  EXPECT_EQ(find(1, 1).flag, StrainFlag::kInterior);
  EXPECT_EQ(find(5, 3).flag, StrainFlag::kInterior);
  EXPECT_EQ(find(2, 2).flag, StrainFlag::kEdge);  // next to the hole
  EXPECT_EQ(find(4, 3).flag, StrainFlag::kEdge);
  EXPECT_EQ(find(0, 0).flag, StrainFlag::kEdge);  // block corner: 4 cells
  EXPECT_EQ(find(0, 0).cells_used, 4);
  EXPECT_EQ(find(3, 0).flag, StrainFlag::kEdge);
  EXPECT_EQ(find(20, 20).flag, StrainFlag::kUndetermined);
  EXPECT_TRUE(std::isnan(find(20, 20).exx));
  EXPECT_EQ(find(32, 0).flag, StrainFlag::kUndetermined);
  EXPECT_EQ(find(40, 0).flag, StrainFlag::kEdge);
  // 15 inner cells minus the hole's 8 neighbours = 6 interior; the block's other 28 edge, plus the L's 3.
  EXPECT_EQ(strain->interior, 6);
  EXPECT_EQ(strain->edge, 28 + 3);
  EXPECT_EQ(strain->undetermined, 1 + 5);
  const StrainError error = CompareWithTruth(*strain, field);
  EXPECT_LT(std::max(error.deep, error.interior), 1e-12);
  EXPECT_LT(error.edge, 1e-12);
  EXPECT_FALSE(ComputeStrain(MergeResult{}).ok());  // no grid size
}

class StrainCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("camrig_strain_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  int Run(const std::string& command_line) {
    CLI::App app("camrig-calib");
    int exit_code = 0;
    AddMergeCommand(app, exit_code);
    app.require_subcommand(1);
    try {
      app.parse(command_line, /*program_name_included=*/false);
    } catch (const CLI::ParseError&) {
      return 2;
    }
    return exit_code;
  }
  std::filesystem::path dir_;
};

TEST_F(StrainCli, MergeWritesStrainCsvMatAndPicture) {
  // A world CSV as `transform` writes it: a 40 x 30 mm patch sampled every 0.5 mm, one linear field.
  const Field field = Homogeneous();
  std::ofstream csv(Path("world.csv"));
  csv << "u_px,v_px,x_mm,y_mm,dx_mm,dy_mm\n";
  for (double x = 0.25; x < 40; x += 0.5) {
    for (double y = 0.25; y < 30; y += 0.5) {
      const Eigen::Vector2d d = field.u({x, y});
      char line[200];
      std::snprintf(line, sizeof(line), "0,0,%.17g,%.17g,%.17g,%.17g\n", x, y, d.x(), d.y());
      csv << line;
    }
  }
  csv.close();
  ASSERT_EQ(Run("merge --grid-mm 2 --out " + Path("merged.csv") + " --strain " + Path("strain.csv") +
                " --strain-picture " + Path("strain.png") + " --strain-component EXX " + Path("world.csv")),
            0);
  const auto text = ReadFileToString(Path("strain.csv"));
  ASSERT_TRUE(text.ok());
  ASSERT_EQ(text->substr(0, text->find('\n')),
            "ix,iy,x_mm,y_mm,xc_mm,yc_mm,exx,eyy,gxy,gmax,evol,rotation_rad,cells_used,flag");
  // Row for cell (0, 0): corner, 4 cells, flag 1, exx 0.005.
  const std::string row =
      text->substr(text->find('\n') + 1, text->find('\n', text->find('\n') + 1) - text->find('\n') - 1);
  const auto values = SplitCsvLine(row);
  ASSERT_TRUE(values.ok());
  ASSERT_EQ(values->size(), 14u);
  EXPECT_EQ((*values)[0], "0");
  EXPECT_EQ((*values)[1], "0");
  EXPECT_NEAR(std::stod((*values)[4]), 2.0, 1e-12);  // the block of 4 cells: its centroid at (2, 2)
  EXPECT_NEAR(std::stod((*values)[5]), 2.0, 1e-12);
  EXPECT_NEAR(std::stod((*values)[6]), 0.005, 1e-12);
  EXPECT_NEAR(std::stod((*values)[7]), -0.010, 1e-12);
  EXPECT_NEAR(std::stod((*values)[8]), 0.008, 1e-12);
  EXPECT_EQ((*values)[12], "4");
  EXPECT_EQ((*values)[13], "1");
  // 20 x 15 cells.
  EXPECT_EQ(std::count(text->begin(), text->end(), '\n'), 1 + 20 * 15);
  const cv::Mat picture = cv::imread(Path("strain.png"));
  ASSERT_FALSE(picture.empty());
  EXPECT_GE(picture.cols, 760);
  EXPECT_GE(picture.rows, 400);
  // A uniform positive exx: the cells are the red end of the scale (B low, R high) in the plot's middle.
  const cv::Vec3b middle = picture.at<cv::Vec3b>(50 + 280 / 2 + 140, 70 + 430);
  EXPECT_GT(middle[2], 200);
  EXPECT_LT(middle[0], 100);

  EXPECT_EQ(Run("merge --grid-mm 2 --out " + Path("m2.csv") + " --strain-picture " + Path("s.png") +
                " --strain-component shear " + Path("world.csv")),
            2);  // unknown component, named in the message
  if (GeoPivSupported()) {
    ASSERT_EQ(Run("merge --grid-mm 2 --out " + Path("merged.csv") + " --strain " + Path("strain.mat") + " " +
                  Path("world.csv")),
              0);
    const auto mat = ReadFileToString(Path("strain.mat"));
    ASSERT_TRUE(mat.ok());
    EXPECT_EQ(mat->substr(0, 10), "MATLAB 5.0");
  }
}

}  // namespace
}  // namespace camrig::calib
