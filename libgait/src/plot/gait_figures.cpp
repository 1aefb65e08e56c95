#include "gait/plot/gait_figures.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "gait/errors.hpp"

namespace gait::plot {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const Color kBlack{0.0, 0.0, 0.0, 1.0};
const Color kGray{0.55, 0.55, 0.55, 1.0};

std::string with_unit(const std::string& label, const std::string& unit) {
  if (unit.empty() || unit == "1") return label;
  return label + " (" + unit + ")";
}

std::string shared_unit(const std::vector<std::string>& units) {
  if (units.empty()) return "";
  for (const auto& unit : units)
    if (unit != units.front()) return "mixed units";
  return units.front();
}

std::string format_radius(double rho) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g", rho);
  return buffer;
}

std::size_t domain_index(const io::GaitTable& table, const std::string& name) {
  for (std::size_t i = 0; i < table.domains.size(); ++i)
    if (table.domains[i].name == name) return i;
  return 0;
}

void require_trajectories(const io::GaitTable& table, const std::string& plot) {
  if (table.trajectories.empty())
    throw DataError("cannot plot " + plot + ": the gait table has no sampled trajectories (/trajectories)");
}

Series eigenvalue_series(const Eigen::VectorXcd& values, const std::string& label, Marker marker, std::size_t colour) {
  Series s;
  s.label = label;
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    s.x.push_back(values[i].real());
    s.y.push_back(values[i].imag());
  }
  s.color = palette(colour);
  s.line_width = 0.0;
  s.marker = marker;
  s.marker_size = 4.5;
  return s;
}

/// Vertical dotted lines at the start times of segments 1.., spanning [lo, hi], as one series.
Series boundaries(const io::GaitTable& table, double lo, double hi) {
  Series s;
  for (std::size_t k = 1; k < table.trajectories.size(); ++k) {
    const auto& t = table.trajectories[k].t;
    if (t.size() == 0) continue;
    s.x.insert(s.x.end(), {t[0], t[0], kNaN});
    s.y.insert(s.y.end(), {lo, hi, kNaN});
  }
  s.color = kGray;
  s.line_width = 0.8;
  s.dashed = true;
  return s;
}

/// A time series over the whole step built from column `column` of `block` in each segment,
/// with a gap (NaN) between segments.
template <typename Block>
Series time_series(const io::GaitTable& table, Block block, Eigen::Index column, const std::string& label,
                   const Color& color) {
  Series s;
  s.label = label;
  s.color = color;
  for (const auto& segment : table.trajectories) {
    const Eigen::MatrixXd& m = block(segment);
    if (m.size() == 0 || column >= m.cols()) continue;
    if (!s.x.empty()) {
      s.x.push_back(kNaN);
      s.y.push_back(kNaN);
    }
    for (Eigen::Index i = 0; i < segment.sample_count(); ++i) {
      s.x.push_back(segment.t[i]);
      s.y.push_back(m(i, column));
    }
  }
  return s;
}

std::pair<double, double> finite_range(const std::vector<Series>& series) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& s : series)
    for (double v : s.y)
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
  if (!std::isfinite(lo)) return {0.0, 1.0};
  return {lo, hi};
}

}  // namespace

GaitPlot parse_gait_plot(const std::string& name) {
  static const std::map<std::string, GaitPlot> names = {{"eigenvalues", GaitPlot::eigenvalues}, {"phase", GaitPlot::phase},
                                                        {"torques", GaitPlot::torques},         {"grf", GaitPlot::grf},
                                                        {"outputs", GaitPlot::outputs},         {"stick", GaitPlot::stick}};
  const auto it = names.find(name);
  if (it == names.end())
    throw ConfigError("unknown plot '" + name + "' (expected eigenvalues, phase, torques, grf, outputs or stick)");
  return it->second;
}

