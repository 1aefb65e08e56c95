#pragma once
// Helpers shared by the HZD closed-loop tests (test_hzd_*.cpp): loading the shipped problem files
// and finding guards and events by name.
#include <gtest/gtest.h>

#include <string>

#include "gait/hzd/problem.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::hzd::testing {

inline std::string problem_path(const std::string& name) { return std::string(GAIT_SOURCE_DIR) + "/problems/" + name; }

/// The guard of `domain` called `name`; fails the test if there is none.
inline int guard(const ClosedLoop& loop, int domain, const std::string& name) {
  const int g = loop.guard_index(domain, name);
  EXPECT_GE(g, 0) << "no guard " << name << " in " << loop.domain_name(domain);
  return g;
}

inline int domain(const ClosedLoop& loop, const std::string& name) {
  const int d = loop.domain_index(name);
  EXPECT_GE(d, 0) << "no domain " << name;
  return d;
}

/// Integrator settings for derivative checks: tight, so that finite differences of whole runs
/// resolve 1e-6 perturbations.
inline sim::SimulationOptions tight_options(bool sensitivities = false) {
  sim::SimulationOptions o;
  o.rel_tol = 1e-12;
  o.abs_tol = 1e-14;
  o.sensitivities = sensitivities;
  o.record_trajectory = false;
  o.max_events = 50;
  o.t_max = 5.0;
  return o;
}

/// max over entries with |R_ij| > negligible · max_k |R_ik| (significant within their row: rows
/// mix angles, rates and integrals of very different size) of |A_ij − R_ij| / |R_ij|.
inline double relative_error_on_significant_entries(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& reference,
                                                    double negligible, Eigen::Index* worst_row = nullptr,
                                                    Eigen::Index* worst_col = nullptr) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < reference.rows(); ++i) {
    const double scale = reference.row(i).cwiseAbs().maxCoeff();
    for (Eigen::Index j = 0; j < reference.cols(); ++j) {
      const double r = std::abs(reference(i, j));
      if (r <= negligible * scale || r == 0.0) continue;
      const double e = std::abs(analytic(i, j) - reference(i, j)) / r;
      if (e > worst) {
        worst = e;
        if (worst_row) *worst_row = i;
        if (worst_col) *worst_col = j;
      }
    }
  }
  return worst;
}

/// Richardson extrapolation of two central differences with steps h and 2h: (4 D_h − D_2h)/3 has
/// an O(h⁴) truncation error, so a step large enough to keep rounding small can be used.
inline Eigen::MatrixXd richardson(const Eigen::MatrixXd& d_h, const Eigen::MatrixXd& d_2h) {
  return (4.0 * d_h - d_2h) / 3.0;
}

/// Richardson-extrapolated finite-difference twins of the closed loop's local derivatives.
inline sim::FlowJacobians fd_flow(const sim::HybridSystem& s, int d, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                  double h = 1e-5) {
  const auto a = sim::finite_difference_flow_jacobians(s, d, 0.0, x, p, h);
  const auto b = sim::finite_difference_flow_jacobians(s, d, 0.0, x, p, 2 * h);
  return {richardson(a.dfdx, b.dfdx), richardson(a.dfdp, b.dfdp)};
}
inline sim::GuardGradients fd_guard(const sim::HybridSystem& s, int d, int g, const Eigen::VectorXd& x,
                                    const Eigen::VectorXd& p, double h = 1e-5) {
  const auto a = sim::finite_difference_guard_gradients(s, d, g, 0.0, x, p, h);
  const auto b = sim::finite_difference_guard_gradients(s, d, g, 0.0, x, p, 2 * h);
  sim::GuardGradients out;
  out.dgdx = richardson(a.dgdx, b.dgdx);
  out.dgdp = richardson(a.dgdp, b.dgdp);
  return out;
}
inline sim::ResetJacobians fd_reset(const sim::HybridSystem& s, int d, int g, const Eigen::VectorXd& x,
                                    const Eigen::VectorXd& p, double h = 1e-5) {
  const auto a = sim::finite_difference_reset_jacobians(s, d, g, x, p, h);
  const auto b = sim::finite_difference_reset_jacobians(s, d, g, x, p, 2 * h);
  return {richardson(a.dx_plus_dx, b.dx_plus_dx), richardson(a.dx_plus_dp, b.dx_plus_dp)};
}

