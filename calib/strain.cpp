#include "calib/strain.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <utility>

#include "calib/field_io.h"
#include "common/atomic_file.h"

namespace camrig::calib {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// A block whose centroids spread less than this (times the grid) across their narrowest direction is a line:
// an L of three cells spreads 0.33 G, a straight strip 0.
constexpr double kMinSpreadInGrid = 0.25;

std::string Number(double value) {
  if (!std::isfinite(value)) return "nan";
  char buffer[64];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return ec == std::errc() ? std::string(buffer, ptr) : std::string("nan");
}

void SetStrains(StrainCell& cell) {
  const Eigen::Matrix2d& j = cell.gradient;
  cell.exx = j(0, 0);
  cell.eyy = j(1, 1);
  cell.gxy = j(0, 1) + j(1, 0);
  cell.gmax = std::hypot(cell.exx - cell.eyy, cell.gxy);
  cell.evol = cell.exx + cell.eyy;
  cell.rotation_rad = 0.5 * (j(1, 0) - j(0, 1));
}

// The least-squares gradient over `block` (cells of the 3 x 3 neighbourhood), or nullopt when their
// centroids do not span the plane.
std::optional<Eigen::Matrix2d> FitGradient(const std::vector<const MergedCell*>& block, double grid_mm) {
  if (block.size() < 3) return std::nullopt;
  Eigen::Vector2d mean_p = Eigen::Vector2d::Zero(), mean_d = Eigen::Vector2d::Zero();
  for (const MergedCell* c : block) {
    mean_p += c->centroid_mm;
    mean_d += c->displacement_mm;
  }
  const double n = static_cast<double>(block.size());
  mean_p /= n;
  mean_d /= n;
  Eigen::Matrix2d spread = Eigen::Matrix2d::Zero(), cross = Eigen::Matrix2d::Zero();
  for (const MergedCell* c : block) {
    const Eigen::Vector2d dp = c->centroid_mm - mean_p;
    spread += dp * dp.transpose();
    cross += (c->displacement_mm - mean_d) * dp.transpose();
  }
  const double narrowest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(spread / n).eigenvalues()(0);
  const double min_spread = kMinSpreadInGrid * grid_mm;
  if (!(narrowest >= min_spread * min_spread)) return std::nullopt;
  return Eigen::Matrix2d(cross * spread.inverse());
}

}  // namespace

Expected<StrainComponent> ParseStrainComponent(const std::string& name) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (lower == "exx") return StrainComponent::kExx;
  if (lower == "eyy") return StrainComponent::kEyy;
  if (lower == "gxy") return StrainComponent::kGxy;
  if (lower == "gmax") return StrainComponent::kGmax;
  if (lower == "evol") return StrainComponent::kEvol;
  return Error(Errc::kInvalidArgument,
               "unknown strain component '" + name + "' (use exx, eyy, gxy, gmax or evol)");
}

const char* StrainComponentName(StrainComponent component) {
  switch (component) {
    case StrainComponent::kExx:
      return "exx";
    case StrainComponent::kEyy:
      return "eyy";
    case StrainComponent::kGxy:
      return "gxy";
    case StrainComponent::kGmax:
      return "gmax";
    case StrainComponent::kEvol:
      return "evol";
  }
  return "?";
}

double StrainValue(const StrainCell& cell, StrainComponent component) {
  switch (component) {
    case StrainComponent::kExx:
      return cell.exx;
    case StrainComponent::kEyy:
      return cell.eyy;
    case StrainComponent::kGxy:
      return cell.gxy;
    case StrainComponent::kGmax:
      return cell.gmax;
    case StrainComponent::kEvol:
      return cell.evol;
  }
  return kNaN;
}

Expected<StrainField> ComputeStrain(const MergeResult& merged) {
  if (!(merged.grid_mm > 0) || !std::isfinite(merged.grid_mm)) {
    return Error(Errc::kInvalidArgument, "strain: the merged grid has no positive cell size");
  }
  std::map<std::pair<long, long>, const MergedCell*> by_index;
  for (const MergedCell& cell : merged.cells) by_index[{cell.ix, cell.iy}] = &cell;
  StrainField field;
  field.grid_mm = merged.grid_mm;
  for (const MergedCell& cell : merged.cells) {
    std::vector<const MergedCell*> block;
    for (long dy = -1; dy <= 1; ++dy) {
      for (long dx = -1; dx <= 1; ++dx) {
        const auto found = by_index.find({cell.ix + dx, cell.iy + dy});
        if (found != by_index.end()) block.push_back(found->second);
      }
    }
    StrainCell out;
    out.ix = cell.ix;
    out.iy = cell.iy;
    out.centre_mm = cell.centre_mm;
    out.cells_used = static_cast<int>(block.size());
    for (const MergedCell* c : block) out.at_mm += c->centroid_mm / static_cast<double>(block.size());
    const auto gradient = FitGradient(block, merged.grid_mm);
    if (gradient) {
      out.gradient = *gradient;
      out.flag = block.size() == 9 ? StrainFlag::kInterior : StrainFlag::kEdge;
    } else {
      out.gradient.setConstant(kNaN);
      out.flag = StrainFlag::kUndetermined;
    }
    SetStrains(out);
    ++(out.flag == StrainFlag::kInterior ? field.interior
       : out.flag == StrainFlag::kEdge   ? field.edge
                                         : field.undetermined);
    field.cells.push_back(out);
  }
  return field;
}

Status WriteStrainCsv(const std::string& path, const StrainField& field) {
  std::string out = "ix,iy,x_mm,y_mm,xc_mm,yc_mm,exx,eyy,gxy,gmax,evol,rotation_rad,cells_used,flag\n";
  for (const StrainCell& c : field.cells) {
    out += std::to_string(c.ix) + "," + std::to_string(c.iy) + "," + Number(c.centre_mm.x()) + "," +
           Number(c.centre_mm.y()) + "," + Number(c.at_mm.x()) + "," + Number(c.at_mm.y()) + "," +
           Number(c.exx) + "," + Number(c.eyy) + "," + Number(c.gxy) + "," + Number(c.gmax) + "," +
           Number(c.evol) + "," + Number(c.rotation_rad) + "," + std::to_string(c.cells_used) + "," +
           std::to_string(static_cast<int>(c.flag)) + "\n";
  }
  return WriteFileAtomic(path, out);
}

Status WriteStrainMat(const std::string& path, const StrainField& field) {
  std::vector<std::pair<std::string, std::vector<double>>> columns = {
      {"ix", {}},    {"iy", {}},           {"x_mm", {}},       {"y_mm", {}}, {"xc_mm", {}},
      {"yc_mm", {}}, {"exx", {}},          {"eyy", {}},        {"gxy", {}},  {"gmax", {}},
      {"evol", {}},  {"rotation_rad", {}}, {"cells_used", {}}, {"flag", {}}};
  for (const StrainCell& c : field.cells) {
    const double values[] = {static_cast<double>(c.ix),
                             static_cast<double>(c.iy),
                             c.centre_mm.x(),
                             c.centre_mm.y(),
                             c.at_mm.x(),
                             c.at_mm.y(),
                             c.exx,
                             c.eyy,
                             c.gxy,
                             c.gmax,
                             c.evol,
                             c.rotation_rad,
                             static_cast<double>(c.cells_used),
                             static_cast<double>(static_cast<int>(c.flag))};
    for (std::size_t k = 0; k < columns.size(); ++k) columns[k].second.push_back(values[k]);
  }
  return WriteMatColumns(path, std::move(columns));
}

}  // namespace camrig::calib
