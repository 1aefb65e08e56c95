#include <cmath>

#include "canvas.hpp"

namespace gait::plot::detail {

namespace {

void select_font(cairo_t* cr, double size, bool bold) {
  cairo_select_font_face(cr, kFontFamily, CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
}

void set_color(cairo_t* cr, const Color& c) { cairo_set_source_rgba(cr, c.r, c.g, c.b, c.a); }

}  // namespace

TextMeasurer::TextMeasurer()
    : surface_(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 1, 1)), cr_(cairo_create(surface_)) {}

TextMeasurer::~TextMeasurer() {
  cairo_destroy(cr_);
  cairo_surface_destroy(surface_);
}

double TextMeasurer::width(const std::string& text, double size, bool bold) const {
  select_font(cr_, size, bold);
  cairo_text_extents_t extents;
  cairo_text_extents(cr_, text.c_str(), &extents);
  return extents.x_advance;
}

double TextMeasurer::ascent(double size, bool bold) const {
  select_font(cr_, size, bold);
  cairo_font_extents_t extents;
  cairo_font_extents(cr_, &extents);
  return extents.ascent;
}

double TextMeasurer::descent(double size, bool bold) const {
  select_font(cr_, size, bold);
  cairo_font_extents_t extents;
  cairo_font_extents(cr_, &extents);
  return extents.descent;
}

double baseline_shift(const TextMeasurer& m, const TextStyle& style) {
  switch (style.valign) {
    case VAlign::top:
      return m.ascent(style.size, style.bold);
    case VAlign::middle:
      return 0.5 * (m.ascent(style.size, style.bold) - m.descent(style.size, style.bold));
    case VAlign::bottom:
      return -m.descent(style.size, style.bold);
    case VAlign::baseline:
      break;
  }
  return 0.0;
}

void CairoCanvas::polyline(const std::vector<Point>& points, const Color& color, double width, bool dashed) {
  if (points.size() < 2 || width <= 0.0) return;
  cairo_save(cr_);
  set_color(cr_, color);
  cairo_set_line_width(cr_, width);
  cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr_, CAIRO_LINE_CAP_ROUND);
  if (dashed) {
    const double pattern[2] = {5.0 * width / 1.5, 4.0 * width / 1.5};
    cairo_set_dash(cr_, pattern, 2, 0.0);
  }
  cairo_move_to(cr_, points[0].x, points[0].y);
  for (std::size_t i = 1; i < points.size(); ++i) cairo_line_to(cr_, points[i].x, points[i].y);
  cairo_stroke(cr_);
  cairo_restore(cr_);
}

void CairoCanvas::circle(Point centre, double radius, const Color& fill) {
  cairo_save(cr_);
  set_color(cr_, fill);
  cairo_arc(cr_, centre.x, centre.y, radius, 0.0, 2.0 * M_PI);
  cairo_fill(cr_);
  cairo_restore(cr_);
}

void CairoCanvas::rectangle(double x, double y, double w, double h, const Color* fill, const Color* stroke,
                            double stroke_width) {
  cairo_save(cr_);
  cairo_rectangle(cr_, x, y, w, h);
  if (fill) {
    set_color(cr_, *fill);
    if (stroke) cairo_fill_preserve(cr_);
    else cairo_fill(cr_);
  }
  if (stroke) {
    set_color(cr_, *stroke);
    cairo_set_line_width(cr_, stroke_width);
    cairo_stroke(cr_);
  }
  cairo_new_path(cr_);
  cairo_restore(cr_);
}

void CairoCanvas::text(Point at, const std::string& text, const TextStyle& style) {
  if (text.empty()) return;
  const double width = measurer_.width(text, style.size, style.bold);
  const double dx = style.halign == HAlign::left ? 0.0 : style.halign == HAlign::center ? -0.5 * width : -width;
  const double dy = baseline_shift(measurer_, style);
  cairo_save(cr_);
  select_font(cr_, style.size, style.bold);
  set_color(cr_, style.color);
  cairo_translate(cr_, at.x, at.y);
  cairo_rotate(cr_, style.rotation * M_PI / 180.0);
  cairo_move_to(cr_, dx, dy);
  cairo_show_text(cr_, text.c_str());
  cairo_new_path(cr_);
  cairo_restore(cr_);
}

void CairoCanvas::push_clip(double x, double y, double w, double h) {
  cairo_save(cr_);
  cairo_rectangle(cr_, x, y, w, h);
  cairo_clip(cr_);
}

void CairoCanvas::pop_clip() { cairo_restore(cr_); }

}  // namespace gait::plot::detail
