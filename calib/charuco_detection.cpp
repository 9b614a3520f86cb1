#include "calib/charuco_detection.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>

#include "board/opencv_board.h"

#if CAMRIG_OPENCV_OBJDETECT_ARUCO
#include <opencv2/objdetect/charuco_detector.hpp>
#else
#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#endif

namespace camrig::calib {
namespace {

Expected<cv::Mat> ToGrey8(const cv::Mat& image) {
  if (image.empty()) return Error(Errc::kInvalidArgument, "empty image");
  cv::Mat grey;
  try {
    if (image.channels() == 3) {
      cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
    } else if (image.channels() == 1) {
      grey = image;
    } else {
      return Error(Errc::kInvalidArgument,
                   "unsupported image with " + std::to_string(image.channels()) + " channels");
    }
    if (grey.depth() == CV_16U) {
      grey.convertTo(grey, CV_8U, 1.0 / 257.0);
    } else if (grey.depth() != CV_8U) {
      return Error(Errc::kInvalidArgument, "unsupported image depth (need 8 or 16 bit)");
    }
  } catch (const cv::Exception& e) {
    return Error(Errc::kInvalidArgument, std::string("converting image to grey: ") + e.what());
  }
  return grey;
}

constexpr double kSaddleSmoothingSigmaPx = 1.2;
// The kernel GaussianBlur picks for a float image at that sigma (4 sigma each side).
constexpr int kSaddleSmoothingKernelPx = 11;
// How far (px) the saddle fit may wander from its start before the corner is given up: the smoothed
// neighbourhood is only computed this far beyond the fit window.
constexpr int kSaddleSlackPx = 6;

// Markers need only a few pixels per cell, so on large frames they are searched for in an image reduced by
// an integer factor until its longer side is at most this; the corners are refined at full resolution.
constexpr int kMarkerSearchMaxSidePx = 2000;

// How far (px, per axis) a refinement window around a chessboard corner may reach before it meets a marker:
// the nearest marker corner lies roughly diagonal from the chessboard corner, at distance d, so the clean
// zone is |dx|, |dy| < d / sqrt(2).
double MarkerClearancePx(const cv::Point2f& corner,
                         const std::vector<std::vector<cv::Point2f>>& marker_corners) {
  double nearest = std::numeric_limits<double>::max();
  for (const auto& marker : marker_corners) {
    for (const auto& p : marker) {
      nearest = std::min(nearest, std::hypot(double{p.x} - corner.x, double{p.y} - corner.y));
    }
  }
  return nearest / std::sqrt(2.0);
}

// Saddle-point refinement of an X-corner. Two straight edges crossing make the image point-symmetric about
// the corner, and so is its Gaussian-smoothed version: the smoothed image's saddle point is the corner for
// any angle between the edges (perspective) and any sub-pixel phase. A quadratic is fitted to a window
// resampled around the current estimate until the estimate stops moving. cornerSubPix's gradient criterion
// has no such symmetry and is biased by ~0.05-0.1 px on sharp oblique corners.
bool RefineSaddle(const cv::Mat& smoothed, int radius, Eigen::Vector2d* corner) {
  const int side = 2 * radius + 1;
  Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
  std::vector<Eigen::Matrix<double, 6, 1>> basis;
  std::vector<std::pair<int, int>> offsets;
  for (int y = -radius; y <= radius; ++y) {
    for (int x = -radius; x <= radius; ++x) {
      if (x * x + y * y > radius * radius + radius) continue;  // round window: no preferred direction
      Eigen::Matrix<double, 6, 1> f;
      f << x * x, x * y, y * y, x, y, 1.0;
      normal += f * f.transpose();
      basis.push_back(f);
      offsets.emplace_back(x, y);
    }
  }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(normal);
  cv::Mat patch;
  for (int iteration = 0; iteration < 30; ++iteration) {
    if (!(corner->x() > radius + 1 && corner->y() > radius + 1 && corner->x() < smoothed.cols - radius - 2 &&
          corner->y() < smoothed.rows - radius - 2)) {
      return false;  // too close to the image border for a full window
    }
    cv::getRectSubPix(smoothed, cv::Size(side, side),
                      cv::Point2f(static_cast<float>(corner->x()), static_cast<float>(corner->y())), patch,
                      CV_32F);
    Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
    for (std::size_t i = 0; i < basis.size(); ++i) {
      rhs += basis[i] * patch.at<float>(offsets[i].second + radius, offsets[i].first + radius);
    }
    const Eigen::Matrix<double, 6, 1> p = solver.solve(rhs);
    Eigen::Matrix2d hessian;
    hessian << 2 * p[0], p[1], p[1], 2 * p[2];
    if (!(hessian.determinant() < 0)) return false;  // not a saddle: not a chessboard corner
    const Eigen::Vector2d step = -hessian.inverse() * Eigen::Vector2d(p[3], p[4]);
    if (!(step.norm() < radius)) return false;
    *corner += step;
    if (step.norm() < 1e-4) return true;
  }
  return true;
}

// OpenCV's marker detection and ChArUco interpolation on one image.
void DetectAndInterpolate(const cv::Mat& grey, const cv::Ptr<cv::aruco::CharucoBoard>& cv_board,
                          std::vector<std::vector<cv::Point2f>>* marker_corners, std::vector<int>* marker_ids,
                          std::vector<cv::Point2f>* charuco_corners, std::vector<int>* charuco_ids) {
  marker_corners->clear();
  marker_ids->clear();
  charuco_corners->clear();
  charuco_ids->clear();
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
  cv::aruco::CharucoDetector detector(*cv_board);
  detector.detectBoard(grey, *charuco_corners, *charuco_ids, *marker_corners, *marker_ids);
#else
  cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  cv::aruco::detectMarkers(grey, cv_board->dictionary, *marker_corners, *marker_ids, parameters);
  if (!marker_ids->empty()) {
    cv::aruco::interpolateCornersCharuco(*marker_corners, *marker_ids, grey, cv_board, *charuco_corners,
                                         *charuco_ids);
  }
#endif
}

MarkerSightings ToSightings(const std::vector<int>& ids,
                            const std::vector<std::vector<cv::Point2f>>& corners) {
  MarkerSightings sightings;
  for (std::size_t i = 0; i < ids.size() && i < corners.size(); ++i) {
    if (corners[i].size() != 4) continue;
    sightings.ids.push_back(ids[i]);
    auto& out = sightings.corners_px.emplace_back();
    for (std::size_t k = 0; k < 4; ++k) out[k] = Eigen::Vector2d(corners[i][k].x, corners[i][k].y);
  }
  return sightings;
}

}  // namespace

Expected<MarkerSightings> DetectMarkers(const cv::Mat& image, const std::string& dictionary) {
  CAMRIG_ASSIGN_OR_RETURN(const cv::Mat grey, ToGrey8(image));
  CAMRIG_ASSIGN_OR_RETURN(const cv::aruco::Dictionary dict, OpenCvDictionary(dictionary));
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  try {
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
    cv::aruco::ArucoDetector detector(dict);
    detector.detectMarkers(grey, corners, ids);
#else
    cv::aruco::detectMarkers(grey, cv::makePtr<cv::aruco::Dictionary>(dict), corners, ids,
                             cv::aruco::DetectorParameters::create());
#endif
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, std::string("OpenCV marker detection failed: ") + e.what());
  }
  return ToSightings(ids, corners);
}

