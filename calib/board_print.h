// `camrig-calib board`: board.yaml, an SVG that prints at exact physical size (width, height and viewBox in
// millimetres; every black square and marker cell an exact rectangle), a PDF of the same sheet on the chosen
// paper (cairo) and a PNG preview.
//
// The sheet carries what the user needs to print and hold the board right: a label (board spec, dictionary,
// square size, "print at 100 %"), a 100 mm scale bar to check with calipers, and the world frame's marks —
// the origin at the board's outer lower-left corner with x to the right and y up (README,
// board/charuco_board.h) and "this edge down" under the bottom edge. The marks are drawn in the white margin
// and the strip below it, never on the squares.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "board/charuco_board.h"
#include "common/status.h"

namespace camrig::calib {

struct PaperSize {
  std::string name;
  double width_mm = 0, height_mm = 0;  // portrait
};

// "A4", "A3", "letter" (case-insensitive); anything else is an error listing them.
Expected<PaperSize> PaperByName(const std::string& name);

// The marks around the board, in sheet millimetres (origin at the sheet's top-left, y down).
struct SheetMarks {
  struct Path {
    std::vector<Eigen::Vector2d> points;
    bool filled = false;    // filled polygon, else an open polyline
    double width_mm = 0.3;  // stroke width of a polyline
  };
  struct Text {
    Eigen::Vector2d at;  // baseline point
    double size_mm = 3;
    bool centred = false;
    bool bold = false;
    std::string text;
  };
  std::vector<Path> paths;
  std::vector<Text> texts;
};

// The drawing: board, margin, and the strip of marks below.
struct SheetLayout {
  double width_mm = 0, height_mm = 0;  // the whole drawing
  double board_left_mm = 0, board_top_mm = 0;
  SheetMarks marks;
};

SheetLayout LayoutSheet(const CharucoBoard& board, double margin_mm);

// The SVG document (the drawing's size; origin at its top-left).
std::string BoardSvg(const CharucoBoard& board, double margin_mm);

// Writes the PDF: one page of `paper` (portrait or landscape, whichever holds the drawing) with the drawing
// centred; when it fits neither, the page is the drawing's own size. *fits tells which.
Status WriteBoardPdf(const std::string& path, const CharucoBoard& board, double margin_mm,
                     const PaperSize& paper, bool* fits);

// Preview image (white margin included, no marks), sampled from CharucoBoard::IntensityAt at pixel centres.
cv::Mat BoardPreview(const CharucoBoard& board, double pixels_per_mm, double margin_mm);

struct BoardFiles {
  std::string yaml, svg, pdf, png;
  std::vector<std::string> warnings;  // even row count; too big for the paper; measure the printed pitch
};

// Writes DIR/board.yaml, DIR/board.svg, DIR/board.pdf and DIR/board.png (DIR is created).
Expected<BoardFiles> WriteBoardFiles(const std::string& dir, const CharucoBoardSpec& spec, double margin_mm,
                                     const PaperSize& paper);

}  // namespace camrig::calib
