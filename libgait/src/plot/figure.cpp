#include "gait/plot/figure.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "canvas.hpp"
#include "gait/errors.hpp"
#include "gait/io/atomic_file.hpp"

namespace gait::plot {

using detail::Canvas;
using detail::HAlign;
using detail::Point;
using detail::TextMeasurer;
using detail::TextStyle;
using detail::VAlign;

Color palette(std::size_t index) {
  // Okabe & Ito, "Color universal design" (2008): distinguishable with common colour-vision deficiencies.
  static constexpr double colors[8][3] = {{0.000, 0.447, 0.698}, {0.835, 0.369, 0.000}, {0.000, 0.620, 0.451},
                                          {0.800, 0.475, 0.655}, {0.902, 0.624, 0.000}, {0.337, 0.706, 0.914},
                                          {0.941, 0.894, 0.259}, {0.000, 0.000, 0.000}};
  const auto& c = colors[index % 8];
  return {c[0], c[1], c[2], 1.0};
}

std::vector<double> nice_ticks(double lo, double hi, int max_ticks) {
  if (!(lo < hi) || !std::isfinite(lo) || !std::isfinite(hi) || max_ticks < 2)
    throw std::invalid_argument("nice_ticks needs finite lo < hi and max_ticks >= 2");
  const auto count_for = [&](double step) {
    return std::floor(hi / step + 1e-9) - std::ceil(lo / step - 1e-9) + 1.0;
  };
  int exponent = static_cast<int>(std::floor(std::log10((hi - lo) / max_ticks))) - 1;
  double step = 0.0;
  for (bool found = false; !found; ++exponent) {
    for (double mantissa : {1.0, 2.0, 5.0}) {
      const double candidate = mantissa * std::pow(10.0, exponent);
      if (count_for(candidate) <= max_ticks) {
        step = candidate;
        found = true;
        break;
      }
    }
  }
  std::vector<double> ticks;
  const double first = std::ceil(lo / step - 1e-9), last = std::floor(hi / step + 1e-9);
  for (double i = first; i <= last; i += 1.0) {
    double value = i * step;
    if (std::abs(value) < 1e-12 * step) value = 0.0;
    ticks.push_back(value);
  }
  return ticks;
}

namespace {

constexpr double kTickFont = 11.0, kLabelFont = 12.0, kTitleFont = 13.0, kFigureTitleFont = 15.0;
constexpr double kTickLength = 5.0;
const Color kAxisColor{0.15, 0.15, 0.15, 1.0};
const Color kGridColor{0.88, 0.88, 0.88, 1.0};
const Color kWhite{1.0, 1.0, 1.0, 1.0};

struct Range {
  double lo, hi;
  double span() const { return hi - lo; }
};

Range data_range(const Axes& axes, bool x_axis) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& series : axes.series)
    for (double v : x_axis ? series.x : series.y)
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  if (!std::isfinite(lo)) return {0.0, 1.0};
  if (hi - lo <= 1e-12 * std::max(1.0, std::abs(lo))) {
    const double half = lo == 0.0 ? 1.0 : 0.1 * std::abs(lo);
    return {lo - half, hi + half};
  }
  const double pad = 0.04 * (hi - lo);
  return {lo - pad, hi + pad};
}

double text_height(const TextMeasurer& m, double size) { return m.ascent(size, false) + m.descent(size, false); }

std::string tick_label(double value, double step) {
  char buffer[48];
  if (std::abs(value) >= 1e6 || (step < 1e-5 && value != 0.0)) {
    std::snprintf(buffer, sizeof buffer, "%.3g", value);
  } else {
    const int decimals = std::clamp(static_cast<int>(-std::floor(std::log10(step) + 1e-9)), 0, 10);
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  }
  std::string text(buffer);
  if (text.find_first_not_of("-0.") == std::string::npos) return std::string(1, '0');  // no "-0.00"
  return text;
}

double step_of(const std::vector<double>& ticks, const Range& range) {
  return ticks.size() >= 2 ? ticks[1] - ticks[0] : std::max(range.span(), 1e-300);
}

std::vector<double> ticks_for(const Range& r, double length_px, double px_per_tick) {
  const int count = std::max(2, static_cast<int>(length_px / px_per_tick));
  return nice_ticks(r.lo, r.hi, count);
}