Figure eigenvalue_figure(const io::GaitTable& table) {
  Axes axes;
  axes.x_label = "Re λ";
  axes.y_label = "Im λ";
  axes.equal_aspect = true;
  Series circle;
  circle.label = "unit circle";
  for (int i = 0; i <= 360; ++i) {
    circle.x.push_back(std::cos(i * M_PI / 180.0));
    circle.y.push_back(std::sin(i * M_PI / 180.0));
  }
  circle.color = kGray;
  circle.dashed = true;
  circle.line_width = 1.2;
  axes.series.push_back(circle);
  bool any = false;
  if (table.restricted_map && table.restricted_map->eigenvalues.size() != 0) {
    axes.series.push_back(eigenvalue_series(table.restricted_map->eigenvalues,
                                            "restricted map, inner loop only (ρ = " +
                                                format_radius(table.restricted_map->spectral_radius) + ")",
                                            Marker::circle, 0));
    any = true;
  }
  if (table.full_order_map && table.full_order_map->eigenvalues.size() != 0) {
    axes.series.push_back(eigenvalue_series(table.full_order_map->eigenvalues,
                                            "full-order map, inner loop only (ρ = " +
                                                format_radius(table.full_order_map->spectral_radius) + ")",
                                            Marker::cross, 1));
    any = true;
  }
  if (table.lqr && table.lqr->closed_loop_eigenvalues.size() != 0) {
    axes.series.push_back(eigenvalue_series(table.lqr->closed_loop_eigenvalues,
                                            "with LQR outer loop (ρ = " + format_radius(table.lqr->spectral_radius) + ")",
                                            Marker::square, 2));
    any = true;
  }
  if (!any)
    throw DataError("cannot plot eigenvalues: the gait table has no Poincaré-map eigenvalues "
                    "(/stability/restricted, /stability/full_order) and no LQR closed-loop eigenvalues (/lqr)");
  Figure figure;
  figure.title = "Poincaré-map eigenvalues: " + table.identity.robot_name;
  figure.panels.push_back(std::move(axes));
  figure.width = 760;
  figure.height = 700;
  return figure;
}

Figure phase_portrait_figure(const io::GaitTable& table, const std::vector<std::string>& coordinates) {
  require_trajectories(table, "phase portraits");
  const auto& names = table.layout.coordinate_names;
  std::vector<std::size_t> chosen;
  if (coordinates.empty()) {
    for (std::size_t j = 0; j < names.size(); ++j) chosen.push_back(j);
  } else {
    for (const auto& wanted : coordinates) {
      const auto it = std::find(names.begin(), names.end(), wanted);
      if (it == names.end()) {
        std::string known;
        for (const auto& name : names) known += (known.empty() ? "" : ", ") + name;
        throw ConfigError("unknown coordinate '" + wanted + "' for the phase portrait (the table has " + known + ")");
      }
      chosen.push_back(static_cast<std::size_t>(it - names.begin()));
    }
  }
  if (chosen.empty()) throw DataError("cannot plot phase portraits: the gait table has no coordinates");
  Figure figure;
  figure.title = "Phase portraits of the nominal step: " + table.identity.robot_name;
  for (std::size_t j : chosen) {
    const bool first_panel = figure.panels.empty();
    const auto column = static_cast<Eigen::Index>(j);
    const std::string& unit = table.layout.coordinate_units[j];
    Axes axes;
    axes.title = names[j];
    axes.x_label = with_unit(names[j], unit);
    axes.y_label = with_unit("d" + names[j], unit.empty() ? "1/s" : unit + "/s");
    axes.legend = first_panel;
    Series jumps;
    jumps.label = "transitions";
    jumps.color = kBlack;
    jumps.dashed = true;
    jumps.line_width = 1.0;
    Series switches;
    switches.label = "subphase switch";
    switches.color = kBlack;
    switches.line_width = 0.0;
    switches.marker = Marker::circle;
    const std::size_t count = table.trajectories.size();
    for (std::size_t k = 0; k < count; ++k) {
      const auto& segment = table.trajectories[k];
      if (segment.sample_count() == 0) continue;
      const std::size_t d = domain_index(table, segment.domain);
      Series s;
      s.label = segment.name + " (" + segment.domain + ")";
      s.color = palette(d);
      for (Eigen::Index i = 0; i < segment.sample_count(); ++i) {
        s.x.push_back(segment.q(i, column));
        s.y.push_back(segment.dq(i, column));
      }
      axes.series.push_back(std::move(s));
      // With one segment (RABBIT walking) the jump is the impact from its end back to its start.
      const auto& next = table.trajectories[(k + 1) % count];
      if (next.sample_count() > 0) {
        const Eigen::Index last = segment.sample_count() - 1;
        jumps.x.insert(jumps.x.end(), {segment.q(last, column), next.q(0, column), kNaN});
        jumps.y.insert(jumps.y.end(), {segment.dq(last, column), next.dq(0, column), kNaN});
      }
      const io::Domain& domain = table.domains[d];
      for (std::size_t sub = 0; sub + 1 < domain.subphases.size(); ++sub) {
        const double theta_switch = domain.subphases[sub].theta_end;
        for (Eigen::Index i = 1; i < segment.sample_count(); ++i) {
          const double a = domain.phase.coefficients.dot(segment.q.row(i - 1).transpose()) + domain.phase.offset;
          const double b = domain.phase.coefficients.dot(segment.q.row(i).transpose()) + domain.phase.offset;
          if ((a - theta_switch) * (b - theta_switch) <= 0.0 && a != b) {
            const double w = (theta_switch - a) / (b - a);
            switches.x.push_back((1 - w) * segment.q(i - 1, column) + w * segment.q(i, column));
            switches.y.push_back((1 - w) * segment.dq(i - 1, column) + w * segment.dq(i, column));
            break;
          }
        }
      }
    }
    if (!jumps.x.empty()) axes.series.push_back(std::move(jumps));
    if (!switches.x.empty()) axes.series.push_back(std::move(switches));
    figure.panels.push_back(std::move(axes));
  }
  figure.columns = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(chosen.size()))));
  const int rows = (static_cast<int>(chosen.size()) + figure.columns - 1) / figure.columns;
  figure.width = std::max(700, 430 * figure.columns);
  figure.height = 60 + 340 * rows;
  return figure;
}