Eigen::Vector2d OpenCvCharucoCornerOffsetPx() {
  // OpenCV's ChArUco corner refinement moves every corner by -0.5 px before cornerSubPix and by +0.5 px
  // after it ("adjust sub-pixel coordinates for cornerSubPix"), so its corners are in a pixel-corner-origin
  // convention while camrig (and cornerSubPix) put pixel centres on integers. The code is the same in
  // contrib's aruco/charuco.cpp (OpenCV 4.6) and objdetect's charuco_detector.cpp (4.7 on). Measured by
  // detection_accuracy_test against the renderer's truth: OpenCV 4.6.0 about (0.49, 0.49) px, OpenCV 4.10.0
  // (0.486, 0.496) px. A release that changes the convention fails that test on the machine that builds it.
  return {0.5, 0.5};
}

Expected<CharucoDetection> DetectCharuco(const cv::Mat& image, const CharucoBoard& board,
                                         const DetectionOptions& options, MarkerSightings* sightings) {
  CAMRIG_ASSIGN_OR_RETURN(const cv::Mat grey, ToGrey8(image));
  CAMRIG_ASSIGN_OR_RETURN(const cv::Ptr<cv::aruco::CharucoBoard> cv_board, MakeOpenCvBoard(board));
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  std::vector<cv::Point2f> charuco_corners;
  std::vector<int> charuco_ids;
  // Only with refinement: the refinement converges from the reduced image's corners, while the raw
  // corners (refine = false) are OpenCV's own at full resolution.
  int factor = 1;
  if (options.refine) {
    while (std::max(grey.cols, grey.rows) > kMarkerSearchMaxSidePx * factor) ++factor;
  }
  try {
    cv::Mat search = grey;
    if (factor > 1) {
      cv::resize(grey, search, cv::Size(grey.cols / factor, grey.rows / factor), 0, 0, cv::INTER_AREA);
    }
    DetectAndInterpolate(search, cv_board, &marker_corners, &marker_ids, &charuco_corners, &charuco_ids);
    if (factor > 1 && (marker_ids.empty() || charuco_ids.empty())) {
      factor = 1;  // markers too small for the reduced image: search the full one
      DetectAndInterpolate(grey, cv_board, &marker_corners, &marker_ids, &charuco_corners, &charuco_ids);
    }
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, std::string("OpenCV ChArUco detection failed: ") + e.what());
  }
  // To full-resolution pixel-centre coordinates: a reduced pixel's centre (0, 0) is the centre of the
  // factor x factor block it averages, (factor - 1) / 2 in full-resolution pixels.
  const auto to_full = [factor](cv::Point2f* p) {
    p->x = (p->x + 0.5f) * static_cast<float>(factor) - 0.5f;
    p->y = (p->y + 0.5f) * static_cast<float>(factor) - 0.5f;
  };
  for (auto& marker : marker_corners) {
    for (auto& p : marker) to_full(&p);
  }
  if (sightings != nullptr) *sightings = ToSightings(marker_ids, marker_corners);

  // Only markers that belong to this board count (another board of the same dictionary may be in view).
  CharucoDetection detection;
  std::vector<std::vector<cv::Point2f>> board_marker_corners;
  for (std::size_t i = 0; i < marker_ids.size(); ++i) {
    if (marker_ids[i] >= 0 && marker_ids[i] < board.num_markers()) {
      ++detection.markers_found;
      board_marker_corners.push_back(marker_corners[i]);
    }
  }
  if (detection.markers_found == 0) {
    return Error(Errc::kNotFound,
                 "no " + board.spec().dictionary +
                     " markers of the board found (wrong dictionary, or the board is not in the "
                     "image)");
  }
  if (charuco_ids.empty()) {
    return Error(Errc::kNotFound, std::to_string(detection.markers_found) +
                                      " board markers found but no ChArUco corner could be interpolated");
  }

  // The version's convention offset is removed from OpenCV's interpolated corners, which are then the
  // starting points of the refinement.
  const Eigen::Vector2d offset = OpenCvCharucoCornerOffsetPx();
  for (auto& p : charuco_corners) {
    p.x -= static_cast<float>(offset.x());
    p.y -= static_cast<float>(offset.y());
    to_full(&p);
  }
  std::vector<int> ids;
  std::vector<Eigen::Vector2d> corners;
  if (!options.refine) {
    ids = charuco_ids;
    for (const auto& p : charuco_corners) corners.emplace_back(p.x, p.y);
  } else {
    try {
      // cornerSubPix first brings every corner within a fraction of a pixel (robustly, from up to a few px);
      // the saddle fit then removes its bias.
      const cv::Mat kernel = cv::getGaussianKernel(kSaddleSmoothingKernelPx, kSaddleSmoothingSigmaPx, CV_32F);
      const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 50, 1e-3);
      cv::Mat smoothed;
      for (std::size_t i = 0; i < charuco_corners.size(); ++i) {
        const double clearance = MarkerClearancePx(charuco_corners[i], board_marker_corners);
        const int half = std::clamp(static_cast<int>(0.75 * clearance), 2, 30);
        std::vector<cv::Point2f> one{charuco_corners[i]};
        cv::cornerSubPix(grey, one, cv::Size(half, half), cv::Size(-1, -1), criteria);
        const int radius = std::clamp(static_cast<int>(std::lround(0.6 * clearance)), 2, 8);
        // Only the neighbourhood the fit can reach is smoothed; a filter on a sub-matrix reads the pixels
        // around it, so the values are those of the whole frame smoothed.
        const int reach = radius + 2 + kSaddleSlackPx;
        const cv::Rect area =
            cv::Rect(static_cast<int>(std::floor(one[0].x)) - reach,
                     static_cast<int>(std::floor(one[0].y)) - reach, 2 * reach + 2, 2 * reach + 2) &
            cv::Rect(0, 0, grey.cols, grey.rows);
        if (area.width < 2 * radius + 4 || area.height < 2 * radius + 4) continue;  // at the image border
        cv::sepFilter2D(grey(area), smoothed, CV_32F, kernel, kernel);
        Eigen::Vector2d corner(one[0].x - area.x, one[0].y - area.y);
        if (!RefineSaddle(smoothed, radius, &corner)) continue;
        corner += Eigen::Vector2d(area.x, area.y);
        ids.push_back(charuco_ids[i]);
        corners.push_back(corner);
      }
    } catch (const cv::Exception& e) {
      return Error(Errc::kInternal, std::string("corner refinement failed: ") + e.what());
    }
    if (ids.empty()) {
      return Error(Errc::kNotFound,
                   std::to_string(charuco_ids.size()) +
                       " ChArUco corners interpolated but none refined to a chessboard saddle");
    }
  }

  detection.ids = std::move(ids);
  detection.corners_px = std::move(corners);
  return detection;
}

}  // namespace camrig::calib