/// Splits a series into drawable pieces at non-finite values.
std::vector<std::vector<Point>> pieces(const Series& series, const auto& to_screen) {
  std::vector<std::vector<Point>> result(1);
  for (std::size_t i = 0; i < series.x.size(); ++i) {
    if (!std::isfinite(series.x[i]) || !std::isfinite(series.y[i])) {
      if (!result.back().empty()) result.emplace_back();
      continue;
    }
    result.back().push_back(to_screen(series.x[i], series.y[i]));
  }
  return result;
}

void draw_marker(Canvas& canvas, Marker marker, Point p, double size, const Color& color) {
  switch (marker) {
    case Marker::none:
      return;
    case Marker::circle:
      canvas.circle(p, size, color);
      return;
    case Marker::square:
      canvas.rectangle(p.x - size, p.y - size, 2.0 * size, 2.0 * size, &color, nullptr, 0.0);
      return;
    case Marker::cross:
      canvas.polyline({{p.x - size, p.y - size}, {p.x + size, p.y + size}}, color, 1.6, false);
      canvas.polyline({{p.x - size, p.y + size}, {p.x + size, p.y - size}}, color, 1.6, false);
      return;
  }
}

struct Box {
  double x, y, w, h;
};

void draw_legend(Canvas& canvas, const TextMeasurer& m, const Axes& axes, const Box& plot,
                 const std::vector<Point>& screen_points) {
  std::vector<const Series*> entries;
  for (const auto& series : axes.series)
    if (!series.label.empty()) entries.push_back(&series);
  if (!axes.legend || entries.empty()) return;
  const double row = 1.35 * kTickFont, sample = 24.0, pad = 6.0;
  double label_width = 0.0;
  for (const auto* s : entries) label_width = std::max(label_width, m.width(s->label, kTickFont, false));
  const double w = pad + sample + pad + label_width + pad, h = pad + row * static_cast<double>(entries.size()) + pad;
  // The corner that hides the fewest data points.
  const Box corners[4] = {{plot.x + plot.w - w - 6, plot.y + 6, w, h},
                          {plot.x + 6, plot.y + 6, w, h},
                          {plot.x + plot.w - w - 6, plot.y + plot.h - h - 6, w, h},
                          {plot.x + 6, plot.y + plot.h - h - 6, w, h}};
  int best = 0;
  std::size_t fewest = std::numeric_limits<std::size_t>::max();
  for (int c = 0; c < 4; ++c) {
    std::size_t covered = 0;
    for (const Point& p : screen_points)
      if (p.x >= corners[c].x && p.x <= corners[c].x + w && p.y >= corners[c].y && p.y <= corners[c].y + h) ++covered;
    if (covered < fewest) {
      fewest = covered;
      best = c;
    }
  }
  const Box& box = corners[best];
  const Color fill{1.0, 1.0, 1.0, 0.88}, stroke{0.6, 0.6, 0.6, 1.0};
  canvas.rectangle(box.x, box.y, box.w, box.h, &fill, &stroke, 0.8);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const Series& s = *entries[i];
    const double cy = box.y + pad + row * (static_cast<double>(i) + 0.5);
    if (s.line_width > 0.0)
      canvas.polyline({{box.x + pad, cy}, {box.x + pad + sample, cy}}, s.color, s.line_width, s.dashed);
    draw_marker(canvas, s.marker, {box.x + pad + 0.5 * sample, cy}, s.marker_size, s.color);
    TextStyle style{kTickFont, false, HAlign::left, VAlign::middle, 0.0, kAxisColor};
    canvas.text({box.x + pad + sample + pad, cy}, s.label, style);
  }
}

