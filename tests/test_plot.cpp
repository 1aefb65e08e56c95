// Plots: tick placement, valid PNG and SVG files for every gait figure, equal aspect,
// and DataErrors that say what is missing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>

#include "gait/errors.hpp"
#include "gait/plot/gait_figures.hpp"
#include "paths.hpp"
#include "test_io_synthetic_table.hpp"

namespace fs = std::filesystem;
using gait::plot::GaitPlot;

namespace {

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::uint32_t big_endian(const std::string& bytes, std::size_t at) {
  return (std::uint32_t(static_cast<unsigned char>(bytes[at])) << 24) |
         (std::uint32_t(static_cast<unsigned char>(bytes[at + 1])) << 16) |
         (std::uint32_t(static_cast<unsigned char>(bytes[at + 2])) << 8) |
         std::uint32_t(static_cast<unsigned char>(bytes[at + 3]));
}

/// Tags of an XML document balance (a small check of well-formedness without an XML library).
bool tags_balance(const std::string& xml, std::string& problem) {
  std::vector<std::string> open;
  const std::regex tag(R"(<(/?)([A-Za-z][A-Za-z0-9:_-]*)[^>]*?(/?)>)");
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), tag); it != std::sregex_iterator(); ++it) {
    const auto& m = *it;
    if (m[1] == "/") {
      if (open.empty() || open.back() != m[2]) {
        problem = "unexpected </" + m[2].str() + ">";
        return false;
      }
      open.pop_back();
    } else if (m[3] != "/") {
      open.push_back(m[2]);
    }
  }
  if (!open.empty()) problem = "<" + open.back() + "> not closed";
  return open.empty();
}

const std::vector<std::pair<GaitPlot, std::string>> kAllPlots = {
    {GaitPlot::eigenvalues, "eigenvalues"}, {GaitPlot::phase, "phase"},     {GaitPlot::torques, "torques"},
    {GaitPlot::grf, "grf"},                 {GaitPlot::outputs, "outputs"}, {GaitPlot::stick, "stick"}};

}  // namespace

TEST(NiceTicks, AreEvenlySpacedRoundNumbersWithinTheRange) {
  std::mt19937 random(7);
  std::uniform_real_distribution<double> exponent(-6.0, 6.0), unit(0.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const double scale = std::pow(10.0, exponent(random));
    const double lo = (unit(random) - 0.5) * 10.0 * scale;
    const double hi = lo + (0.01 + unit(random)) * scale;
    const int max_ticks = 2 + trial % 9;
    const std::vector<double> ticks = gait::plot::nice_ticks(lo, hi, max_ticks);
    SCOPED_TRACE("lo=" + std::to_string(lo) + " hi=" + std::to_string(hi) + " max=" + std::to_string(max_ticks));
    ASSERT_LE(static_cast<int>(ticks.size()), max_ticks);
    ASSERT_GE(ticks.size(), 1u);
    const double tolerance = 1e-9 * (hi - lo);
    for (double t : ticks) {
      EXPECT_GE(t, lo - tolerance);
      EXPECT_LE(t, hi + tolerance);
    }
    if (ticks.size() < 2) continue;
    const double step = ticks[1] - ticks[0];
    // The step is 1, 2 or 5 times a power of ten.
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step) + 1e-12));
    EXPECT_TRUE(std::abs(mantissa - 1.0) < 1e-6 || std::abs(mantissa - 2.0) < 1e-6 || std::abs(mantissa - 5.0) < 1e-6)
        << "step " << step;
    for (std::size_t i = 1; i < ticks.size(); ++i) EXPECT_NEAR(ticks[i] - ticks[i - 1], step, 1e-9 * step);
    // Each tick is a multiple of the step, and no multiple inside the range is skipped.
    for (double t : ticks) EXPECT_NEAR(t / step, std::round(t / step), 1e-6);
    EXPECT_LT(ticks.front() - step, lo + tolerance);
    EXPECT_GT(ticks.back() + step, hi - tolerance);
    // Minimal: the next smaller round step would exceed max_ticks.
    const double smaller = mantissa < 1.5 ? step / 2.0 : mantissa < 3.0 ? step / 2.0 : step * 2.0 / 5.0;
    const double count = std::floor(hi / smaller + 1e-9) - std::ceil(lo / smaller - 1e-9) + 1.0;
    EXPECT_GT(count, max_ticks) << "a finer step " << smaller << " would also fit";
  }
}