Figure torque_figure(const io::GaitTable& table) {
  require_trajectories(table, "torques");
  Axes axes;
  axes.x_label = "time (s)";
  axes.y_label = with_unit("torque u", shared_unit(table.layout.input_units));
  for (std::size_t j = 0; j < table.layout.input_names.size(); ++j) {
    Series s = time_series(
        table, [](const io::TrajectorySegment& seg) -> const Eigen::MatrixXd& { return seg.u; },
        static_cast<Eigen::Index>(j), table.layout.input_names[j], palette(j));
    if (!s.x.empty()) axes.series.push_back(std::move(s));
  }
  if (axes.series.empty()) throw DataError("cannot plot torques: no trajectory segment has inputs u");
  const auto [lo, hi] = finite_range(axes.series);
  axes.series.push_back(boundaries(table, lo, hi));
  Figure figure;
  figure.title = "Actuator torques over the nominal step: " + table.identity.robot_name;
  figure.panels.push_back(std::move(axes));
  figure.width = 900;
  figure.height = 520;
  return figure;
}

Figure ground_force_figure(const io::GaitTable& table) {
  require_trajectories(table, "ground reaction forces");
  Axes axes;
  axes.x_label = "time (s)";
  axes.y_label = with_unit("ground reaction force", shared_unit(table.layout.ground_force_units));
  for (std::size_t j = 0; j < table.layout.ground_force_names.size(); ++j) {
    Series s = time_series(
        table, [](const io::TrajectorySegment& seg) -> const Eigen::MatrixXd& { return seg.ground_force; },
        static_cast<Eigen::Index>(j), table.layout.ground_force_names[j], palette(j));
    if (!s.x.empty()) axes.series.push_back(std::move(s));
  }
  if (axes.series.empty())
    throw DataError("cannot plot ground reaction forces: no trajectory segment has ground_force");
  const auto [lo, hi] = finite_range(axes.series);
  axes.series.push_back(boundaries(table, std::min(lo, 0.0), hi));
  Figure figure;
  figure.title = "Ground reaction force over the nominal step: " + table.identity.robot_name;
  figure.panels.push_back(std::move(axes));
  figure.width = 900;
  figure.height = 520;
  return figure;
}

Figure output_figure(const io::GaitTable& table) {
  require_trajectories(table, "outputs");
  Figure figure;
  figure.title = "Virtual-constraint outputs y over the nominal step: " + table.identity.robot_name;
  for (const auto& domain : table.domains) {
    Axes axes;
    axes.title = "domain " + domain.name;
    axes.x_label = "time (s)";
    axes.y_label = with_unit("y", shared_unit(domain.output_units));
    for (std::size_t k = 0; k < domain.output_names.size(); ++k) {
      Series s;
      s.label = domain.output_names[k];
      s.color = palette(k);
      for (const auto& segment : table.trajectories) {
        if (segment.domain != domain.name || segment.y.size() == 0) continue;
        if (!s.x.empty()) {
          s.x.push_back(kNaN);
          s.y.push_back(kNaN);
        }
        for (Eigen::Index i = 0; i < segment.sample_count(); ++i) {
          s.x.push_back(segment.t[i]);
          s.y.push_back(segment.y(i, static_cast<Eigen::Index>(k)));
        }
      }
      if (!s.x.empty()) axes.series.push_back(std::move(s));
    }
    if (!axes.series.empty()) figure.panels.push_back(std::move(axes));
  }
  if (figure.panels.empty()) throw DataError("cannot plot outputs: no trajectory segment has outputs y");
  figure.width = 900;
  figure.height = 60 + 320 * static_cast<int>(figure.panels.size());
  return figure;
}

