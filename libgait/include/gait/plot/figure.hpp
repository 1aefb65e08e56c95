#pragma once
/// A small plotting module: figures of one or more panels (axes) with line and marker series,
/// ticks with numeric labels, axis titles, legends and an equal-aspect option, rendered to PNG
/// with cairo or to SVG (text kept as <text> elements so that labels stay searchable), chosen by
/// the output file's extension. Layout and text metrics (cairo's toy font API) are shared by
/// both back ends, so an SVG and a PNG of one figure have the same geometry.
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace gait::plot {

/// sRGB colour with opacity, components in [0, 1].
struct Color {
  double r = 0.0, g = 0.0, b = 0.0, a = 1.0;
};

/// The i-th colour of a colour-blind-safe qualitative palette (Okabe–Ito), cycling.
Color palette(std::size_t index);

enum class Marker { none, circle, cross, square };

/// One data series. A NaN in x or y breaks the line there (for separate pieces in one series).
struct Series {
  std::string label;  ///< legend text; empty keeps the series out of the legend
  std::vector<double> x, y;
  Color color;
  double line_width = 1.5;  ///< px; 0 draws no line (markers only)
  bool dashed = false;
  Marker marker = Marker::none;
  double marker_size = 3.5;  ///< px (radius or half-width)
};

/// One panel. Labels should carry units, e.g. "time (s)".
struct Axes {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  bool equal_aspect = false;  ///< one data unit has the same length on both axes
  bool legend = true;
  std::optional<std::pair<double, double>> x_limits, y_limits;  ///< default: data range + 4 %
};

/// Panels laid out row by row, `columns` per row.
struct Figure {
  std::string title;
  std::vector<Axes> panels;
  int columns = 1;
  int width = 900;   ///< px (SVG user units)
  int height = 600;  ///< px
};

enum class ImageFormat { svg, png };

/// ".svg" or ".png" (any case); throws gait::ConfigError for any other extension.
ImageFormat image_format_for(const std::filesystem::path& path);

/// The figure as an SVG document (UTF-8 XML).
std::string render_svg(const Figure& figure);
/// The figure as PNG bytes, drawn by cairo on a white background.
std::string render_png(const Figure& figure);

/// Renders by the extension of `path` and writes atomically. Throws gait::ConfigError for an
/// unknown extension, gait::DataError for a figure without panels or with a series whose x and
/// y differ in length, gait::OutputError if the file cannot be created.
void save_figure(const Figure& figure, const std::filesystem::path& path);

/// Tick positions: the multiples of one step from {1, 2, 5}·10^k that lie in [lo, hi], with the
/// smallest such step giving at most `max_ticks` ticks. Requires lo < hi and max_ticks ≥ 2.
std::vector<double> nice_ticks(double lo, double hi, int max_ticks);

/// Decodes a PNG file with cairo. Throws gait::NoInputError if it is missing, gait::DataError if
/// cairo cannot decode it.
struct PngInfo {
  int width = 0, height = 0;
  long long non_white_pixels = 0;  ///< pixels that are not pure opaque white
};
PngInfo inspect_png(const std::filesystem::path& path);

}  // namespace gait::plot
