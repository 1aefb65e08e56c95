#pragma once
// Helpers shared by the HZD closed-loop tests (test_hzd_*.cpp): loading the shipped problem files
// and finding guards and events by name.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <utility>
#include <vector>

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

/// A finite-difference reference with an error estimate for every entry.
struct DifferenceReference {
  Eigen::MatrixXd value;  ///< m × k
  Eigen::MatrixXd error;  ///< m × k, estimated |value − true derivative|
};

/// Ridders' extrapolation of central differences (Numerical Recipes, 3rd ed., §5.7), per entry:
/// columns are differenced with steps h_i = h0 max(1, |x_k|) / shrink^i, i < table, extrapolated
/// to h → 0 in a Neville tableau in h², and each entry keeps the tableau value with the smallest
/// error estimate (the entry stops once its tableau starts to diverge).
inline DifferenceReference ridders_tableau(const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& f,
                                           const Eigen::VectorXd& x, Eigen::Index m, double h0, double shrink = 1.4,
                                           int table = 10) {
  const Eigen::Index k_count = x.size();
  DifferenceReference out{Eigen::MatrixXd::Zero(m, k_count), Eigen::MatrixXd::Constant(m, k_count, 1e300)};
  const auto T = static_cast<size_t>(table);
  std::vector<std::vector<Eigen::VectorXd>> a(T, std::vector<Eigen::VectorXd>(T));
  Eigen::VectorXd xs = x, fp(m), fm(m);
  for (Eigen::Index k = 0; k < k_count; ++k) {
    std::vector<bool> active(static_cast<size_t>(m), true);
    double h = h0 * std::max(1.0, std::abs(x[k]));
    for (size_t i = 0; i < T; ++i, h /= shrink) {
      xs[k] = x[k] + h;
      f(xs, fp);
      xs[k] = x[k] - h;
      f(xs, fm);
      xs[k] = x[k];
      a[i][0] = (fp - fm) / (2.0 * h);
      double factor = shrink * shrink;
      for (size_t j = 1; j <= i; ++j, factor *= shrink * shrink)
        a[i][j] = (factor * a[i][j - 1] - a[i - 1][j - 1]) / (factor - 1.0);
      for (Eigen::Index r = 0; r < m; ++r) {
        if (!active[static_cast<size_t>(r)]) continue;
        for (size_t j = 1; j <= i; ++j) {
          const double value = a[i][j][r];
          const double error = std::max(std::abs(value - a[i][j - 1][r]), std::abs(value - a[i - 1][j - 1][r]));
          if (error <= out.error(r, k)) {
            out.error(r, k) = error;
            out.value(r, k) = value;
          }
        }
        if (i > 0 && std::abs(a[i][i][r] - a[i - 1][i - 1][r]) >= 2.0 * out.error(r, k)) active[static_cast<size_t>(r)] = false;
      }
    }
  }
  return out;
}

/// Ridders references from two starting steps, h0 = 1e-3 and 1e-4 (relative to max(1, |x_k|)).
/// MABEL's rows mix spring-stiff accelerations (~1e5) with entries a millionth of that size: one
/// fixed step is either truncation-limited for the large entries or rounding-limited for the
/// small ones, while the per-entry extrapolation resolves both and says how far each entry can be
/// trusted. Its one blind spot is a kink inside the larger steps (a Bézier polynomial continued
/// by its Taylor expansion just past s = 0, an inequality penalty switching on): the tableau is
/// then confidently wrong. So the smaller start wins, unless the larger one has the smaller error
/// estimate and both agree within three times their estimates (then the kink is not there).
inline DifferenceReference ridders_jacobian(const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& f,
                                            const Eigen::VectorXd& x, Eigen::Index m) {
  const DifferenceReference large = ridders_tableau(f, x, m, 1e-3);
  DifferenceReference out = ridders_tableau(f, x, m, 1e-4);
  for (Eigen::Index i = 0; i < out.value.size(); ++i) {
    const bool agree = std::abs(large.value(i) - out.value(i)) <= 3.0 * (large.error(i) + out.error(i));
    if (agree && large.error(i) < out.error(i)) {
      out.value(i) = large.value(i);
      out.error(i) = large.error(i);
    }
  }
  return out;
}

