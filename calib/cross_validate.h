// `intrinsics --cross-validate`: calibrate on two halves of the views (alternate usable views) and measure
// how far the two models disagree across the image. That is the calibration's real repeatability, including
// what the covariance does not see (too few tilts, a model too simple for the lens): if the halves disagree
// by more than their predicted uncertainty, more (or more varied) views or another lens model are needed.
//
// Disagreement at a pixel q: unproject q with model A, rotate by the rotation that best aligns A's rays with
// B's over the whole image (a pure rotation between the two is absorbed by the board poses and is not a
// calibration error), project with model B: |q_B - q| px. In mm: px times the mm per px at the calibration
// views' median board distance (the window is usually about as far).
#pragma once

#include <vector>

#include "board/charuco_board.h"
#include "calib/intrinsics.h"
#include "common/status.h"

namespace camrig::calib {

struct CrossValidation {
  CameraIntrinsics half_a, half_b;
  int views_a = 0, views_b = 0;
  // Pixel (c, r) of the grid is ((c + 0.5) step, (r + 0.5) step); NaN where a model cannot map it.
  int cols = 0, rows = 0;
  double step_px = 0;
  std::vector<double> disagreement_px;  // row-major
  double median_px = 0, max_px = 0;
  double distance_mm = 0;  // median board distance of the calibration views
  double mm_per_px = 0;    // at that distance
};

// Errors: fewer than 4 usable views (2 per half), or either half fails to calibrate.
Expected<CrossValidation> CrossValidate(const std::vector<ViewObservation>& views, const CharucoBoard& board,
                                        const IntrinsicsOptions& options, int cols = 40);

}  // namespace camrig::calib
