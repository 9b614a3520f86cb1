// The ChArUco calibration board as analytic geometry and appearance, in the paper's world frame.
//
// World frame (the paper's, and every camrig output's): origin at the OUTER LOWER-LEFT corner of the printed
// board held upright, x to the right along the bottom edge, y up the left edge, z = x × y towards the camera,
// millimetres. OpenCV's own board frame (since 4.6) is the top-left corner with y down and z into the board;
// WorldFromOpenCvBoard() is the one conversion between the two.
//
// Layout (OpenCV >= 4.6, "new" pattern): squares are indexed by row from the TOP and column from the left;
// square (row, col) is black when row % 2 == col % 2, so the top-left square is always black. Every white
// square holds a marker; marker ids count row by row from the top, left to right, from 0. Inner chessboard
// corner id = r * (squares_x - 1) + c sits at the lower-right corner of square (r, c) in OpenCV's frame.
// legacy_pattern (OpenCV < 4.6 boards; OpenCV 4.8+ `setLegacyPattern(true)`) differs only for an EVEN number
// of rows: there the top-left square is white (black when (row + 1) % 2 == col % 2). Odd-row boards are
// identical in every version.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "common/status.h"
#include "geometry/camera_model.h"

namespace camrig {

struct CharucoBoardSpec {
  int squares_x = 0, squares_y = 0;
  double square_mm = 0, marker_mm = 0;
  std::string dictionary = "DICT_5X5_100";
  bool legacy_pattern = false;
};

// The predefined OpenCV ArUco dictionary names camrig accepts ("DICT_4X4_50" .. "DICT_APRILTAG_36h11").
const std::vector<std::string>& KnownDictionaryNames();

class CharucoBoard {
 public:
  // Validates the spec (sizes, marker smaller than square, enough markers in the dictionary); an unknown
  // dictionary is an error naming it.
  static Expected<CharucoBoard> Create(const CharucoBoardSpec& spec);

  const CharucoBoardSpec& spec() const { return spec_; }
  double width_mm() const { return spec_.squares_x * spec_.square_mm; }
  double height_mm() const { return spec_.squares_y * spec_.square_mm; }

  // Printed reflectance at a world point (z ignored): 0 black .. 1 white; outside the board 1 (white margin).
  float IntensityAt(double x_mm, double y_mm) const;

  // Inner chessboard corners in the world frame, indexed by OpenCV's ChArUco corner id.
  const std::vector<Eigen::Vector3d>& CornersWorld() const { return corners_world_; }
  int num_corners() const { return static_cast<int>(corners_world_.size()); }

  // Squares by (row from the top, column from the left), as printed.
  bool IsBlackSquare(int row, int col) const;
  // Dictionary id of the marker in square (row, col), or -1 for a black square.
  int MarkerIdAt(int row, int col) const;
  int num_markers() const { return static_cast<int>(marker_bits_.size()); }
  // Marker cells per side including the one-cell black border (dictionary marker size + 2).
  int marker_cells() const { return marker_size_ + 2; }
  // Bits of marker `id` (row-major from the marker's top-left as printed, 1 = white), marker_size² values.
  const std::vector<std::uint8_t>& MarkerBits(int id) const {
    return marker_bits_[static_cast<std::size_t>(id)];
  }
  int marker_size() const { return marker_size_; }

  // x_world = WorldFromOpenCvBoard() * x_opencv_board (OpenCV >= 4.6 board frame: top-left, y down, z into
  // the board). The rotation is diag(1, -1, -1): a proper rotation, so poses convert by composition.
  Rigid3d WorldFromOpenCvBoard() const;

 private:
  CharucoBoard() = default;

  CharucoBoardSpec spec_;
  int marker_size_ = 0;
  std::vector<int> square_marker_;  // per square (row-major from the top): marker id or -1
  std::vector<std::vector<std::uint8_t>> marker_bits_;  // by marker id
  std::vector<Eigen::Vector3d> corners_world_;
};

// board.yaml: keys squares_x, squares_y, square_mm, marker_mm, dictionary, legacy_pattern (optional, false).
// Errors name file:line: key.
Expected<CharucoBoardSpec> ReadBoardYaml(const std::string& path);
Status WriteBoardYaml(const std::string& path, const CharucoBoardSpec& spec);

}  // namespace camrig
