#pragma once
// Drawing back ends of the plot module: the layout code in figure.cpp draws through Canvas;
// CairoCanvas paints pixels, SvgCanvas writes SVG elements. Text is measured with cairo in both.
#include <cairo.h>

#include <sstream>
#include <string>
#include <vector>

#include "gait/plot/figure.hpp"

namespace gait::plot::detail {

struct Point {
  double x, y;
};

enum class HAlign { left, center, right };
enum class VAlign { top, middle, baseline, bottom };

struct TextStyle {
  double size = 12.0;  ///< px
  bool bold = false;
  HAlign halign = HAlign::left;
  VAlign valign = VAlign::baseline;
  double rotation = 0.0;  ///< degrees, clockwise on screen: −90 reads bottom to top
  Color color{};
};

/// Width and vertical extents of text in the toy font used by both back ends.
class TextMeasurer {
 public:
  TextMeasurer();
  ~TextMeasurer();
  TextMeasurer(const TextMeasurer&) = delete;
  TextMeasurer& operator=(const TextMeasurer&) = delete;

  double width(const std::string& text, double size, bool bold) const;
  double ascent(double size, bool bold) const;
  double descent(double size, bool bold) const;

 private:
  cairo_surface_t* surface_;
  cairo_t* cr_;
};

inline constexpr const char* kFontFamily = "DejaVu Sans";

class Canvas {
 public:
  virtual ~Canvas() = default;
  virtual void polyline(const std::vector<Point>& points, const Color& color, double width, bool dashed) = 0;
  virtual void circle(Point centre, double radius, const Color& fill) = 0;
  virtual void rectangle(double x, double y, double w, double h, const Color* fill, const Color* stroke,
                         double stroke_width) = 0;
  /// Text anchored at `at`, aligned and rotated as `style` says.
  virtual void text(Point at, const std::string& text, const TextStyle& style) = 0;
  virtual void push_clip(double x, double y, double w, double h) = 0;
  virtual void pop_clip() = 0;
};

class CairoCanvas final : public Canvas {
 public:
  CairoCanvas(cairo_t* cr, const TextMeasurer& measurer) : cr_(cr), measurer_(measurer) {}
  void polyline(const std::vector<Point>& points, const Color& color, double width, bool dashed) override;
  void circle(Point centre, double radius, const Color& fill) override;
  void rectangle(double x, double y, double w, double h, const Color* fill, const Color* stroke,
                 double stroke_width) override;
  void text(Point at, const std::string& text, const TextStyle& style) override;
  void push_clip(double x, double y, double w, double h) override;
  void pop_clip() override;

 private:
  cairo_t* cr_;
  const TextMeasurer& measurer_;
};

class SvgCanvas final : public Canvas {
 public:
  SvgCanvas(int width, int height, const TextMeasurer& measurer);
  void polyline(const std::vector<Point>& points, const Color& color, double width, bool dashed) override;
  void circle(Point centre, double radius, const Color& fill) override;
  void rectangle(double x, double y, double w, double h, const Color* fill, const Color* stroke,
                 double stroke_width) override;
  void text(Point at, const std::string& text, const TextStyle& style) override;
  void push_clip(double x, double y, double w, double h) override;
  void pop_clip() override;
  /// The complete document.
  std::string finish();

 private:
  std::ostringstream body_;
  int width_, height_;
  int clip_count_ = 0;
  int open_groups_ = 0;
  const TextMeasurer& measurer_;
};

/// The baseline offset that realises a vertical alignment.
double baseline_shift(const TextMeasurer& m, const TextStyle& style);

}  // namespace gait::plot::detail