void draw_axes(Canvas& canvas, const TextMeasurer& m, const Axes& axes, const Box& cell) {
  const double tick_h = text_height(m, kTickFont), label_h = text_height(m, kLabelFont);
  const double top = cell.y + (axes.title.empty() ? 12.0 : 8.0 + text_height(m, kTitleFont) + 6.0);
  const double bottom = cell.y + cell.h - (6.0 + (axes.x_label.empty() ? 0.0 : label_h + 4.0) + tick_h + 4.0 + kTickLength);
  const double right = cell.x + cell.w - 16.0;
  Range xr = axes.x_limits ? Range{axes.x_limits->first, axes.x_limits->second} : data_range(axes, true);
  Range yr = axes.y_limits ? Range{axes.y_limits->first, axes.y_limits->second} : data_range(axes, false);
  if (!(xr.lo < xr.hi)) xr = {xr.lo - 1.0, xr.lo + 1.0};
  if (!(yr.lo < yr.hi)) yr = {yr.lo - 1.0, yr.lo + 1.0};
  const Range x_data = xr, y_data = yr;

  // The left margin depends on the y tick labels, which depend on the range, which (with equal
  // aspect) depends on the plot width: two passes settle it.
  double left = cell.x + 60.0;
  std::vector<double> xticks, yticks;
  for (int pass = 0; pass < 2; ++pass) {
    const double w = right - left, h = bottom - top;
    xr = x_data;
    yr = y_data;
    if (axes.equal_aspect) {
      const double scale = std::min(w / xr.span(), h / yr.span());
      const double half_x = 0.5 * w / scale, half_y = 0.5 * h / scale;
      const double cx = 0.5 * (xr.lo + xr.hi), cy = 0.5 * (yr.lo + yr.hi);
      xr = {cx - half_x, cx + half_x};
      yr = {cy - half_y, cy + half_y};
    }
    xticks = ticks_for(xr, w, 85.0);
    yticks = ticks_for(yr, h, 45.0);
    double widest = 0.0;
    for (double v : yticks) widest = std::max(widest, m.width(tick_label(v, step_of(yticks, yr)), kTickFont, false));
    left = cell.x + 8.0 + (axes.y_label.empty() ? 0.0 : label_h + 6.0) + widest + 4.0 + kTickLength;
  }
  const Box plot{left, top, right - left, bottom - top};
  const auto to_screen = [&](double x, double y) {
    return Point{plot.x + (x - xr.lo) / xr.span() * plot.w, plot.y + plot.h - (y - yr.lo) / yr.span() * plot.h};
  };

  canvas.rectangle(plot.x, plot.y, plot.w, plot.h, &kWhite, nullptr, 0.0);
  for (double v : xticks) {
    const double x = to_screen(v, yr.lo).x;
    canvas.polyline({{x, plot.y}, {x, plot.y + plot.h}}, kGridColor, 0.8, false);
    canvas.polyline({{x, plot.y + plot.h}, {x, plot.y + plot.h + kTickLength}}, kAxisColor, 1.0, false);
    canvas.text({x, plot.y + plot.h + kTickLength + 3.0}, tick_label(v, step_of(xticks, xr)),
                {kTickFont, false, HAlign::center, VAlign::top, 0.0, kAxisColor});
  }
  for (double v : yticks) {
    const double y = to_screen(xr.lo, v).y;
    canvas.polyline({{plot.x, y}, {plot.x + plot.w, y}}, kGridColor, 0.8, false);
    canvas.polyline({{plot.x - kTickLength, y}, {plot.x, y}}, kAxisColor, 1.0, false);
    canvas.text({plot.x - kTickLength - 3.0, y}, tick_label(v, step_of(yticks, yr)),
                {kTickFont, false, HAlign::right, VAlign::middle, 0.0, kAxisColor});
  }

  std::vector<Point> all_points;
  canvas.push_clip(plot.x, plot.y, plot.w, plot.h);
  for (const auto& series : axes.series) {
    for (const auto& piece : pieces(series, to_screen)) {
      if (series.line_width > 0.0) canvas.polyline(piece, series.color, series.line_width, series.dashed);
      for (const Point& p : piece) {
        draw_marker(canvas, series.marker, p, series.marker_size, series.color);
        all_points.push_back(p);
      }
    }
  }
  canvas.pop_clip();
  canvas.rectangle(plot.x, plot.y, plot.w, plot.h, nullptr, &kAxisColor, 1.0);

  if (!axes.x_label.empty())
    canvas.text({plot.x + 0.5 * plot.w, cell.y + cell.h - 6.0}, axes.x_label,
                {kLabelFont, false, HAlign::center, VAlign::bottom, 0.0, kAxisColor});
  if (!axes.y_label.empty())
    canvas.text({cell.x + 8.0, plot.y + 0.5 * plot.h}, axes.y_label,
                {kLabelFont, false, HAlign::center, VAlign::top, -90.0, kAxisColor});
  if (!axes.title.empty())
    canvas.text({plot.x + 0.5 * plot.w, plot.y - 6.0}, axes.title,
                {kTitleFont, true, HAlign::center, VAlign::bottom, 0.0, kAxisColor});
  draw_legend(canvas, m, axes, plot, all_points);
}

void check_figure(const Figure& figure) {
  if (figure.panels.empty()) throw DataError("figure has no panels to draw");
  if (figure.width < 50 || figure.height < 50 || figure.width > 20000 || figure.height > 20000)
    throw ConfigError("figure size " + std::to_string(figure.width) + "×" + std::to_string(figure.height) +
                      " px is outside 50..20000 px");
  for (const auto& axes : figure.panels)
    for (const auto& series : axes.series)
      if (series.x.size() != series.y.size())
        throw DataError("series '" + series.label + "' has " + std::to_string(series.x.size()) + " x and " +
                        std::to_string(series.y.size()) + " y values");
}

