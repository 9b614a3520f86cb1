#include "board/opencv_board.h"

#include <array>
#include <cmath>
#include <utility>

namespace camrig {
namespace {

struct NamedDictionary {
  const char* name;
  int id;
};

constexpr std::array<NamedDictionary, 21> kDictionaries{{
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
    {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
    {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
    {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
    {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
}};

}  // namespace

const std::vector<std::string>& KnownDictionaryNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& d : kDictionaries) out.emplace_back(d.name);
    return out;
  }();
  return names;
}

Expected<cv::aruco::Dictionary> OpenCvDictionary(const std::string& name) {
  for (const auto& d : kDictionaries) {
    if (name != d.name) continue;
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
    return cv::aruco::getPredefinedDictionary(d.id);
#else
    return *cv::aruco::getPredefinedDictionary(d.id);
#endif
  }
  std::string known;
  for (const auto& d : kDictionaries) known += (known.empty() ? "" : ", ") + std::string(d.name);
  return Error(Errc::kInvalidArgument, "unknown ArUco dictionary '" + name + "' (known: " + known + ")");
}

Expected<cv::Ptr<cv::aruco::CharucoBoard>> MakeOpenCvBoard(const CharucoBoard& board) {
  const CharucoBoardSpec& spec = board.spec();
  CAMRIG_ASSIGN_OR_RETURN(cv::aruco::Dictionary dictionary, OpenCvDictionary(spec.dictionary));
  const bool legacy_differs = spec.legacy_pattern && spec.squares_y % 2 == 0;
  cv::Ptr<cv::aruco::CharucoBoard> cv_board;
  try {
#if CAMRIG_OPENCV_OBJDETECT_ARUCO
    cv_board = cv::makePtr<cv::aruco::CharucoBoard>(cv::Size(spec.squares_x, spec.squares_y),
                                                    static_cast<float>(spec.square_mm),
                                                    static_cast<float>(spec.marker_mm), dictionary);
#if CV_VERSION_MAJOR > 4 || (CV_VERSION_MAJOR == 4 && CV_VERSION_MINOR >= 8)
    cv_board->setLegacyPattern(legacy_differs);
#else
    if (legacy_differs) {
      return Error(Errc::kInvalidArgument,
                   "board: legacy_pattern with an even number of rows needs OpenCV 4.6 or >= 4.8 (this is " +
                       std::string(CV_VERSION) + ")");
    }
#endif
#else
    cv_board = cv::aruco::CharucoBoard::create(
        spec.squares_x, spec.squares_y, static_cast<float>(spec.square_mm),
        static_cast<float>(spec.marker_mm), cv::makePtr<cv::aruco::Dictionary>(dictionary));
    if (legacy_differs) {
      // OpenCV 4.6 has no setLegacyPattern, but its board members are public: lay the markers out as the
      // legacy pattern does and rebuild the nearest-marker tables the corner interpolation uses.
      const float sq = static_cast<float>(spec.square_mm);
      const float inset = static_cast<float>(0.5 * (spec.square_mm - spec.marker_mm));
      const float mk = static_cast<float>(spec.marker_mm);
      cv_board->objPoints.clear();
      cv_board->ids.clear();
      for (int row = 0; row < spec.squares_y; ++row) {
        for (int col = 0; col < spec.squares_x; ++col) {
          const int id = board.MarkerIdAt(row, col);
          if (id < 0) continue;
          const cv::Point3f tl(col * sq + inset, row * sq + inset, 0);
          cv_board->objPoints.push_back(
              {tl, tl + cv::Point3f(mk, 0, 0), tl + cv::Point3f(mk, mk, 0), tl + cv::Point3f(0, mk, 0)});
          cv_board->ids.push_back(id);
        }
      }
      const std::size_t num_corners = cv_board->chessboardCorners.size();
      cv_board->nearestMarkerIdx.assign(num_corners, {});
      cv_board->nearestMarkerCorners.assign(num_corners, {});
      for (std::size_t i = 0; i < num_corners; ++i) {
        const cv::Point3f corner = cv_board->chessboardCorners[i];
        // The two markers diagonally adjacent to an inner corner are at distance sq/sqrt(2) from it.
        for (std::size_t j = 0; j < cv_board->objPoints.size(); ++j) {
          const auto& pts = cv_board->objPoints[j];
          const cv::Point3f centre = (pts[0] + pts[1] + pts[2] + pts[3]) * 0.25f;
          const cv::Point3f d = corner - centre;
          if (std::abs(d.x * d.x + d.y * d.y - 0.5f * sq * sq) > 0.01f * sq * sq) continue;
          int nearest = 0;
          float best = -1;
          for (int k = 0; k < 4; ++k) {
            const cv::Point3f dk = corner - pts[static_cast<std::size_t>(k)];
            const float d2 = dk.x * dk.x + dk.y * dk.y;
            if (best < 0 || d2 < best) {
              best = d2;
              nearest = k;
            }
          }
          cv_board->nearestMarkerIdx[i].push_back(static_cast<int>(j));
          cv_board->nearestMarkerCorners[i].push_back(nearest);
        }
      }
    }
#endif
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal,
                 std::string("board: OpenCV could not build the ChArUco board: ") + e.what());
  }
  return cv_board;
}

}  // namespace camrig
