// The pictures of an intrinsic calibration report, drawn with OpenCV: each has a title, axes with units,
// a legend or colour scale, so that a lab user reads it without this source at hand.
//  - ViewErrorChart: per-view RMS (all corners) as bars, flagged views red, dropped views hatched grey,
//    the median and the flagging threshold as lines.
//  - ResidualField: every corner's residual as a vector over the image, exaggerated, coloured by view, with
//    a scale arrow.
//  - WorstViews: the three worst views (largest RMS, dropped ones included), the photo (or a grey frame when
//    the file is not readable) with detected corners, reprojected corners and the exaggerated residual.
//  - CoverageHeatmap: inlier corners per image cell, colour-coded with the count written in each cell and
//    a colour bar.
//  - PosePicture: the window photo with the world frame drawn.
//  - UncertaintyMap: the 1-σ error of the mapped position (mm on the window plane) over the image.
//  - CrossValidationMap: how far two halves' models disagree over the image (px).
//  - StrainMap: one strain component over merge's grid in world mm, with a colour bar, axes and a scale bar.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "board/charuco_board.h"
#include "calib/cross_validate.h"
#include "calib/intrinsics.h"
#include "calib/strain.h"
#include "calib/uncertainty.h"

namespace camrig::calib {

struct CoverageMap;

cv::Mat ViewErrorChart(const IntrinsicsResult& result);
cv::Mat ResidualField(const IntrinsicsResult& result);
cv::Mat CoverageHeatmap(const IntrinsicsResult& result, const CoverageMap& coverage);

// The indices (into result.views) of the `count` worst views with residuals, worst first.
std::vector<int> WorstViewIndices(const IntrinsicsResult& result, int count = 3);
// Panels side by side, one per WorstViewIndices entry.
cv::Mat WorstViews(const IntrinsicsResult& result, const std::vector<int>& views);

// `pose --picture`: the pose photo with the board outline, the world origin and the x / y axes drawn, so that
// a board held upside down (or a wrong board.yaml) is seen at once.
cv::Mat PosePicture(const cv::Mat& photo, const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                    const CharucoBoard& board);
// Whether world +y points down in the image: the board was photographed upside down (or rotated > 90°).
bool BoardLooksUpsideDown(const CameraIntrinsics& camera, const Rigid3d& cam_from_world,
                          const CharucoBoard& board);

// `merge --strain-picture`: `component` per grid cell (y up, as the world frame), edge cells hatched,
// undetermined cells crossed; a diverging colour scale symmetric about 0 (gmax: 0 to its maximum).
cv::Mat StrainMap(const StrainField& field, StrainComponent component);

// `pose --uncertainty-map`: `grid` (calib/uncertainty.h) over the image frame, colour scale in µm.
cv::Mat UncertaintyMap(const UncertaintyGrid& grid, const CameraIntrinsics& camera);

// `intrinsics --cross-validate --report`: the disagreement between the two halves' models over the image.
cv::Mat CrossValidationMap(const CrossValidation& cross_validation);

}  // namespace camrig::calib
