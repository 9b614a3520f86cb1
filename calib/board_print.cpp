#include "calib/board_print.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "common/atomic_file.h"

namespace camrig::calib {
namespace {

std::string Mm(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4f", value);
  std::string text = buffer;
  text.erase(text.find_last_not_of('0') + 1);
  if (text.back() == '.') text.pop_back();
  return text;
}

void Rect(std::ostringstream& out, double x, double y, double w, double h, const char* fill) {
  out << "<rect x=\"" << Mm(x) << "\" y=\"" << Mm(y) << "\" width=\"" << Mm(w) << "\" height=\"" << Mm(h)
      << "\" fill=\"" << fill << "\"/>\n";
}

}  // namespace

std::string BoardSvg(const CharucoBoard& board, double margin_mm) {
  const CharucoBoardSpec& spec = board.spec();
  const double paper_w = board.width_mm() + 2 * margin_mm;
  const double paper_h = board.height_mm() + 2 * margin_mm;
  std::ostringstream out;
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<!-- camrig ChArUco board " << spec.squares_x << " x " << spec.squares_y << " squares of "
      << Mm(spec.square_mm) << " mm, markers " << Mm(spec.marker_mm) << " mm, " << spec.dictionary
      << (spec.legacy_pattern ? ", legacy pattern" : "")
      << ". Print at 100 % (no scaling), then measure the square pitch with calipers. -->\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << Mm(paper_w)
      << "mm\" height=\"" << Mm(paper_h) << "mm\" viewBox=\"0 0 " << Mm(paper_w) << " " << Mm(paper_h)
      << "\" shape-rendering=\"crispEdges\">\n";
  Rect(out, 0, 0, paper_w, paper_h, "#ffffff");
  const double inset = 0.5 * (spec.square_mm - spec.marker_mm);
  const int cells = board.marker_cells();
  const double cell = spec.marker_mm / cells;
  for (int row = 0; row < spec.squares_y; ++row) {
    for (int col = 0; col < spec.squares_x; ++col) {
      const double x = margin_mm + col * spec.square_mm;
      const double y = margin_mm + row * spec.square_mm;
      const int id = board.MarkerIdAt(row, col);
      if (id < 0) {
        Rect(out, x, y, spec.square_mm, spec.square_mm, "#000000");
        continue;
      }
      // The marker: black, then its white cells (bits = 1) inside the one-cell border.
      Rect(out, x + inset, y + inset, spec.marker_mm, spec.marker_mm, "#000000");
      const auto& bits = board.MarkerBits(id);
      for (int r = 0; r < board.marker_size(); ++r) {
        for (int c = 0; c < board.marker_size(); ++c) {
          if (bits[static_cast<std::size_t>(r * board.marker_size() + c)] == 0) continue;
          Rect(out, x + inset + (c + 1) * cell, y + inset + (r + 1) * cell, cell, cell, "#ffffff");
        }
      }
    }
  }
  out << "</svg>\n";
  return out.str();
}

cv::Mat BoardPreview(const CharucoBoard& board, double pixels_per_mm, double margin_mm) {
  const int width = static_cast<int>(std::lround((board.width_mm() + 2 * margin_mm) * pixels_per_mm));
  const int height = static_cast<int>(std::lround((board.height_mm() + 2 * margin_mm) * pixels_per_mm));
  cv::Mat image(height, width, CV_8UC1);
  for (int v = 0; v < height; ++v) {
    auto* row = image.ptr<std::uint8_t>(v);
    for (int u = 0; u < width; ++u) {
      // Image row 0 is the top of the paper: world y = board height + margin there.
      const double x = (u + 0.5) / pixels_per_mm - margin_mm;
      const double y = board.height_mm() + margin_mm - (v + 0.5) / pixels_per_mm;
      row[u] = static_cast<std::uint8_t>(std::lround(255.0f * board.IntensityAt(x, y)));
    }
  }
  return image;
}

Expected<BoardFiles> WriteBoardFiles(const std::string& dir, const CharucoBoardSpec& spec, double margin_mm) {
  if (!(margin_mm >= 0 && margin_mm <= 1000)) {
    return Error(Errc::kInvalidArgument,
                 "--margin-mm must be in [0, 1000], got " + std::to_string(margin_mm));
  }
  CAMRIG_ASSIGN_OR_RETURN(const CharucoBoard board, CharucoBoard::Create(spec));
  CAMRIG_RETURN_IF_ERROR(MakeDirectories(dir));
  BoardFiles files;
  files.yaml = dir + "/board.yaml";
  files.svg = dir + "/board.svg";
  files.png = dir + "/board.png";
  CAMRIG_RETURN_IF_ERROR(WriteBoardYaml(files.yaml, spec));
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(files.svg, BoardSvg(board, margin_mm)));
  // Preview: ~2000 px on the long side, at least 1 px per marker cell.
  const double long_side_mm = std::max(board.width_mm(), board.height_mm()) + 2 * margin_mm;
  const double pixels_per_mm = std::max(2000.0 / long_side_mm, 1.0 / (spec.marker_mm / board.marker_cells()));
  std::vector<std::uint8_t> png;
  try {
    if (!cv::imencode(".png", BoardPreview(board, pixels_per_mm, margin_mm), png)) {
      return Error(Errc::kInternal, "encoding " + files.png);
    }
  } catch (const cv::Exception& e) {
    return Error(Errc::kInternal, "encoding " + files.png + ": " + e.what());
  }
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(files.png, png.data(), png.size()));
  if (spec.squares_y % 2 == 0) {
    files.warnings.push_back(
        "the board has an even number of rows (" + std::to_string(spec.squares_y) +
        "): OpenCV changed the layout of such boards in 4.6 (legacy_pattern: " +
        (spec.legacy_pattern ? "true" : "false") +
        " here), so software of another version may not detect it; prefer an odd number of rows");
  }
  files.warnings.push_back(
      "print " + files.svg +
      " at 100 % scale, measure the printed square pitch with calipers (over several squares) "
      "and put it in square_mm of " +
      files.yaml);
  return files;
}

}  // namespace camrig::calib
