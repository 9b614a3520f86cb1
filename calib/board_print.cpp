#include "calib/board_print.h"

#include <cairo-pdf.h>
#include <cairo.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "common/atomic_file.h"

namespace camrig::calib {
namespace {

constexpr double kPointsPerMm = 72.0 / 25.4;
constexpr double kPrinterMarginMm = 5;    // what most printers cannot print at each paper edge
constexpr double kStripMm = 28;           // the strip of marks below the board's margin
constexpr double kMinSheetWidthMm = 150;  // the label's width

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

std::string XmlEscaped(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// Every black square, every marker's black square and every white marker cell on top of it, in painting
// order.
template <typename Paint>
void ForEachBoardRect(const CharucoBoard& board, double left, double top, Paint paint) {
  const CharucoBoardSpec& spec = board.spec();
  const double inset = 0.5 * (spec.square_mm - spec.marker_mm);
  const double cell = spec.marker_mm / board.marker_cells();
  for (int row = 0; row < spec.squares_y; ++row) {
    for (int col = 0; col < spec.squares_x; ++col) {
      const double x = left + col * spec.square_mm;
      const double y = top + row * spec.square_mm;
      const int id = board.MarkerIdAt(row, col);
      if (id < 0) {
        paint(x, y, spec.square_mm, spec.square_mm, true);
        continue;
      }
      paint(x + inset, y + inset, spec.marker_mm, spec.marker_mm, true);
      const auto& bits = board.MarkerBits(id);
      for (int r = 0; r < board.marker_size(); ++r) {
        for (int c = 0; c < board.marker_size(); ++c) {
          if (bits[static_cast<std::size_t>(r * board.marker_size() + c)] == 0) continue;
          paint(x + inset + (c + 1) * cell, y + inset + (r + 1) * cell, cell, cell, false);
        }
      }
    }
  }
}

void Arrow(SheetMarks* marks, Eigen::Vector2d from, Eigen::Vector2d to) {
  marks->paths.push_back({{from, to}, false, 0.35});
  const Eigen::Vector2d dir = (to - from).normalized();
  const Eigen::Vector2d side(-dir.y(), dir.x());
  marks->paths.push_back({{to + 1.2 * dir, to - 1.5 * dir + 1.0 * side, to - 1.5 * dir - 1.0 * side}, true});
}

std::string SpecText(const CharucoBoardSpec& spec) {
  return "camrig ChArUco board: " + std::to_string(spec.squares_x) + " x " + std::to_string(spec.squares_y) +
         " squares, square " + Mm(spec.square_mm) + " mm, marker " + Mm(spec.marker_mm) + " mm, " +
         spec.dictionary + (spec.legacy_pattern ? ", legacy pattern" : "");
}

}  // namespace

Expected<PaperSize> PaperByName(const std::string& name) {
  std::string lower = name;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  if (lower == "a4") return PaperSize{"A4", 210, 297};
  if (lower == "a3") return PaperSize{"A3", 297, 420};
  if (lower == "letter") return PaperSize{"letter", 215.9, 279.4};
  return Error(Errc::kInvalidArgument, "--paper: unknown paper size '" + name + "' (A4, A3 or letter)");
}

SheetLayout LayoutSheet(const CharucoBoard& board, double margin_mm) {
  SheetLayout sheet;
  const double w = board.width_mm(), h = board.height_mm();
  sheet.width_mm = std::max(w + 2 * margin_mm, kMinSheetWidthMm);
  sheet.height_mm = h + 2 * margin_mm + kStripMm;
  sheet.board_left_mm = (sheet.width_mm - w) / 2;
  sheet.board_top_mm = margin_mm;
  SheetMarks& marks = sheet.marks;
  // The world frame at the board's outer lower-left corner: x along the bottom edge, y up the left edge,
  // drawn just outside the board so that the squares stay clean.
  const Eigen::Vector2d origin(sheet.board_left_mm, sheet.board_top_mm + h);
  const double offset = std::min(4.0, 0.45 * margin_mm);
  if (offset >= 1.5) {
    const double length = std::min(30.0, w / 3);
    const Eigen::Vector2d corner = origin + Eigen::Vector2d(-offset, offset);
    marks.paths.push_back(
        {{corner + Eigen::Vector2d(0, -length), corner, corner + Eigen::Vector2d(length, 0)}, false, 0.2});
    Arrow(&marks, origin + Eigen::Vector2d(0, offset), origin + Eigen::Vector2d(length, offset));
    Arrow(&marks, origin + Eigen::Vector2d(-offset, 0), origin + Eigen::Vector2d(-offset, -length));
    const double size = std::min(3.0, 0.9 * offset);
    marks.texts.push_back(
        {origin + Eigen::Vector2d(length + 2.5, offset + size / 3), size, false, true, "x"});
    marks.texts.push_back(
        {origin + Eigen::Vector2d(-offset - size / 3, -length - 2.5), size, false, true, "y"});
  }
  // The strip: "this edge down", the scale bar, the label.
  const double strip = h + 2 * margin_mm;
  const double centre = sheet.width_mm / 2;
  marks.texts.push_back({{centre, strip + 5}, 3.5, true, true, "THIS EDGE DOWN (world y = 0)"});
  for (double dx : {-58.0, 58.0}) {  // beside the text (~100 mm wide)
    const Eigen::Vector2d tip(centre + dx, strip + 5);
    marks.paths.push_back({{tip, tip + Eigen::Vector2d(-2, -3), tip + Eigen::Vector2d(2, -3)}, true});
  }
  const double bar = 100, bar_left = (sheet.width_mm - bar) / 2, bar_y = strip + 13;
  marks.paths.push_back({{{bar_left, bar_y}, {bar_left + bar, bar_y}}, false, 0.3});
  for (int mm = 0; mm <= 100; ++mm) {
    const double tick = mm % 10 == 0 ? 3.0 : (mm < 10 ? 1.5 : 0.0);
    if (tick == 0) continue;
    marks.paths.push_back({{{bar_left + mm, bar_y}, {bar_left + mm, bar_y - tick}}, false, 0.15});
  }
  marks.texts.push_back({{bar_left, bar_y + 3.2}, 2.5, true, false, "0"});
  marks.texts.push_back({{bar_left + 50, bar_y + 3.2}, 2.5, true, false, "50"});
  marks.texts.push_back({{bar_left + 100, bar_y + 3.2}, 2.5, true, false, "100 mm"});
  marks.texts.push_back({{centre, strip + 21.5}, 2.2, true, false, SpecText(board.spec())});
  const std::string print_note = "PRINT AT 100 % (no \"fit to page\"): the scale bar must measure 100.0 mm";
  marks.texts.push_back({{centre, strip + 25.5}, 2.2, true, true, print_note});
  return sheet;
}

std::string BoardSvg(const CharucoBoard& board, double margin_mm) {
  const CharucoBoardSpec& spec = board.spec();
  const SheetLayout sheet = LayoutSheet(board, margin_mm);
  std::ostringstream out;
  out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      << "<!-- " << XmlEscaped(SpecText(spec))
      << ". Print at 100 % (no scaling), then measure the square pitch with calipers. -->\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << Mm(sheet.width_mm)
      << "mm\" height=\"" << Mm(sheet.height_mm) << "mm\" viewBox=\"0 0 " << Mm(sheet.width_mm) << " "
      << Mm(sheet.height_mm) << "\" shape-rendering=\"crispEdges\">\n";
  Rect(out, 0, 0, sheet.width_mm, sheet.height_mm, "#ffffff");
  ForEachBoardRect(board, sheet.board_left_mm, sheet.board_top_mm,
                   [&](double x, double y, double w, double h, bool black) {
                     Rect(out, x, y, w, h, black ? "#000000" : "#ffffff");
                   });
  for (const auto& path : sheet.marks.paths) {
    out << (path.filled ? "<polygon" : "<polyline") << " points=\"";
    for (const auto& p : path.points) out << Mm(p.x()) << "," << Mm(p.y()) << " ";
    if (path.filled) {
      out << "\" fill=\"#000000\"/>\n";
    } else {
      out << "\" fill=\"none\" stroke=\"#000000\" stroke-width=\"" << Mm(path.width_mm) << "\"/>\n";
    }
  }
  for (const auto& text : sheet.marks.texts) {
    out << "<text x=\"" << Mm(text.at.x()) << "\" y=\"" << Mm(text.at.y()) << "\" font-family=\"sans-serif\""
        << " font-size=\"" << Mm(text.size_mm) << "\"" << (text.bold ? " font-weight=\"bold\"" : "")
        << (text.centred ? " text-anchor=\"middle\"" : "") << ">" << XmlEscaped(text.text) << "</text>\n";
  }
  out << "</svg>\n";
  return out.str();
}

Status WriteBoardPdf(const std::string& path, const CharucoBoard& board, double margin_mm,
                     const PaperSize& paper, bool* fits) {
  const SheetLayout sheet = LayoutSheet(board, margin_mm);
  const auto holds = [&](double page_w, double page_h) {
    return sheet.width_mm <= page_w - 2 * kPrinterMarginMm &&
           sheet.height_mm <= page_h - 2 * kPrinterMarginMm;
  };
  double page_w = sheet.width_mm, page_h = sheet.height_mm;
  *fits = true;
  if (holds(paper.width_mm, paper.height_mm)) {
    page_w = paper.width_mm;
    page_h = paper.height_mm;
  } else if (holds(paper.height_mm, paper.width_mm)) {
    page_w = paper.height_mm;
    page_h = paper.width_mm;
  } else {
    *fits = false;
  }
  std::string bytes;
  const auto write = [](void* closure, const unsigned char* data, unsigned int length) {
    static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
    return CAIRO_STATUS_SUCCESS;
  };
  cairo_surface_t* surface =
      cairo_pdf_surface_create_for_stream(write, &bytes, page_w * kPointsPerMm, page_h * kPointsPerMm);
  cairo_t* cr = cairo_create(surface);
  cairo_scale(cr, kPointsPerMm, kPointsPerMm);  // user units: mm
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_translate(cr, (page_w - sheet.width_mm) / 2, (page_h - sheet.height_mm) / 2);
  cairo_set_antialias(cr, CAIRO_ANTIALIAS_NONE);
  ForEachBoardRect(board, sheet.board_left_mm, sheet.board_top_mm,
                   [&](double x, double y, double w, double h, bool black) {
                     cairo_set_source_rgb(cr, black ? 0 : 1, black ? 0 : 1, black ? 0 : 1);
                     cairo_rectangle(cr, x, y, w, h);
                     cairo_fill(cr);
                   });
  cairo_set_antialias(cr, CAIRO_ANTIALIAS_DEFAULT);
  cairo_set_source_rgb(cr, 0, 0, 0);
  for (const auto& mark : sheet.marks.paths) {
    cairo_move_to(cr, mark.points[0].x(), mark.points[0].y());
    for (std::size_t i = 1; i < mark.points.size(); ++i)
      cairo_line_to(cr, mark.points[i].x(), mark.points[i].y());
    if (mark.filled) {
      cairo_close_path(cr);
      cairo_fill(cr);
    } else {
      cairo_set_line_width(cr, mark.width_mm);
      cairo_stroke(cr);
    }
  }
  for (const auto& text : sheet.marks.texts) {
    cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL,
                           text.bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, text.size_mm * 1.4);  // cap height ~0.7 em: the text is size_mm tall
    cairo_text_extents_t extents;
    cairo_text_extents(cr, text.text.c_str(), &extents);
    const double x = text.centred ? text.at.x() - extents.x_bearing - extents.width / 2 : text.at.x();
    cairo_move_to(cr, x, text.at.y());
    cairo_show_text(cr, text.text.c_str());
  }
  cairo_destroy(cr);
  cairo_surface_finish(surface);
  const cairo_status_t status = cairo_surface_status(surface);
  cairo_surface_destroy(surface);
  if (status != CAIRO_STATUS_SUCCESS) {
    return Error(Errc::kInternal, path + ": cairo: " + cairo_status_to_string(status));
  }
  return WriteFileAtomic(path, bytes);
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

Expected<BoardFiles> WriteBoardFiles(const std::string& dir, const CharucoBoardSpec& spec, double margin_mm,
                                     const PaperSize& paper) {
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
  files.pdf = dir + "/board.pdf";
  CAMRIG_RETURN_IF_ERROR(WriteBoardYaml(files.yaml, spec));
  CAMRIG_RETURN_IF_ERROR(WriteFileAtomic(files.svg, BoardSvg(board, margin_mm)));
  bool fits = true;
  CAMRIG_RETURN_IF_ERROR(WriteBoardPdf(files.pdf, board, margin_mm, paper, &fits));
  if (!fits) {
    const SheetLayout sheet = LayoutSheet(board, margin_mm);
    files.warnings.push_back("the sheet (" + Mm(sheet.width_mm) + " x " + Mm(sheet.height_mm) +
                             " mm with margin and marks) does not fit on " + paper.name + " (" +
                             Mm(paper.width_mm) + " x " + Mm(paper.height_mm) + " mm less " +
                             Mm(kPrinterMarginMm) +
                             " mm printer margins, either way round): choose a larger "
                             "--paper, fewer or smaller squares; the PDF page is the sheet's own size");
  }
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
      "print " + files.pdf + " (or " + files.svg + ")" +
      " at 100 % scale, measure the printed square pitch with calipers (over several squares) "
      "and put it in square_mm of " +
      files.yaml);
  return files;
}

}  // namespace camrig::calib
