// Does board.yaml describe the board in the photos? Checked from the detected marker ids BEFORE any solve:
// a wrong squares_x / squares_y / legacy_pattern puts the markers at the wrong squares, so the corners are
// interpolated in the wrong places and the solver fails in ways that say nothing about the board.
//
// Every layout is tried (squares_x 3..40, top-left square black or white): the marker corners' positions
// on that layout are fitted to the image by a homography, and the fit error is measured in units of the
// marker side in the image. The printed layout fits to a few hundredths of a marker (lens distortion
// included); a wrong one misses by a large fraction of it. squares_y is bounded below by the highest id seen.
// When no marker of the board's dictionary is found at all, the other dictionaries are tried.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "board/charuco_board.h"
#include "calib/charuco_detection.h"
#include "common/status.h"

namespace cv {
class Mat;
}

namespace camrig::calib {

struct LayoutFit {
  int squares_x = 0;
  bool top_left_white = false;  // legacy pattern with an even number of rows
  int min_squares_y = 0;        // rows needed for the highest marker id seen
  double error_markers = 0;     // median over views of the RMS fit error / marker side
};

struct BoardCheck {
  bool mismatch = false;
  std::string message;   // what was expected, what was seen, and what to check (empty when consistent)
  int views_judged = 0;  // views with enough markers to judge the layout
  std::optional<LayoutFit> configured, best;
};

// Judges the layout from the sightings of the views (one per image; views with fewer than 4 markers are
// not used). No view to judge from: no mismatch.
BoardCheck CheckBoardLayout(const CharucoBoard& board, const std::vector<MarkerSightings>& views);

// When the board's dictionary finds no marker in `image`: the dictionaries that do, as a hint ("DICT_4X4_50
// finds 17 markers (ids 0..16)"); empty when none does.
std::string SuggestDictionary(const cv::Mat& image, const CharucoBoard& board);

}  // namespace camrig::calib
