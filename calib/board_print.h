// `camrig-calib board`: board.yaml, an SVG that prints at exact physical size (width, height and viewBox in
// millimetres; every black square and marker cell an exact rectangle) and a PNG preview.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "board/charuco_board.h"
#include "common/status.h"

namespace camrig::calib {

struct BoardFiles {
  std::string yaml, svg, png;
  std::vector<std::string> warnings;  // even row count; measure the printed pitch
};

// The SVG document: the board with a white margin of margin_mm, origin of the drawing at the top-left of the
// paper, as printed.
std::string BoardSvg(const CharucoBoard& board, double margin_mm);

// Preview image (white margin included), sampled from CharucoBoard::IntensityAt at pixel centres.
cv::Mat BoardPreview(const CharucoBoard& board, double pixels_per_mm, double margin_mm);

// Writes DIR/board.yaml, DIR/board.svg and DIR/board.png (DIR is created).
Expected<BoardFiles> WriteBoardFiles(const std::string& dir, const CharucoBoardSpec& spec, double margin_mm);

}  // namespace camrig::calib
