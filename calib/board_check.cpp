#include "calib/board_check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <opencv2/calib3d.hpp>

namespace camrig::calib {
namespace {

constexpr int kMinMarkersToJudge = 4;
constexpr int kMaxSquaresX = 40;
// A layout is rejected when it fits this much worse than the best one, and worse than this absolute error.
constexpr double kMismatchRatio = 3.0;
// The printed layout fits to ~0.04 marker sides on a lens with k1 = -0.12 (the homography ignores
// distortion); a wrong one misses by ~3.
constexpr double kMismatchFloorMarkers = 0.3;

struct Square {
  int row = 0, col = 0;  // from the top-left, as printed
};

// Where marker `id` sits on a board `squares_x` wide: squares are counted row by row from the top, and every
// white square holds the next marker (the OpenCV layout; board/charuco_board.h).
Square MarkerSquare(int id, int squares_x, bool top_left_white) {
  const int even_row_markers = top_left_white ? (squares_x + 1) / 2 : squares_x / 2;
  const int pair = id / squares_x, rem = id % squares_x;
  if (rem < even_row_markers) return {2 * pair, 2 * rem + (top_left_white ? 0 : 1)};
  return {2 * pair + 1, 2 * (rem - even_row_markers) + (top_left_white ? 1 : 0)};
}

// RMS homography fit error of one view's markers placed at `squares`, over its mean marker side in the image.
double FitError(const MarkerSightings& view, const std::vector<Square>& squares, double marker_fraction) {
  std::vector<cv::Point2d> board_points, image_points;
  double side_sum = 0;
  const double h = marker_fraction / 2;
  const double offsets[4][2] = {{-h, -h}, {h, -h}, {h, h}, {-h, h}};  // TL TR BR BL, y down
  for (std::size_t m = 0; m < squares.size(); ++m) {
    for (int k = 0; k < 4; ++k) {
      board_points.emplace_back(squares[m].col + 0.5 + offsets[k][0], squares[m].row + 0.5 + offsets[k][1]);
      const Eigen::Vector2d& p = view.corners_px[m][static_cast<std::size_t>(k)];
      image_points.emplace_back(p.x(), p.y());
      side_sum += (view.corners_px[m][static_cast<std::size_t>((k + 1) % 4)] - p).norm();
    }
  }
  const double side = side_sum / static_cast<double>(image_points.size());
  cv::Mat homography;
  try {
    homography = cv::findHomography(board_points, image_points, 0);
  } catch (const cv::Exception&) {
    return std::numeric_limits<double>::infinity();
  }
  if (homography.empty() || side <= 0) return std::numeric_limits<double>::infinity();
  std::vector<cv::Point2d> projected;
  cv::perspectiveTransform(board_points, projected, homography);
  double sum_sq = 0;
  for (std::size_t i = 0; i < projected.size(); ++i) {
    const double dx = projected[i].x - image_points[i].x, dy = projected[i].y - image_points[i].y;
    sum_sq += dx * dx + dy * dy;
  }
  return std::sqrt(sum_sq / static_cast<double>(projected.size())) / side;
}

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::infinity();
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

// The layout's error over the judged views; squares_of(id) places a marker (nullopt: not on this layout).
template <typename SquareOf>
double LayoutError(const std::vector<const MarkerSightings*>& views, double marker_fraction,
                   SquareOf squares_of) {
  std::vector<double> errors;
  for (const MarkerSightings* view : views) {
    std::vector<Square> squares;
    for (int id : view->ids) {
      const std::optional<Square> square = squares_of(id);
      if (!square) return std::numeric_limits<double>::infinity();
      squares.push_back(*square);
    }
    errors.push_back(FitError(*view, squares, marker_fraction));
  }
  return Median(errors);
}

std::string Fixed(double value, int decimals) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string Describe(const LayoutFit& fit) {
  return "squares_x " + std::to_string(fit.squares_x) +
         ", squares_y >= " + std::to_string(fit.min_squares_y) +
         (fit.top_left_white ? " (top-left square white: legacy_pattern: true, even squares_y)" : "");
}

}  // namespace

BoardCheck CheckBoardLayout(const CharucoBoard& board, const std::vector<MarkerSightings>& views) {
  BoardCheck check;
  std::vector<const MarkerSightings*> judged;
  int max_id = -1;
  std::map<int, int> seen;  // id -> views
  for (const auto& view : views) {
    for (int id : view.ids) {
      max_id = std::max(max_id, id);
      ++seen[id];
    }
    if (static_cast<int>(view.ids.size()) >= kMinMarkersToJudge) judged.push_back(&view);
  }
  check.views_judged = static_cast<int>(judged.size());
  if (judged.empty()) return check;
  const CharucoBoardSpec& spec = board.spec();
  const double fraction = spec.marker_mm / spec.square_mm;

  // The configured layout as the board itself defines it (not by the formula below).
  std::map<int, Square> configured_squares;
  for (int r = 0; r < spec.squares_y; ++r) {
    for (int c = 0; c < spec.squares_x; ++c) {
      if (const int id = board.MarkerIdAt(r, c); id >= 0) configured_squares[id] = {r, c};
    }
  }
  LayoutFit configured;
  configured.squares_x = spec.squares_x;
  configured.top_left_white = !board.IsBlackSquare(0, 0);
  configured.min_squares_y = spec.squares_y;
  configured.error_markers = LayoutError(judged, fraction, [&](int id) -> std::optional<Square> {
    const auto it = configured_squares.find(id);
    return it == configured_squares.end() ? std::nullopt : std::optional<Square>(it->second);
  });
  check.configured = configured;

  LayoutFit best;
  best.error_markers = std::numeric_limits<double>::infinity();
  for (int x = 3; x <= kMaxSquaresX; ++x) {
    for (bool white : {false, true}) {
      const double error = LayoutError(
          judged, fraction, [&](int id) -> std::optional<Square> { return MarkerSquare(id, x, white); });
      if (error < best.error_markers * 0.999) {  // ties: the smaller board, top-left black
        best.squares_x = x;
        best.top_left_white = white;
        best.error_markers = error;
        best.min_squares_y = MarkerSquare(max_id, x, white).row + 1;
      }
    }
  }
  check.best = best;

  const bool ids_beyond_board = max_id >= board.num_markers();
  const bool layout_misfits = configured.error_markers > kMismatchFloorMarkers &&
                              configured.error_markers > kMismatchRatio * best.error_markers;
  if (!ids_beyond_board && !layout_misfits) return check;
  check.mismatch = true;
  std::string ids_text = std::to_string(seen.begin()->first) + ".." + std::to_string(max_id) + " (" +
                         std::to_string(seen.size()) + " distinct)";
  check.message = "the board in the photos is not the one board.yaml describes: board.yaml says " +
                  std::to_string(spec.squares_x) + " x " + std::to_string(spec.squares_y) + " squares, " +
                  spec.dictionary + ", marker ids 0.." + std::to_string(board.num_markers() - 1) +
                  "; the photos show marker ids " + ids_text;
  if (ids_beyond_board) {
    check.message += ", beyond the board's last id " + std::to_string(board.num_markers() - 1);
  }
  if (layout_misfits) {
    check.message += ", placed on the configured layout they miss by " + Fixed(configured.error_markers, 2) +
                     " marker sides";
  }
  check.message +=
      ". They fit a board with " + Describe(best) + " (" + Fixed(best.error_markers, 3) + " marker sides, " +
      std::to_string(judged.size()) +
      " view(s)). Check squares_x, squares_y (and legacy_pattern) in board.yaml against the print.";
  return check;
}

std::string SuggestDictionary(const cv::Mat& image, const CharucoBoard& board) {
  // Members of a family (DICT_4X4_50 .. _1000) find the same markers up to their id range: one per family.
  std::map<std::string, std::pair<std::string, MarkerSightings>> best_of_family;
  for (const std::string& name : KnownDictionaryNames()) {
    if (name == board.spec().dictionary) continue;
    auto sightings = DetectMarkers(image, name);
    if (!sightings.ok() || static_cast<int>(sightings->ids.size()) < kMinMarkersToJudge) continue;
    const std::string family = name.substr(0, name.find_last_of('_'));
    auto it = best_of_family.find(family);
    if (it == best_of_family.end() || sightings->ids.size() > it->second.second.ids.size()) {
      best_of_family[family] = {name, *sightings};
    }
  }
  std::string hint;
  for (const auto& [family, found] : best_of_family) {
    const auto& ids = found.second.ids;
    hint += (hint.empty() ? "" : "; ") + found.first + " finds " + std::to_string(ids.size()) +
            " markers (ids " + std::to_string(*std::min_element(ids.begin(), ids.end())) + ".." +
            std::to_string(*std::max_element(ids.begin(), ids.end())) + ")";
  }
  return hint;
}

}  // namespace camrig::calib