void draw_figure(Canvas& canvas, const TextMeasurer& m, const Figure& figure) {
  double top = 0.0;
  if (!figure.title.empty()) {
    top = 10.0 + text_height(m, kFigureTitleFont);
    canvas.text({0.5 * figure.width, 8.0}, figure.title,
                {kFigureTitleFont, true, HAlign::center, VAlign::top, 0.0, kAxisColor});
  }
  const int columns = std::max(1, std::min(figure.columns, static_cast<int>(figure.panels.size())));
  const int rows = (static_cast<int>(figure.panels.size()) + columns - 1) / columns;
  const double cell_w = static_cast<double>(figure.width) / columns;
  const double cell_h = (static_cast<double>(figure.height) - top) / rows;
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    const int r = static_cast<int>(i) / columns, c = static_cast<int>(i) % columns;
    draw_axes(canvas, m, figure.panels[i], Box{c * cell_w, top + r * cell_h, cell_w, cell_h});
  }
}

cairo_status_t append_to_string(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

}  // namespace

ImageFormat image_format_for(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), ::tolower);
  if (extension == ".svg") return ImageFormat::svg;
  if (extension == ".png") return ImageFormat::png;
  throw ConfigError("cannot tell the image format of '" + path.string() + "': use a .svg or .png file name");
}

std::string render_svg(const Figure& figure) {
  check_figure(figure);
  const TextMeasurer measurer;
  detail::SvgCanvas canvas(figure.width, figure.height, measurer);
  draw_figure(canvas, measurer, figure);
  return canvas.finish();
}

std::string render_png(const Figure& figure) {
  check_figure(figure);
  const TextMeasurer measurer;
  cairo_surface_t* surface = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, figure.width, figure.height);
  cairo_t* cr = cairo_create(surface);
  cairo_set_source_rgb(cr, 1.0, 1.0, 1.0);
  cairo_paint(cr);
  {
    detail::CairoCanvas canvas(cr, measurer);
    draw_figure(canvas, measurer, figure);
  }
  const cairo_status_t drawing = cairo_status(cr);
  cairo_destroy(cr);
  std::string png;
  const cairo_status_t writing =
      drawing == CAIRO_STATUS_SUCCESS ? cairo_surface_write_to_png_stream(surface, append_to_string, &png) : drawing;
  cairo_surface_destroy(surface);
  if (writing != CAIRO_STATUS_SUCCESS)
    throw OutputError(ExitCode::software, std::string("cairo could not draw the figure: ") +
                                              cairo_status_to_string(writing));
  return png;
}

void save_figure(const Figure& figure, const std::filesystem::path& path) {
  const ImageFormat format = image_format_for(path);
  io::write_text_atomically(path, format == ImageFormat::svg ? render_svg(figure) : render_png(figure));
}

PngInfo inspect_png(const std::filesystem::path& path) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) throw NoInputError("'" + path.string() + "': no such file");
  cairo_surface_t* surface = cairo_image_surface_create_from_png(path.c_str());
  const cairo_status_t status = cairo_surface_status(surface);
  if (status != CAIRO_STATUS_SUCCESS) {
    cairo_surface_destroy(surface);
    throw DataError("'" + path.string() + "': not a PNG image cairo can decode (" + cairo_status_to_string(status) +
                    ")");
  }
  cairo_surface_flush(surface);
  PngInfo info;
  info.width = cairo_image_surface_get_width(surface);
  info.height = cairo_image_surface_get_height(surface);
  const int stride = cairo_image_surface_get_stride(surface);
  const cairo_format_t format = cairo_image_surface_get_format(surface);
  const unsigned char* data = cairo_image_surface_get_data(surface);
  const int bytes_per_pixel = format == CAIRO_FORMAT_ARGB32 || format == CAIRO_FORMAT_RGB24 ? 4 : 0;
  if (data && bytes_per_pixel == 4) {
    for (int y = 0; y < info.height; ++y) {
      const auto* row = reinterpret_cast<const std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
      for (int x = 0; x < info.width; ++x) {
        const std::uint32_t pixel = format == CAIRO_FORMAT_RGB24 ? (row[x] | 0xff000000u) : row[x];
        if (pixel != 0xffffffffu) ++info.non_white_pixels;
      }
    }
  }
  cairo_surface_destroy(surface);
  return info;
}

}  // namespace gait::plot