TEST(GaitPlots, EveryFigureIsAValidPng) {
  const fs::path dir = gait::test::scratch_dir("plot-png");
  const auto table = gait::test::synthetic_gait_table();
  for (const auto& [kind, name] : kAllPlots) {
    SCOPED_TRACE(name);
    const gait::plot::Figure figure = gait::plot::gait_figure(table, kind);
    const fs::path path = dir / (name + ".png");
    gait::plot::save_figure(figure, path);
    const std::string bytes = read_bytes(path);
    ASSERT_GT(bytes.size(), 33u);
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << "PNG signature";
    EXPECT_EQ(bytes.substr(12, 4), "IHDR");
    EXPECT_EQ(big_endian(bytes, 16), static_cast<std::uint32_t>(figure.width));
    EXPECT_EQ(big_endian(bytes, 20), static_cast<std::uint32_t>(figure.height));
    const gait::plot::PngInfo info = gait::plot::inspect_png(path);
    EXPECT_EQ(info.width, figure.width);
    EXPECT_EQ(info.height, figure.height);
    // Something was drawn: axes, labels and data cover more than 1 % of the image.
    EXPECT_GT(info.non_white_pixels, static_cast<long long>(figure.width) * figure.height / 100);
  }
}

TEST(GaitPlots, EveryFigureIsAWellFormedSvgWithItsLabels) {
  const fs::path dir = gait::test::scratch_dir("plot-svg");
  const auto table = gait::test::synthetic_gait_table();
  const std::map<std::string, std::vector<std::string>> labels = {
      {"eigenvalues", {"Re λ", "Im λ", "unit circle", "with LQR outer loop (ρ = "}},
      {"phase", {"q_LA_st (rad)", "dq_LA_st (rad/s)", "dp_v (m/s)", "transitions", "subphase switch"}},
      {"torques", {"time (s)", "torque u (N*m)", "u_mLS_sw"}},
      {"grf", {"time (s)", "ground reaction force (N)", "F_N"}},
      {"outputs", {"domain stance", "domain flight", "q_LA_sw_abs"}},
      {"stick", {"x (m)", "z (m)", "stance leg (stance)", "swing leg (flight)"}}};
  for (const auto& [kind, name] : kAllPlots) {
    SCOPED_TRACE(name);
    const fs::path path = dir / (name + ".svg");
    gait::plot::save_figure(gait::plot::gait_figure(table, kind), path);
    const std::string svg = read_bytes(path);
    EXPECT_EQ(svg.rfind("<?xml version=\"1.0\"", 0), 0u);
    EXPECT_NE(svg.find("<svg xmlns=\"http://www.w3.org/2000/svg\""), std::string::npos);
    EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
    std::string problem;
    EXPECT_TRUE(tags_balance(svg, problem)) << problem;
    for (const auto& label : labels.at(name)) {
      const bool prefix = label.back() == ' ';
      EXPECT_NE(svg.find(">" + label + (prefix ? "" : "</text>")), std::string::npos) << label;
    }
  }
}

TEST(GaitPlots, EqualAspectDrawsTheUnitCircleRound) {
  const std::string svg = gait::plot::render_svg(gait::plot::eigenvalue_figure(gait::test::synthetic_gait_table()));
  // The unit circle is the polyline with 361 points.
  const std::regex polyline(R"(<polyline[^>]*points="([^"]*)\")");
  bool found = false;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), polyline); it != std::sregex_iterator(); ++it) {
    std::istringstream points((*it)[1].str());
    std::vector<std::pair<double, double>> xy;
    for (std::string pair; points >> pair;) {
      const auto comma = pair.find(',');
      xy.emplace_back(std::stod(pair.substr(0, comma)), std::stod(pair.substr(comma + 1)));
    }
    if (xy.size() != 361) continue;
    found = true;
    double x_lo = 1e9, x_hi = -1e9, y_lo = 1e9, y_hi = -1e9;
    for (const auto& [x, y] : xy) {
      x_lo = std::min(x_lo, x);
      x_hi = std::max(x_hi, x);
      y_lo = std::min(y_lo, y);
      y_hi = std::max(y_hi, y);
    }
    EXPECT_GT(x_hi - x_lo, 100.0);
    EXPECT_NEAR(x_hi - x_lo, y_hi - y_lo, 0.05) << "unit circle is not round";
  }
  EXPECT_TRUE(found);
}

