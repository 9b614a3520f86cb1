// The evidence of an intrinsic calibration (`camrig-calib intrinsics --report DIR`): per-image RMS and corner
// counts (views.csv, report.txt), the pictures of calib/report_figures.h, a residual scatter (residuals.png)
// and report.html linking them all, with warnings when the image corners were not covered or fewer views than
// recommended were used.
#pragma once

#include <string>
#include <vector>

#include "calib/intrinsics.h"
#include "common/status.h"

namespace camrig::calib {

struct CoverageMap {
  int cells_x = 0, cells_y = 0;
  std::vector<int> counts;                 // inlier corners per cell, row-major from the top-left
  std::vector<std::string> empty_corners;  // "top-left", ... image corner cells without any corner
  int empty_cells = 0;
};

CoverageMap ComputeCoverage(const IntrinsicsResult& result, int cells_x = 8, int cells_y = 6);

// The calibration's warnings plus the coverage warnings.
std::vector<std::string> CalibrationWarnings(const IntrinsicsResult& result, const CoverageMap& coverage);

// Writes DIR/report.txt, DIR/views.csv, DIR/report.html and its pictures: views.png, worst_views.png,
// residual_field.png, coverage.png, residuals.png (DIR is created).
Status WriteIntrinsicsReport(const std::string& dir, const IntrinsicsResult& result);

}  // namespace camrig::calib
