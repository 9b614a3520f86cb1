#include "board/charuco_board.h"

#include <cmath>
#include <opencv2/core.hpp>

#include "board/opencv_board.h"

namespace camrig {

bool CharucoBoard::IsBlackSquare(int row, int col) const {
  // OpenCV >= 4.6 always starts with a black top-left square; the legacy layout of an even-row board is
  // the old bottom-left origin layout seen from the top, which starts with a white square there.
  if (spec_.legacy_pattern && spec_.squares_y % 2 == 0) return (row + 1) % 2 == col % 2;
  return row % 2 == col % 2;
}

int CharucoBoard::MarkerIdAt(int row, int col) const {
  if (row < 0 || col < 0 || row >= spec_.squares_y || col >= spec_.squares_x) return -1;
  return square_marker_[static_cast<std::size_t>(row * spec_.squares_x + col)];
}

Expected<CharucoBoard> CharucoBoard::Create(const CharucoBoardSpec& spec) {
  if (spec.squares_x < 2 || spec.squares_y < 2 || spec.squares_x > 1000 || spec.squares_y > 1000) {
    return Error(Errc::kInvalidArgument, "board: squares_x and squares_y must be 2..1000, got " +
                                             std::to_string(spec.squares_x) + " x " +
                                             std::to_string(spec.squares_y));
  }
  if (!(spec.square_mm > 0) || !std::isfinite(spec.square_mm)) {
    return Error(Errc::kInvalidArgument,
                 "board: square_mm must be > 0, got " + std::to_string(spec.square_mm));
  }
  if (!(spec.marker_mm > 0) || !(spec.marker_mm < spec.square_mm)) {
    return Error(Errc::kInvalidArgument, "board: marker_mm must be > 0 and smaller than square_mm (" +
                                             std::to_string(spec.square_mm) + "), got " +
                                             std::to_string(spec.marker_mm));
  }
  CAMRIG_ASSIGN_OR_RETURN(const cv::aruco::Dictionary dictionary, OpenCvDictionary(spec.dictionary));

  CharucoBoard board;
  board.spec_ = spec;
  board.marker_size_ = dictionary.markerSize;
  board.square_marker_.assign(static_cast<std::size_t>(spec.squares_x * spec.squares_y), -1);
  int next_id = 0;
  for (int row = 0; row < spec.squares_y; ++row) {
    for (int col = 0; col < spec.squares_x; ++col) {
      if (board.IsBlackSquare(row, col)) continue;
      board.square_marker_[static_cast<std::size_t>(row * spec.squares_x + col)] = next_id++;
    }
  }
  if (next_id > dictionary.bytesList.rows) {
    return Error(Errc::kInvalidArgument, "board: a " + std::to_string(spec.squares_x) + " x " +
                                             std::to_string(spec.squares_y) + " board needs " +
                                             std::to_string(next_id) + " markers but " + spec.dictionary +
                                             " has only " + std::to_string(dictionary.bytesList.rows));
  }
  const int bits_per_marker = board.marker_size_ * board.marker_size_;
  board.marker_bits_.resize(static_cast<std::size_t>(next_id));
  for (int id = 0; id < next_id; ++id) {
    const cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dictionary.bytesList.rowRange(id, id + 1),
                                                                    board.marker_size_);
    auto& out = board.marker_bits_[static_cast<std::size_t>(id)];
    out.resize(static_cast<std::size_t>(bits_per_marker));
    for (int r = 0; r < board.marker_size_; ++r) {
      for (int c = 0; c < board.marker_size_; ++c) {
        out[static_cast<std::size_t>(r * board.marker_size_ + c)] = bits.at<std::uint8_t>(r, c) != 0 ? 1 : 0;
      }
    }
  }

  const Rigid3d world_from_cv = board.WorldFromOpenCvBoard();
  for (int r = 0; r + 1 < spec.squares_y; ++r) {
    for (int c = 0; c + 1 < spec.squares_x; ++c) {
      board.corners_world_.push_back(
          world_from_cv * Eigen::Vector3d((c + 1) * spec.square_mm, (r + 1) * spec.square_mm, 0.0));
    }
  }
  return board;
}

Rigid3d CharucoBoard::WorldFromOpenCvBoard() const {
  Rigid3d world_from_cv;
  world_from_cv.rotation = Eigen::Vector3d(1, -1, -1).asDiagonal();
  world_from_cv.translation = Eigen::Vector3d(0, height_mm(), 0);
  return world_from_cv;
}

float CharucoBoard::IntensityAt(double x_mm, double y_mm) const {
  const double x_cv = x_mm;
  const double y_cv = height_mm() - y_mm;
  if (!(x_cv >= 0 && y_cv >= 0 && x_cv < width_mm() && y_cv < height_mm())) return 1.0f;
  const int col = std::min(static_cast<int>(x_cv / spec_.square_mm), spec_.squares_x - 1);
  const int row = std::min(static_cast<int>(y_cv / spec_.square_mm), spec_.squares_y - 1);
  const int id = square_marker_[static_cast<std::size_t>(row * spec_.squares_x + col)];
  if (id < 0) return 0.0f;
  const double inset = 0.5 * (spec_.square_mm - spec_.marker_mm);
  const double u = x_cv - col * spec_.square_mm - inset;  // within the marker, from its top-left
  const double v = y_cv - row * spec_.square_mm - inset;
  if (!(u >= 0 && v >= 0 && u < spec_.marker_mm && v < spec_.marker_mm)) return 1.0f;
  const int cells = marker_cells();
  const double cell_mm = spec_.marker_mm / cells;
  const int cell_c = std::min(static_cast<int>(u / cell_mm), cells - 1);
  const int cell_r = std::min(static_cast<int>(v / cell_mm), cells - 1);
  if (cell_c == 0 || cell_r == 0 || cell_c == cells - 1 || cell_r == cells - 1) return 0.0f;  // border
  const auto& bits = marker_bits_[static_cast<std::size_t>(id)];
  return bits[static_cast<std::size_t>((cell_r - 1) * marker_size_ + (cell_c - 1))] != 0 ? 1.0f : 0.0f;
}

}  // namespace camrig
