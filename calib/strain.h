// The small-strain tensor on merge's grid, what GeoPIV-RG users compute next from a displacement field.
//
// Gradient scheme: for each cell, a least-squares plane fit of the displacement over the cell and its eight
// neighbours (the 3 x 3 block of cells that exist), at each cell's sample centroid:
//     d(p) = d0 + J (p - p_mean),   J = [dux/dx dux/dy; duy/dx duy/dy].
// On a complete block this is the central difference averaged over the three rows (columns), second-order
// accurate, and exact for any linear field wherever it is determined. Cells whose block is incomplete (at the
// field's edge or next to a hole) are flagged `edge`: their fit is one-sided and less accurate. Cells whose
// block's centroids lie (nearly) on one line — an isolated cell, a one-cell-wide strip — are `undetermined`:
// the strains are NaN.
//
// Strains (small strain, tension positive, engineering shear), in the world frame of the window (x right,
// y up):
//   exx = dux/dx, eyy = duy/dy, gxy = dux/dy + duy/dx,
//   gmax = sqrt((exx - eyy)^2 + gxy^2)  (maximum engineering shear strain, e1 - e2),
//   evol = exx + eyy                    (volumetric strain in plane strain; negative = compression),
//   rotation = (duy/dx - dux/dy) / 2    (rigid rotation, rad, anticlockwise positive).
// Geotechnical convention (compression positive) is -exx, -eyy, -gxy, -evol; gmax is the same.
//
// The fitted gradient belongs to the block's mean sample centroid (xc_mm, yc_mm), which DIC's pixel grid puts
// up to ~G/4 off the cell centre; there it is second-order accurate.
//
// CSV columns (WriteStrainCsv), one row per merged cell, sorted by iy then ix:
//   ix,iy,x_mm,y_mm,xc_mm,yc_mm,exx,eyy,gxy,gmax,evol,rotation_rad,cells_used,flag
// x_mm,y_mm: the cell centre; xc_mm,yc_mm: where the strain applies (above); cells_used: cells of the 3 x 3
// block in the fit; flag: 0 interior, 1 edge (field edge or hole next to the cell), 2 undetermined. The .mat
// output (WriteStrainMat) holds the same names as N x 1 double columns.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calib/merge.h"
#include "common/status.h"

namespace camrig::calib {

enum class StrainFlag { kInterior = 0, kEdge = 1, kUndetermined = 2 };

struct StrainCell {
  long ix = 0, iy = 0;
  Eigen::Vector2d centre_mm = Eigen::Vector2d::Zero();
  Eigen::Vector2d at_mm = Eigen::Vector2d::Zero();     // the block's mean sample centroid: where J applies
  Eigen::Matrix2d gradient = Eigen::Matrix2d::Zero();  // d(displacement)/d(position); NaN if undetermined
  double exx = 0, eyy = 0, gxy = 0, gmax = 0, evol = 0, rotation_rad = 0;
  int cells_used = 0;
  StrainFlag flag = StrainFlag::kUndetermined;
};

struct StrainField {
  double grid_mm = 0;
  std::vector<StrainCell> cells;  // the merged cells' order
  int interior = 0, edge = 0, undetermined = 0;
};

enum class StrainComponent { kExx, kEyy, kGxy, kGmax, kEvol };
// exx | eyy | gxy | gmax | evol, any case.
Expected<StrainComponent> ParseStrainComponent(const std::string& name);
const char* StrainComponentName(StrainComponent component);
double StrainValue(const StrainCell& cell, StrainComponent component);

// Errors: merged.grid_mm not positive.
Expected<StrainField> ComputeStrain(const MergeResult& merged);

Status WriteStrainCsv(const std::string& path, const StrainField& field);
Status WriteStrainMat(const std::string& path, const StrainField& field);

}  // namespace camrig::calib