Figure stick_figure(const io::GaitTable& table, int steps) {
  require_trajectories(table, "stick figures");
  if (steps < 1 || steps > 50) throw ConfigError("stick figures: steps must be between 1 and 50, got " + std::to_string(steps));
  const io::Layout& layout = table.layout;
  bool has_points = false;
  for (const auto& segment : table.trajectories) has_points = has_points || segment.stick_x.size() != 0;
  if (!has_points || layout.stick_links.empty())
    throw DataError("cannot plot stick figures: the trajectories have no stick-figure points or the layout no stick links");
  double step_length = 0.0;
  if (steps > 1) {
    const Eigen::Index at = table.metrics.find("step_length");
    if (at < 0)
      throw DataError("cannot plot " + std::to_string(steps) +
                      " steps: the gait table has no metric 'step_length' to place successive steps");
    step_length = table.metrics.values[at];
  }
  const auto point_index = [&](const std::string& name) {
    return static_cast<Eigen::Index>(std::find(layout.stick_point_names.begin(), layout.stick_point_names.end(), name) -
                                     layout.stick_point_names.begin());
  };
  std::vector<std::string> groups;
  for (const auto& link : layout.stick_links)
    if (std::find(groups.begin(), groups.end(), link.group) == groups.end()) groups.push_back(link.group);

  // One series per (group, domain): the first domain (stance) lighter, as in seed 001 Fig. 12.
  std::map<std::pair<std::size_t, std::size_t>, Series> by_key;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
  for (int step = 0; step < steps; ++step) {
    for (const auto& segment : table.trajectories) {
      if (segment.stick_x.size() == 0 || segment.sample_count() == 0) continue;
      const std::size_t d = domain_index(table, segment.domain);
      const Eigen::Index samples = segment.sample_count();
      const Eigen::Index frames = std::min<Eigen::Index>(samples, 5);
      for (Eigen::Index f = 0; f < frames; ++f) {
        const Eigen::Index i = frames == 1 ? 0 : f * (samples - 1) / (frames - 1);
        if (step + 1 < steps && &segment == &table.trajectories.back() && f == frames - 1) continue;
        for (const auto& link : layout.stick_links) {
          const std::size_t g = static_cast<std::size_t>(std::find(groups.begin(), groups.end(), link.group) - groups.begin());
          Series& s = by_key[{g, d}];
          const Eigen::Index a = point_index(link.from), b = point_index(link.to);
          const double shift = step * step_length;
          s.x.insert(s.x.end(), {segment.stick_x(i, a) + shift, segment.stick_x(i, b) + shift, kNaN});
          s.y.insert(s.y.end(), {segment.stick_z(i, a), segment.stick_z(i, b), kNaN});
          x_lo = std::min({x_lo, segment.stick_x(i, a) + shift, segment.stick_x(i, b) + shift});
          x_hi = std::max({x_hi, segment.stick_x(i, a) + shift, segment.stick_x(i, b) + shift});
        }
      }
    }
  }
  // Seed 001 Fig. 12's colours by group name, whatever order the layout lists the links in.
  const auto group_color = [](const std::string& group, std::size_t index) -> Color {
    if (group == "stance leg") return {0.80, 0.10, 0.10, 1.0};
    if (group == "swing leg") return {0.10, 0.25, 0.80, 1.0};
    if (group == "torso") return {0.15, 0.15, 0.15, 1.0};
    return palette(index);
  };
  Axes axes;
  axes.x_label = "x (m)";
  axes.y_label = "z (m)";
  axes.equal_aspect = true;
  Series ground;
  ground.label = "ground";
  ground.x = {x_lo - 0.1, x_hi + 0.1};
  ground.y = {0.0, 0.0};
  ground.color = kGray;
  ground.line_width = 1.0;
  axes.series.push_back(ground);
  for (auto& [key, series] : by_key) {
    const auto [g, d] = key;
    Color c = group_color(groups[g], g);
    c.a = d == 0 ? 0.45 : 1.0;
    series.color = c;
    series.line_width = 1.6;
    series.label = groups[g] + " (" + table.domains[d].name + ")";
    axes.series.push_back(std::move(series));
  }
  Figure figure;
  figure.title = "Stick figures of " + std::to_string(steps) + (steps == 1 ? " step: " : " steps: ") +
                 table.identity.robot_name;
  figure.panels.push_back(std::move(axes));
  figure.width = 1200;
  figure.height = 560;
  return figure;
}

Figure gait_figure(const io::GaitTable& table, GaitPlot what, const GaitPlotOptions& options) {
  Figure figure;
  switch (what) {
    case GaitPlot::eigenvalues:
      figure = eigenvalue_figure(table);
      break;
    case GaitPlot::phase:
      figure = phase_portrait_figure(table, options.coordinates);
      break;
    case GaitPlot::torques:
      figure = torque_figure(table);
      break;
    case GaitPlot::grf:
      figure = ground_force_figure(table);
      break;
    case GaitPlot::outputs:
      figure = output_figure(table);
      break;
    case GaitPlot::stick:
      figure = stick_figure(table, options.steps);
      break;
  }
  if (options.width > 0) figure.width = options.width;
  if (options.height > 0) figure.height = options.height;
  return figure;
}

}  // namespace gait::plot
