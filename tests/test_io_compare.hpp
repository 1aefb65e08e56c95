#pragma once
// Field-by-field exact comparison of two gait tables for the io tests, written independently
// of the library so that a field forgotten by the writer or reader shows up as a difference.
#include <Eigen/Dense>

#include <string>
#include <vector>

#include "gait/io/gait_table.hpp"

namespace gait::test {

class TableDiff {
 public:
  std::vector<std::string> differences;

  void text(const std::string& where, const std::string& a, const std::string& b) {
    if (a != b) differences.push_back(where + ": '" + a.substr(0, 60) + "' vs '" + b.substr(0, 60) + "'");
  }
  void names(const std::string& where, const std::vector<std::string>& a, const std::vector<std::string>& b) {
    if (a != b) differences.push_back(where + ": name lists differ");
  }
  void number(const std::string& where, double a, double b) {
    if (!(a == b)) differences.push_back(where + ": " + std::to_string(a) + " vs " + std::to_string(b));
  }
  template <typename A, typename B>
  void matrix(const std::string& where, const A& a, const B& b) {
    if (a.rows() != b.rows() || a.cols() != b.cols()) {
      differences.push_back(where + ": shapes differ");
      return;
    }
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      for (Eigen::Index j = 0; j < a.cols(); ++j)
        if (!(a(i, j) == b(i, j))) {
          differences.push_back(where + ": entry (" + std::to_string(i) + ", " + std::to_string(j) + ") differs");
          return;
        }
  }
  void named(const std::string& where, const io::NamedVector& a, const io::NamedVector& b) {
    names(where + ".names", a.names, b.names);
    names(where + ".units", a.units, b.units);
    matrix(where + ".values", a.values, b.values);
  }
  void poincare(const std::string& where, const std::optional<io::PoincareAnalysis>& a,
                const std::optional<io::PoincareAnalysis>& b) {
    if (a.has_value() != b.has_value()) {
      differences.push_back(where + ": present in one only");
      return;
    }
    if (!a) return;
    names(where + ".state_names", a->state_names, b->state_names);
    matrix(where + ".jacobian", a->jacobian, b->jacobian);
    matrix(where + ".jacobian_fd", a->jacobian_fd, b->jacobian_fd);
    matrix(where + ".eigenvalues", a->eigenvalues, b->eigenvalues);
    number(where + ".spectral_radius", a->spectral_radius, b->spectral_radius);
  }
};

/// Every difference between two tables; empty if they are identical. With `ignore_created`,
/// the creation time stamp is not compared.
inline std::vector<std::string> table_differences(const io::GaitTable& a, const io::GaitTable& b,
                                                  bool ignore_created = false) {
  TableDiff d;
  d.text("robot_name", a.identity.robot_name, b.identity.robot_name);
  d.text("robot_file_text", a.identity.robot_file_text, b.identity.robot_file_text);
  d.text("problem_name", a.identity.problem_name, b.identity.problem_name);
  d.text("problem_file_text", a.identity.problem_file_text, b.identity.problem_file_text);
  d.text("toolkit_version", a.identity.toolkit_version, b.identity.toolkit_version);
  if (!ignore_created) d.text("created", a.identity.created, b.identity.created);

  d.names("coordinate_names", a.layout.coordinate_names, b.layout.coordinate_names);
  d.names("coordinate_units", a.layout.coordinate_units, b.layout.coordinate_units);
  d.names("input_names", a.layout.input_names, b.layout.input_names);
  d.names("input_units", a.layout.input_units, b.layout.input_units);
  d.names("ground_force_names", a.layout.ground_force_names, b.layout.ground_force_names);
  d.names("ground_force_units", a.layout.ground_force_units, b.layout.ground_force_units);
  d.names("stick_point_names", a.layout.stick_point_names, b.layout.stick_point_names);
  if (a.layout.stick_links.size() != b.layout.stick_links.size()) {
    d.differences.push_back("stick_links: counts differ");
  } else {
    for (std::size_t i = 0; i < a.layout.stick_links.size(); ++i) {
      const auto &la = a.layout.stick_links[i], &lb = b.layout.stick_links[i];
      d.text("stick_link from", la.from, lb.from);
      d.text("stick_link to", la.to, lb.to);
      d.text("stick_link group", la.group, lb.group);
    }
  }

  if (a.domains.size() != b.domains.size()) {
    d.differences.push_back("domains: counts differ");
  } else {
    for (std::size_t i = 0; i < a.domains.size(); ++i) {
      const io::Domain &x = a.domains[i], &y = b.domains[i];
      const std::string w = "domain " + x.name;
      d.text(w + ".name", x.name, y.name);
      d.matrix(w + ".phase.coefficients", x.phase.coefficients, y.phase.coefficients);
      d.number(w + ".phase.offset", x.phase.offset, y.phase.offset);
      d.text(w + ".phase.unit", x.phase.unit, y.phase.unit);
      d.number(w + ".theta_plus", x.theta_plus, y.theta_plus);
      d.number(w + ".theta_minus", x.theta_minus, y.theta_minus);
      d.names(w + ".output_names", x.output_names, y.output_names);
      d.names(w + ".output_units", x.output_units, y.output_units);
      d.matrix(w + ".alpha", x.alpha, y.alpha);
      if (x.subphases.size() != y.subphases.size()) {
        d.differences.push_back(w + ".subphases: counts differ");
        continue;
      }
      for (std::size_t k = 0; k < x.subphases.size(); ++k) {
        const std::string ws = w + ".subphase " + x.subphases[k].name;
        d.text(ws + ".name", x.subphases[k].name, y.subphases[k].name);
        d.number(ws + ".theta_begin", x.subphases[k].theta_begin, y.subphases[k].theta_begin);
        d.number(ws + ".theta_end", x.subphases[k].theta_end, y.subphases[k].theta_end);
        d.named(ws + ".parameters", x.subphases[k].parameters, y.subphases[k].parameters);
      }
    }
  }
  d.named("parameters", a.parameters, b.parameters);
  d.named("event_parameters", a.event_parameters, b.event_parameters);
  d.named("metrics", a.metrics, b.metrics);
  d.names("limits.names", a.limits.names, b.limits.names);
  d.names("limits.units", a.limits.units, b.limits.units);
  d.matrix("limits.lower", a.limits.lower, b.limits.lower);
  d.matrix("limits.upper", a.limits.upper, b.limits.upper);

  if (a.fixed_point.has_value() != b.fixed_point.has_value()) {
    d.differences.push_back("fixed_point: present in one only");
  } else if (a.fixed_point) {
    d.text("fixed_point.section", a.fixed_point->section, b.fixed_point->section);
    d.names("fixed_point.state_names", a.fixed_point->state_names, b.fixed_point->state_names);
    d.names("fixed_point.state_units", a.fixed_point->state_units, b.fixed_point->state_units);
    d.matrix("fixed_point.state", a.fixed_point->state, b.fixed_point->state);
  }
  d.poincare("restricted_map", a.restricted_map, b.restricted_map);
  d.poincare("full_order_map", a.full_order_map, b.full_order_map);

  if (a.lqr.has_value() != b.lqr.has_value()) {
    d.differences.push_back("lqr: present in one only");
  } else if (a.lqr) {
    const io::LqrDesign &x = *a.lqr, &y = *b.lqr;
    d.names("lqr.state_names", x.state_names, y.state_names);
    d.names("lqr.parameter_names", x.parameter_names, y.parameter_names);
    d.matrix("lqr.A", x.A, y.A);
    d.matrix("lqr.B", x.B, y.B);
    d.matrix("lqr.gain", x.gain, y.gain);
    d.matrix("lqr.Q", x.Q, y.Q);
    d.matrix("lqr.R", x.R, y.R);
    d.matrix("lqr.closed_loop_eigenvalues", x.closed_loop_eigenvalues, y.closed_loop_eigenvalues);
    d.number("lqr.spectral_radius", x.spectral_radius, y.spectral_radius);
    d.number("lqr.riccati_residual", x.riccati_residual, y.riccati_residual);
  }
  if (a.solver.has_value() != b.solver.has_value()) {
    d.differences.push_back("solver: present in one only");
  } else if (a.solver) {
    const io::SolverStats &x = *a.solver, &y = *b.solver;
    d.text("solver.name", x.name, y.name);
    d.text("solver.status", x.status, y.status);
    d.number("solver.iterations", static_cast<double>(x.iterations), static_cast<double>(y.iterations));
    d.number("solver.function_evaluations", static_cast<double>(x.function_evaluations),
             static_cast<double>(y.function_evaluations));
    d.number("solver.gradient_evaluations", static_cast<double>(x.gradient_evaluations),
             static_cast<double>(y.gradient_evaluations));
    d.number("solver.wall_time", x.wall_time, y.wall_time);
    d.number("solver.objective", x.objective, y.objective);
    d.number("solver.constraint_violation", x.constraint_violation, y.constraint_violation);
  }

  if (a.trajectories.size() != b.trajectories.size()) {
    d.differences.push_back("trajectories: counts differ");
  } else {
    for (std::size_t i = 0; i < a.trajectories.size(); ++i) {
      const io::TrajectorySegment &x = a.trajectories[i], &y = b.trajectories[i];
      const std::string w = "trajectory " + x.name;
      d.text(w + ".name", x.name, y.name);
      d.text(w + ".domain", x.domain, y.domain);
      d.matrix(w + ".t", x.t, y.t);
      d.matrix(w + ".q", x.q, y.q);
      d.matrix(w + ".dq", x.dq, y.dq);
      d.matrix(w + ".u", x.u, y.u);
      d.matrix(w + ".ground_force", x.ground_force, y.ground_force);
      d.matrix(w + ".y", x.y, y.y);
      d.matrix(w + ".stick_x", x.stick_x, y.stick_x);
      d.matrix(w + ".stick_z", x.stick_z, y.stick_z);
    }
  }
  return d.differences;
}

inline std::string join_lines(const std::vector<std::string>& lines) {
  std::string text;
  for (const auto& line : lines) text += line + "\n";
  return text;
}

}  // namespace gait::test