/// Outcome of comparing exact step sensitivities with central differences.
struct SensitivityCheck {
  double worst_resolved = 0.0;  ///< max relative error on entries the differences resolve to 1e-6
  double worst_excess = 0.0;    ///< max of |exact − FD| − (1e-5 |FD| + 3 FD error estimate) (≤ 0: all agree)
  int significant = 0;          ///< entries above the negligible level of their row
  int resolved = 0;             ///< of those, entries whose FD error estimate is ≤ 1e-6 |FD|
  std::string worst_entry;      ///< row / column of worst_resolved
};

/// Central differences of the step map (final state, final time) along selected columns of
/// z = (x0, p) with steps h and 2h (h relative to max(1, |z_k|)), Richardson-combined to
/// R = (4 D_h − D_2h)/3 with the error estimate |D_h − D_2h|, against the exact Jacobians.
/// An entry is significant when |R_ij| > negligible · max over the selected columns of row i.
inline SensitivityCheck check_step_sensitivities(const ClosedLoop& loop, int domain, const Eigen::VectorXd& x0,
                                                 const Eigen::VectorXd& p, const sim::StopCondition& stop,
                                                 const sim::StepJacobians& exact, const std::vector<int>& columns,
                                                 const sim::SimulationOptions& options, double h, double negligible) {
  const int nx = static_cast<int>(x0.size());
  const int rows = nx + 1;
  auto run = [&](int column, double step) {
    Eigen::VectorXd x = x0, pp = p;
    if (column < nx)
      x[column] += step;
    else
      pp[column - nx] += step;
    const auto r = sim::simulate(loop, domain, 0.0, x, pp, stop, options);
    EXPECT_TRUE(r.reached_stop()) << "perturbed run " << column << ": " << r.message << r.terminal_reason;
    Eigen::VectorXd out(rows);
    out << r.final_state, r.final_time;
    return out;
  };
  const int nc = static_cast<int>(columns.size());
  Eigen::MatrixXd E(rows, nc), R(rows, nc), est(rows, nc);
  for (int c = 0; c < nc; ++c) {
    const int k = columns[static_cast<size_t>(c)];
    const double zk = k < nx ? x0[k] : p[k - nx];
    const double step = h * std::max(1.0, std::abs(zk));
    const Eigen::VectorXd d1 = (run(k, step) - run(k, -step)) / (2 * step);
    const Eigen::VectorXd d2 = (run(k, 2 * step) - run(k, -2 * step)) / (4 * step);
    R.col(c) = (4 * d1 - d2) / 3;
    est.col(c) = (d1 - d2).cwiseAbs();
    if (k < nx) {
      E.col(c).head(nx) = exact.dxf_dx0.col(k);
      E(nx, c) = exact.dtf_dx0[k];
    } else {
      E.col(c).head(nx) = exact.dxf_dp.col(k - nx);
      E(nx, c) = exact.dtf_dp[k - nx];
    }
  }
  SensitivityCheck out;
  out.worst_excess = -1.0;
  for (int i = 0; i < rows; ++i) {
    const double scale = R.row(i).cwiseAbs().maxCoeff();
    for (int c = 0; c < nc; ++c) {
      const double r = std::abs(R(i, c));
      if (r == 0.0 || r <= negligible * scale) continue;
      ++out.significant;
      const double difference = std::abs(E(i, c) - R(i, c));
      out.worst_excess = std::max(out.worst_excess, difference - (1e-5 * r + 3.0 * est(i, c)));
      if (est(i, c) > 1e-6 * r) continue;
      ++out.resolved;
      if (difference / r > out.worst_resolved) {
        out.worst_resolved = difference / r;
        const int k = columns[static_cast<size_t>(c)];
        out.worst_entry = (i < nx ? loop.state_layout().names[static_cast<size_t>(i)] : std::string("t_f")) + " / " +
                          (k < nx ? loop.state_layout().names[static_cast<size_t>(k)]
                                  : loop.parameter_layout().entry_name(k - nx));
      }
    }
  }
  return out;
}

}  // namespace gait::hzd::testing