/// Ridders references of the closed loop's local derivatives: flow (n × n, n × np), one guard
/// (1 × n, 1 × np), reset (n × n, n × np).
inline std::pair<DifferenceReference, DifferenceReference> ridders_flow(const sim::HybridSystem& s, int d,
                                                                        const Eigen::VectorXd& x, const Eigen::VectorXd& p) {
  const Eigen::Index n = s.state_dim();
  return {ridders_jacobian([&](const Eigen::VectorXd& xs, Eigen::VectorXd& f) { s.flow(d, 0.0, xs, p, f); }, x, n),
          ridders_jacobian([&](const Eigen::VectorXd& ps, Eigen::VectorXd& f) { s.flow(d, 0.0, x, ps, f); }, p, n)};
}
inline std::pair<DifferenceReference, DifferenceReference> ridders_guard(const sim::HybridSystem& s, int d, int g,
                                                                         const Eigen::VectorXd& x, const Eigen::VectorXd& p) {
  auto one = [&s, d, g](const Eigen::VectorXd& xs, const Eigen::VectorXd& ps, Eigen::VectorXd& out) {
    Eigen::VectorXd all(s.num_guards(d));
    s.guards(d, 0.0, xs, ps, all);
    out.resize(1);
    out[0] = all[g];
  };
  return {ridders_jacobian([&](const Eigen::VectorXd& xs, Eigen::VectorXd& out) { one(xs, p, out); }, x, 1),
          ridders_jacobian([&](const Eigen::VectorXd& ps, Eigen::VectorXd& out) { one(x, ps, out); }, p, 1)};
}
inline std::pair<DifferenceReference, DifferenceReference> ridders_reset(const sim::HybridSystem& s, int d, int g,
                                                                         const Eigen::VectorXd& x, const Eigen::VectorXd& p) {
  const Eigen::Index n = s.state_dim();
  return {ridders_jacobian([&](const Eigen::VectorXd& xs, Eigen::VectorXd& out) { s.reset(d, g, xs, p, out); }, x, n),
          ridders_jacobian([&](const Eigen::VectorXd& ps, Eigen::VectorXd& out) { s.reset(d, g, x, ps, out); }, p, n)};
}

/// An analytic derivative against a DifferenceReference. Entries are significant when
/// |R_ij| > negligible · max_k |R_ik| (rows mix angles, rates and integrals of very different
/// size); of those, an entry is resolved when the reference's error estimate is at most a tenth of
/// the tolerance, tolerance · |R_ij| / 10.
struct DerivativeCheck {
  double worst_resolved = 0.0;  ///< max |A − R| / |R| over resolved entries
  double worst_excess = -1.0;   ///< max of |A − R| − (tolerance |R| + 3 error + roundoff floor): ≤ 0 when all agree
  int significant = 0;
  int resolved = 0;
  std::string where;            ///< "row i, column j" of worst_resolved
  std::string excess_where;     ///< the same for worst_excess
};

/// A difference quotient also carries the roundoff of the function's values divided by its step,
/// which Ridders' estimate does not see: MABEL's liftoff reset (its contact solves) gives the
/// entry at 2.7e-5 of its row a reference 2.2e-11 = 8.8e-11 of the row's largest entry away from
/// the analytic value, which itself moves by less than 1e-17 when the state moves by 1e-15. So
/// kReferenceRoundoff · max_k |R_ik| is allowed on top of every entry's tolerance: it matters only
/// for entries below 3e-4 of the row's largest, and a wrong derivative is off by O(1).
inline constexpr double kReferenceRoundoff = 3e-10;

inline std::string format_number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

inline DerivativeCheck compare_with_reference(const Eigen::MatrixXd& analytic, const DifferenceReference& reference,
                                              double negligible, double tolerance) {
  DerivativeCheck out;
  const auto& R = reference.value;
  for (Eigen::Index i = 0; i < R.rows(); ++i) {
    const double scale = R.row(i).cwiseAbs().maxCoeff();
    for (Eigen::Index j = 0; j < R.cols(); ++j) {
      const double r = std::abs(R(i, j));
      if (r == 0.0 || r <= negligible * scale) continue;
      ++out.significant;
      const double difference = std::max(0.0, std::abs(analytic(i, j) - R(i, j)) - kReferenceRoundoff * scale);
      const double excess = difference - (tolerance * r + 3.0 * reference.error(i, j));
      if (excess > out.worst_excess) {
        out.worst_excess = excess;
        out.excess_where = "row " + std::to_string(i) + ", column " + std::to_string(j) + ": analytic " +
                           format_number(analytic(i, j)) + ", reference " + format_number(R(i, j)) + " ± " +
                           format_number(reference.error(i, j)) + " (row scale " + format_number(scale) + ")";
      }
      if (reference.error(i, j) > 0.1 * tolerance * r) continue;
      ++out.resolved;
      if (difference / r > out.worst_resolved) {
        out.worst_resolved = difference / r;
        out.where = "row " + std::to_string(i) + ", column " + std::to_string(j);
      }
    }
  }
  return out;
}

/// gtest assertion: resolved entries within tolerance, every significant entry within tolerance
/// plus three times its reference error, and at least `coverage` of the significant entries resolved.
inline void expect_matches(const Eigen::MatrixXd& analytic, const DifferenceReference& reference, double negligible,
                           double tolerance, double coverage, const std::string& what) {
  ASSERT_EQ(analytic.rows(), reference.value.rows()) << what;
  ASSERT_EQ(analytic.cols(), reference.value.cols()) << what;
  const DerivativeCheck c = compare_with_reference(analytic, reference, negligible, tolerance);
  EXPECT_LT(c.worst_resolved, tolerance) << what << ": " << c.where;
  EXPECT_LE(c.worst_excess, 0.0) << what << ": " << c.excess_where;
  EXPECT_GE(c.resolved, coverage * c.significant) << what << ": " << c.resolved << " of " << c.significant << " resolved";
}

