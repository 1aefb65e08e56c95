#pragma once
// A synthetic gait table for the io and plot tests: every part of the schema filled with data
// generated from simple formulas (sinusoids, two-link inverse kinematics, a random Jacobian with
// its eigenvalues from Eigen). It is not a robot and not a solution of any dynamics: it only has
// the shapes, names and units a real MABEL running gait would have.
#include <Eigen/Dense>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gait/io/gait_table.hpp"

namespace gait::test {

struct SyntheticOptions {
  double speed = 1.3;          ///< m/s; Bézier coefficients and parameters depend on it affinely
  bool with_stability = true;  ///< fixed point, restricted and full-order Poincaré analyses
  bool with_lqr = true;
  bool with_solver = true;
  bool with_trajectories = true;
  int stance_samples = 40;
  int flight_samples = 25;
};

/// Coefficient matrix α(v) = base + v · slope, the affine dependence on speed used to test
/// interpolation in gait libraries; `seed` makes different domains differ.
inline Eigen::MatrixXd synthetic_alpha(int outputs, int degree, double speed, int seed) {
  Eigen::MatrixXd alpha(outputs, degree + 1);
  for (int i = 0; i < outputs; ++i)
    for (int k = 0; k <= degree; ++k)
      alpha(i, k) = 0.1 * (i + 1) * std::sin(0.7 * k + seed) + speed * 0.01 * (k + 1) * (i - 1.5);
  return alpha;
}

inline double synthetic_subphase_switch(double speed) { return 1.55 + 0.02 * speed; }

/// Two-link inverse kinematics (thigh and shin of length `link`), knee bending forward of the
/// hip–toe line: returns the knee position.
inline Eigen::Vector2d synthetic_knee(const Eigen::Vector2d& hip, const Eigen::Vector2d& toe, double link) {
  const Eigen::Vector2d d = toe - hip;
  const double r = std::min(d.norm(), 2.0 * link * 0.999);
  const double h = std::sqrt(link * link - 0.25 * r * r);
  const Eigen::Vector2d mid = hip + 0.5 * d.normalized() * r;
  const Eigen::Vector2d normal(-d.y(), d.x());
  return mid - h * normal.normalized() * (d.y() < 0 ? 1.0 : -1.0);
}

inline io::GaitTable synthetic_gait_table(const SyntheticOptions& options = {}) {
  const double v = options.speed;
  io::GaitTable table;
  table.identity.robot_name = "synthetic-biped";
  table.identity.robot_file_text = "# synthetic robot used by the io tests\nname = \"synthetic-biped\"\n";
  table.identity.problem_name = "synthetic-running";
  table.identity.problem_file_text = "speed = " + std::to_string(v) + "\n";
  table.identity.created = "2026-01-02T03:04:05Z";

  io::Layout& layout = table.layout;
  layout.coordinate_names = {"q_LA_st", "q_mLS_st", "q_Bsp_st", "q_LA_sw", "q_mLS_sw",
                             "q_Bsp_sw", "q_Tor", "p_h", "p_v"};
  layout.coordinate_units = {"rad", "rad", "rad", "rad", "rad", "rad", "rad", "m", "m"};
  layout.input_names = {"u_LA_st", "u_mLS_st", "u_LA_sw", "u_mLS_sw"};
  layout.input_units = {"N*m", "N*m", "N*m", "N*m"};
  layout.ground_force_names = {"F_T", "F_N"};
  layout.ground_force_units = {"N", "N"};
  layout.stick_point_names = {"hip", "knee_st", "toe_st", "knee_sw", "toe_sw", "torso_top"};
  layout.stick_links = {{"hip", "knee_st", "stance leg"}, {"knee_st", "toe_st", "stance leg"},
                        {"hip", "knee_sw", "swing leg"},  {"knee_sw", "toe_sw", "swing leg"},
                        {"hip", "torso_top", "torso"}};
  const int n = 9;

  io::Domain stance;
  stance.name = "stance";
  stance.phase.coefficients = Eigen::VectorXd::Zero(n);
  stance.phase.coefficients[0] = -1.0;
  stance.phase.coefficients[6] = -1.0;
  stance.phase.offset = M_PI;
  stance.phase.unit = "rad";
  stance.theta_plus = 1.35;
  stance.theta_minus = 1.85;
  stance.output_names = {"q_LA_sw", "q_mLS_sw", "q_Tor"};
  stance.output_units = {"rad", "rad", "rad"};
  stance.alpha = synthetic_alpha(3, 5, v, 0);
  const double theta_switch = synthetic_subphase_switch(v);
  io::Subphase compression{"compression", stance.theta_plus, theta_switch, {}};
  compression.parameters.add("k_vc", 1500.0 + 100.0 * v, "N*m/rad");
  compression.parameters.add("qbar_mLS", 0.2 + 0.01 * v, "rad");
  io::Subphase decompression{"decompression", theta_switch, stance.theta_minus, {}};
  decompression.parameters.add("k_vc", 1700.0 + 50.0 * v, "N*m/rad");
  decompression.parameters.add("qbar_mLS", 0.25 - 0.01 * v, "rad");
  stance.subphases = {compression, decompression};

  io::Domain flight;
  flight.name = "flight";
  flight.phase.coefficients = Eigen::VectorXd::Zero(n);
  flight.phase.coefficients[7] = 1.0;
  flight.phase.offset = 0.0;
  flight.phase.unit = "m";
  // Flight phase θ = p_h runs over the hip's travel in flight (the synthetic step time is 0.525 s).
  flight.theta_plus = v * 0.69 * 0.525;
  flight.theta_minus = v * 0.525;
  flight.output_names = {"q_LA_st", "q_mLS_st", "q_mLS_sw", "q_LA_sw_abs"};
  flight.output_units = {"rad", "rad", "rad", "rad"};
  flight.alpha = synthetic_alpha(4, 6, v, 3);
  table.domains = {stance, flight};

  table.parameters.add("epsilon", 0.1, "1");
  table.parameters.add("K_P", 100.0, "1/s^2");
  table.parameters.add("K_D", 20.0, "1/s");
  const std::vector<std::string> beta_names = {"k_vc_sc", "qbar_mLS_sc", "k_vc_sd", "qbar_mLS_sd",
                                               "theta_td", "delta_theta_sc_sd", "torso_offset"};
  const std::vector<std::string> beta_units = {"N*m/rad", "rad", "N*m/rad", "rad", "rad", "rad", "rad"};
  for (std::size_t i = 0; i < beta_names.size(); ++i)
    table.event_parameters.add(beta_names[i], 0.1 * (i + 1) + 0.01 * v, beta_units[i]);
  const double step_time = 0.525;
  table.metrics.add("speed", v, "m/s");
  table.metrics.add("step_length", v * step_time, "m");
  table.metrics.add("step_time", step_time, "s");
  table.metrics.add("stance_fraction", 0.69, "1");
  table.metrics.add("flight_fraction", 0.31, "1");
  table.metrics.add("cost", 120.0 + 3.0 * v, "N^2*m*s");
  for (const auto& input : layout.input_names) table.limits.add(input, -30.0, 30.0, "N*m");
  table.limits.add("q_Bsp_st", -0.5, 0.0, "rad");

  std::mt19937 random(42);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  const auto random_matrix = [&](Eigen::Index rows, Eigen::Index cols) {
    Eigen::MatrixXd m(rows, cols);
    for (Eigen::Index i = 0; i < rows; ++i)
      for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = uniform(random);
    return m;
  };
  const auto analyse = [&](const std::vector<std::string>& names, double scale) {
    io::PoincareAnalysis map;
    map.state_names = names;
    const auto size = static_cast<Eigen::Index>(names.size());
    map.jacobian = scale * random_matrix(size, size);
    map.jacobian_fd = map.jacobian + 1e-7 * random_matrix(size, size);
    map.eigenvalues = Eigen::EigenSolver<Eigen::MatrixXd>(map.jacobian).eigenvalues();
    map.spectral_radius = map.eigenvalues.cwiseAbs().maxCoeff();
    return map;
  };
  const std::vector<std::string> restricted_names = {"q_mLS_st", "q_Bsp_st", "dtheta", "dq_mLS_st", "dq_Bsp_st"};
  std::vector<std::string> full_names;
  for (const auto& c : layout.coordinate_names)
    if (c != "q_Bsp_sw") full_names.push_back(c);
  for (const auto& c : layout.coordinate_names)
    if (c != "q_Bsp_sw" && c != "p_h") full_names.push_back("d" + c);
  if (options.with_stability) {
    io::FixedPoint fp;
    fp.section = "theta_sc_sd";
    fp.state_names = full_names;
    for (const auto& name : full_names) fp.state_units.push_back(name == "p_h" || name == "p_v" ? "m" : "rad");
    fp.state = Eigen::VectorXd::LinSpaced(static_cast<Eigen::Index>(full_names.size()), -0.3, 0.4);
    table.fixed_point = fp;
    table.restricted_map = analyse(restricted_names, 2.0);
    table.full_order_map = analyse(full_names, 1.5);
  }
  if (options.with_lqr) {
    io::LqrDesign lqr;
    lqr.state_names = full_names;
    lqr.parameter_names = beta_names;
    const auto nx = static_cast<Eigen::Index>(full_names.size());
    const auto np = static_cast<Eigen::Index>(beta_names.size());
    lqr.A = 1.5 * random_matrix(nx, nx);
    lqr.B = random_matrix(nx, np);
    lqr.gain = 0.3 * random_matrix(np, nx);
    lqr.Q = Eigen::MatrixXd::Identity(nx, nx);
    lqr.R = 0.5 * Eigen::MatrixXd::Identity(np, np);
    lqr.closed_loop_eigenvalues = Eigen::EigenSolver<Eigen::MatrixXd>(lqr.A + lqr.B * lqr.gain).eigenvalues();
    lqr.spectral_radius = lqr.closed_loop_eigenvalues.cwiseAbs().maxCoeff();
    lqr.riccati_residual = 3.5e-12;
    table.lqr = lqr;
  }
  if (options.with_solver) {
    io::SolverStats solver;
    solver.name = "ipopt";
    solver.status = "Solve_Succeeded";
    solver.iterations = 57;
    solver.function_evaluations = 63;
    solver.gradient_evaluations = 58;
    solver.wall_time = 12.75;
    solver.objective = 123.5;
    solver.constraint_violation = 2.5e-9;
    table.solver = solver;
  }

  if (options.with_trajectories) {
    const double stance_time = 0.69 * step_time;
    const double link = 0.5;
    const auto coordinates = [&](double t, Eigen::VectorXd& q, Eigen::VectorXd& dq) {
      q.resize(n);
      dq.resize(n);
      const double w = 2.0 * M_PI / step_time;
      for (int j = 0; j < 7; ++j) {
        const double amplitude = 0.05 * (j + 1), phase = 0.4 * j;
        q[j] = amplitude * std::sin(w * t + phase) + 0.1 * j;
        dq[j] = amplitude * w * std::cos(w * t + phase);
      }
      // The stance leg angle makes the stance phase variable θ = π − q_LA_st − q_Tor sweep
      // [θ⁺, θ⁻] linearly during stance, and keeps moving on in flight.
      const double theta_rate = (table.domains[0].theta_minus - table.domains[0].theta_plus) / stance_time;
      const double theta = table.domains[0].theta_plus + theta_rate * t;
      q[0] = M_PI - q[6] - theta;
      dq[0] = -dq[6] - theta_rate;
      q[7] = v * t;
      dq[7] = v;
      q[8] = 0.92 + 0.02 * std::cos(w * t);
      dq[8] = -0.02 * w * std::sin(w * t);
    };
    const auto fill = [&](io::TrajectorySegment& seg, double t0, double t1, int samples, bool in_stance) {
      seg.t = Eigen::VectorXd::LinSpaced(samples, t0, t1);
      seg.q.resize(samples, n);
      seg.dq.resize(samples, n);
      seg.u.resize(samples, 4);
      if (in_stance) seg.ground_force.resize(samples, 2);
      const io::Domain& domain = in_stance ? table.domains[0] : table.domains[1];
      seg.y.resize(samples, static_cast<Eigen::Index>(domain.output_names.size()));
      seg.stick_x.resize(samples, 6);
      seg.stick_z.resize(samples, 6);
      for (int i = 0; i < samples; ++i) {
        const double t = seg.t[i];
        Eigen::VectorXd q, dq;
        coordinates(t, q, dq);
        seg.q.row(i) = q.transpose();
        seg.dq.row(i) = dq.transpose();
        for (int k = 0; k < 4; ++k) seg.u(i, k) = 20.0 * std::sin(9.0 * t + k) * (in_stance ? 1.0 : 0.3);
        if (in_stance) {
          const double s = t / stance_time;
          seg.ground_force(i, 0) = 60.0 * std::sin(2.0 * M_PI * s);
          seg.ground_force(i, 1) = 1400.0 * std::sin(M_PI * s);
        }
        for (Eigen::Index k = 0; k < seg.y.cols(); ++k) seg.y(i, k) = 1e-3 * std::sin(20.0 * t + k);
        const Eigen::Vector2d hip(q[7], q[8]);
        const Eigen::Vector2d toe_st(0.5 * v * stance_time, in_stance ? 0.0 : 0.15 * (t - stance_time));
        const double swing = std::clamp(t / step_time, 0.0, 1.0);
        const Eigen::Vector2d toe_sw(-0.5 * v * stance_time + swing * 2.0 * v * step_time,
                                     0.12 * std::sin(M_PI * swing));
        const Eigen::Vector2d knee_st = synthetic_knee(hip, toe_st, link);
        const Eigen::Vector2d knee_sw = synthetic_knee(hip, toe_sw, link);
        const Eigen::Vector2d torso(hip.x() + 0.6 * std::sin(q[6] * 0.2), hip.y() + 0.6 * std::cos(q[6] * 0.2));
        const Eigen::Vector2d points[6] = {hip, knee_st, toe_st, knee_sw, toe_sw, torso};
        for (int p = 0; p < 6; ++p) {
          seg.stick_x(i, p) = points[p].x();
          seg.stick_z(i, p) = points[p].y();
        }
      }
    };
    io::TrajectorySegment stance_segment;
    stance_segment.name = "0_stance";
    stance_segment.domain = "stance";
    fill(stance_segment, 0.0, stance_time, options.stance_samples, true);
    io::TrajectorySegment flight_segment;
    flight_segment.name = "1_flight";
    flight_segment.domain = "flight";
    fill(flight_segment, stance_time, step_time, options.flight_samples, false);
    table.trajectories = {stance_segment, flight_segment};
  }
  return table;
}

}  // namespace gait::test