TEST(GaitPlots, MissingDataIsADataErrorSayingWhatIsMissing) {
  gait::test::SyntheticOptions bare;
  bare.with_stability = bare.with_lqr = bare.with_trajectories = false;
  const auto table = gait::test::synthetic_gait_table(bare);
  const auto expect_message = [](auto&& make, const std::string& fragment) {
    try {
      make();
      ADD_FAILURE() << "no exception; expected '" << fragment << "'";
    } catch (const gait::DataError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_message([&] { gait::plot::eigenvalue_figure(table); }, "no Poincaré-map eigenvalues");
  for (const auto& [kind, name] : kAllPlots)
    if (kind != GaitPlot::eigenvalues)
      expect_message([&, k = kind] { gait::plot::gait_figure(table, k); }, "no sampled trajectories");
  auto no_stick = gait::test::synthetic_gait_table();
  for (auto& segment : no_stick.trajectories) segment.stick_x = segment.stick_z = Eigen::MatrixXd();
  expect_message([&] { gait::plot::stick_figure(no_stick, 3); }, "no stick-figure points");
  auto no_u = gait::test::synthetic_gait_table();
  for (auto& segment : no_u.trajectories) segment.u = Eigen::MatrixXd();
  expect_message([&] { gait::plot::torque_figure(no_u); }, "no trajectory segment has inputs u");
  auto no_step = gait::test::synthetic_gait_table();
  no_step.metrics = {};
  expect_message([&] { gait::plot::stick_figure(no_step, 3); }, "step_length");
  EXPECT_NO_THROW(gait::plot::stick_figure(no_step, 1));
}

TEST(GaitPlots, BadRequestsAreConfigErrors) {
  const auto table = gait::test::synthetic_gait_table();
  EXPECT_THROW(gait::plot::parse_gait_plot("bode"), gait::ConfigError);
  EXPECT_THROW(gait::plot::phase_portrait_figure(table, {"q_knee"}), gait::ConfigError);
  EXPECT_THROW(gait::plot::image_format_for("figure.pdf"), gait::ConfigError);
  EXPECT_EQ(gait::plot::image_format_for("FIG.PNG"), gait::plot::ImageFormat::png);
  const auto figure = gait::plot::phase_portrait_figure(table, {"q_Tor", "p_v"});
  EXPECT_EQ(figure.panels.size(), 2u);
  EXPECT_EQ(figure.panels[1].x_label, "p_v (m)");
}

TEST(GaitPlots, InspectPngRejectsNonPngFiles) {
  const fs::path dir = gait::test::scratch_dir("plot-inspect");
  std::ofstream(dir / "fake.png") << "not a png";
  EXPECT_THROW(gait::plot::inspect_png(dir / "fake.png"), gait::DataError);
  EXPECT_THROW(gait::plot::inspect_png(dir / "missing.png"), gait::NoInputError);
}

// Seed 001 Fig. 12 colours the stance leg red, the swing leg blue and the torso dark, whatever
// order the gait table lists its links in (the optimiser lists the torso first for RABBIT).
TEST(GaitFigures, StickColoursFollowTheGroupNamesNotTheLinkOrder) {
  auto table = gait::test::synthetic_gait_table();
  std::reverse(table.layout.stick_links.begin(), table.layout.stick_links.end());
  const auto figure = gait::plot::stick_figure(table, 1);
  ASSERT_EQ(figure.panels.size(), 1u);
  int checked = 0;
  for (const auto& series : figure.panels[0].series) {
    const auto& c = series.color;
    if (series.label.rfind("stance leg", 0) == 0) {
      EXPECT_TRUE(c.r > 0.5 && c.g < 0.3 && c.b < 0.3) << series.label << " is not red";
      ++checked;
    } else if (series.label.rfind("swing leg", 0) == 0) {
      EXPECT_TRUE(c.b > 0.5 && c.r < 0.3) << series.label << " is not blue";
      ++checked;
    } else if (series.label.rfind("torso", 0) == 0) {
      EXPECT_TRUE(c.r < 0.3 && c.g < 0.3 && c.b < 0.3) << series.label << " is not dark";
      ++checked;
    }
  }
  EXPECT_GE(checked, 3) << "expected series for the stance leg, the swing leg and the torso";
}

// A one-domain walking step (RABBIT) has one segment: its impact is the jump from the segment's
// last sample back to its first, and the portrait must show it like any other transition.
TEST(GaitFigures, OneSegmentStepShowsItsImpactAsAJump) {
  auto table = gait::test::synthetic_gait_table();
  table.trajectories.resize(1);
  const auto figure = gait::plot::phase_portrait_figure(table, {"q_Tor"});
  ASSERT_EQ(figure.panels.size(), 1u);
  const gait::plot::Series* jumps = nullptr;
  for (const auto& series : figure.panels[0].series)
    if (series.label == "transitions") jumps = &series;
  ASSERT_NE(jumps, nullptr) << "no transitions series";
  const auto& segment = table.trajectories[0];
  const Eigen::Index column = 6, last = segment.sample_count() - 1;  // q_Tor
  ASSERT_GE(jumps->x.size(), 2u);
  EXPECT_EQ(jumps->x[0], segment.q(last, column));
  EXPECT_EQ(jumps->y[0], segment.dq(last, column));
  EXPECT_EQ(jumps->x[1], segment.q(0, column));
  EXPECT_EQ(jumps->y[1], segment.dq(0, column));
}
