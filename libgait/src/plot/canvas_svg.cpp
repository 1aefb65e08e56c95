#include <cstdio>

#include "canvas.hpp"

namespace gait::plot::detail {

namespace {

std::string escape_xml(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2f", value);
  return buffer;
}

std::string rgb(const Color& c) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "rgb(%d,%d,%d)", static_cast<int>(c.r * 255.0 + 0.5),
                static_cast<int>(c.g * 255.0 + 0.5), static_cast<int>(c.b * 255.0 + 0.5));
  return buffer;
}

std::string opacity(const char* attribute, const Color& c) {
  return c.a < 1.0 ? std::string(" ") + attribute + "=\"" + number(c.a) + "\"" : std::string();
}

}  // namespace

SvgCanvas::SvgCanvas(int width, int height, const TextMeasurer& measurer)
    : width_(width), height_(height), measurer_(measurer) {}

void SvgCanvas::polyline(const std::vector<Point>& points, const Color& color, double width, bool dashed) {
  if (points.size() < 2 || width <= 0.0) return;
  body_ << "<polyline fill=\"none\" stroke=\"" << rgb(color) << "\"" << opacity("stroke-opacity", color)
        << " stroke-width=\"" << number(width) << "\" stroke-linejoin=\"round\" stroke-linecap=\"round\"";
  if (dashed) body_ << " stroke-dasharray=\"" << number(5.0 * width / 1.5) << " " << number(4.0 * width / 1.5) << "\"";
  body_ << " points=\"";
  for (std::size_t i = 0; i < points.size(); ++i) body_ << (i ? " " : "") << number(points[i].x) << "," << number(points[i].y);
  body_ << "\"/>\n";
}

void SvgCanvas::circle(Point centre, double radius, const Color& fill) {
  body_ << "<circle cx=\"" << number(centre.x) << "\" cy=\"" << number(centre.y) << "\" r=\"" << number(radius)
        << "\" fill=\"" << rgb(fill) << "\"" << opacity("fill-opacity", fill) << "/>\n";
}

void SvgCanvas::rectangle(double x, double y, double w, double h, const Color* fill, const Color* stroke,
                          double stroke_width) {
  body_ << "<rect x=\"" << number(x) << "\" y=\"" << number(y) << "\" width=\"" << number(w) << "\" height=\""
        << number(h) << "\"";
  if (fill) body_ << " fill=\"" << rgb(*fill) << "\"" << opacity("fill-opacity", *fill);
  else body_ << " fill=\"none\"";
  if (stroke) body_ << " stroke=\"" << rgb(*stroke) << "\"" << opacity("stroke-opacity", *stroke)
                    << " stroke-width=\"" << number(stroke_width) << "\"";
  body_ << "/>\n";
}

void SvgCanvas::text(Point at, const std::string& text, const TextStyle& style) {
  if (text.empty()) return;
  const char* anchor = style.halign == HAlign::left ? "start" : style.halign == HAlign::center ? "middle" : "end";
  body_ << "<text x=\"0\" y=\"" << number(baseline_shift(measurer_, style)) << "\" transform=\"translate("
        << number(at.x) << " " << number(at.y) << ")";
  if (style.rotation != 0.0) body_ << " rotate(" << number(style.rotation) << ")";
  body_ << "\" font-size=\"" << number(style.size) << "\" text-anchor=\"" << anchor << "\" fill=\""
        << rgb(style.color) << "\"" << opacity("fill-opacity", style.color);
  if (style.bold) body_ << " font-weight=\"bold\"";
  body_ << ">" << escape_xml(text) << "</text>\n";
}

void SvgCanvas::push_clip(double x, double y, double w, double h) {
  const int id = clip_count_++;
  body_ << "<clipPath id=\"clip" << id << "\"><rect x=\"" << number(x) << "\" y=\"" << number(y) << "\" width=\""
        << number(w) << "\" height=\"" << number(h) << "\"/></clipPath>\n<g clip-path=\"url(#clip" << id << ")\">\n";
  ++open_groups_;
}

void SvgCanvas::pop_clip() {
  if (open_groups_ == 0) return;
  body_ << "</g>\n";
  --open_groups_;
}

std::string SvgCanvas::finish() {
  while (open_groups_ > 0) pop_clip();
  std::ostringstream doc;
  doc << "<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"no\"?>\n"
      << "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"" << width_ << "\" height=\"" << height_
      << "\" viewBox=\"0 0 " << width_ << " " << height_ << "\" font-family=\"" << kFontFamily
      << ", Verdana, sans-serif\">\n"
      << "<rect x=\"0\" y=\"0\" width=\"" << width_ << "\" height=\"" << height_ << "\" fill=\"rgb(255,255,255)\"/>\n"
      << body_.str() << "</svg>\n";
  return doc.str();
}

}  // namespace gait::plot::detail