/// Outcome of comparing exact step sensitivities with central differences.
struct SensitivityCheck {
  double worst_resolved = 0.0;  ///< max relative error on entries the differences resolve to 1e-6
  double worst_excess = 0.0;    ///< max of |exact − FD| − (1e-5 |FD| + 3 FD error estimate) (≤ 0: all agree)
  int significant = 0;          ///< entries above the negligible level of their row
  int resolved = 0;             ///< of those, entries whose FD error estimate is ≤ 1e-6 |FD|
  std::string worst_entry;      ///< row / column of worst_resolved
  std::string excess_entry;     ///< row / column of worst_excess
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

/// The same comparison along directions instead of coordinate columns: the step map's directional
/// derivatives (J_x v_x + J_p v_p, and for t_f) by Richardson-combined central differences with
/// steps h and 2h along v (z + step v), against the exact Jacobian times v. Each column of
/// `directions` is one v over z = (x0, p); a direction mixes the columns of one kind (initial
/// state, memory, one parameter block) with random weights, so that a wrong column shows up
/// without differencing every column. |D_h − D_2h| bounds the reference error both where the
/// differences converge as h² and where a kink makes them converge as h only.
inline SensitivityCheck check_step_directions(const ClosedLoop& loop, int domain, const Eigen::VectorXd& x0,
                                              const Eigen::VectorXd& p, const sim::StopCondition& stop,
                                              const sim::StepJacobians& exact, const Eigen::MatrixXd& directions,
                                              const std::vector<std::string>& direction_names,
                                              const sim::SimulationOptions& options, double h, double negligible) {
  const int nx = static_cast<int>(x0.size());
  const int rows = nx + 1;
  sim::Simulator simulator(loop, options);
  auto run = [&](const Eigen::VectorXd& v, double step) {
    const Eigen::VectorXd x = x0 + step * v.head(nx);
    const Eigen::VectorXd pp = p + step * v.tail(p.size());
    const auto r = simulator.run(domain, 0.0, x, pp, stop);
    EXPECT_TRUE(r.reached_stop()) << "perturbed run: " << r.message << r.terminal_reason;
    Eigen::VectorXd out(rows);
    out << r.final_state, r.final_time;
    return out;
  };
  const auto nd = directions.cols();
  Eigen::MatrixXd E(rows, nd), R(rows, nd), est(rows, nd);
  for (Eigen::Index c = 0; c < nd; ++c) {
    const Eigen::VectorXd v = directions.col(c);
    const Eigen::VectorXd d1 = (run(v, h) - run(v, -h)) / (2 * h);
    const Eigen::VectorXd d2 = (run(v, 2 * h) - run(v, -2 * h)) / (4 * h);
    R.col(c) = (4 * d1 - d2) / 3;
    est.col(c) = (d1 - d2).cwiseAbs();
    E.col(c).head(nx) = exact.dxf_dx0 * v.head(nx) + exact.dxf_dp * v.tail(p.size());
    E(nx, c) = exact.dtf_dx0.dot(v.head(nx)) + exact.dtf_dp.dot(v.tail(p.size()));
  }
  SensitivityCheck out;
  out.worst_excess = -1.0;
  for (int i = 0; i < rows; ++i) {
    // A row whose entries are all tiny is integration noise (acc.normal_force with F_min = 0 only
    // integrates the overshoot of F_N below 0 at liftoff): its row scale is floored at 1e-4, so
    // that entries below negligible · 1e-4 count as negligible in absolute terms too.
    const double scale = std::max(R.row(i).cwiseAbs().maxCoeff(), 1e-4);
    for (Eigen::Index c = 0; c < nd; ++c) {
      const double r = std::abs(R(i, c));
      if (r == 0.0 || r <= negligible * scale) continue;
      ++out.significant;
      const double difference = std::abs(E(i, c) - R(i, c));
      const std::string where = (i < nx ? loop.state_layout().names[static_cast<size_t>(i)] : std::string("t_f")) +
                                " along " + direction_names[static_cast<size_t>(c)] + " (exact " +
                                std::to_string(E(i, c)) + ", differences " + std::to_string(R(i, c)) + " ± " +
                                std::to_string(est(i, c)) + ")";
      const double excess = difference - (1e-5 * r + 3.0 * est(i, c));
      if (excess > out.worst_excess) {
        out.worst_excess = excess;
        out.excess_entry = where;
      }
      if (est(i, c) > 1e-6 * r) continue;
      ++out.resolved;
      if (difference / r > out.worst_resolved) {
        out.worst_resolved = difference / r;
        out.worst_entry = where;
      }
    }
  }
  return out;
}

}  // namespace gait::hzd::testing
