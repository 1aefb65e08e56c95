#include "restoration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "gait/errors.hpp"

namespace gait::opt::detail {

std::string scientific(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", value);
  return text;
}

double positive_option(const std::string& prefix, const std::string& key, const OptionValue& value) {
  double number = 0.0;
  if (const double* d = std::get_if<double>(&value))
    number = *d;
  else if (const int* i = std::get_if<int>(&value))
    number = *i;
  else
    throw ConfigError(prefix + ": solver option '" + key + "' must be a number");
  if (!(number > 0.0)) throw ConfigError(prefix + ": solver option '" + key + "' must be > 0");
  return number;
}

LmSettings read_lm_settings(const SolverOptions& options, const std::string& prefix,
                            const std::vector<std::string>& ignored) {
  LmSettings s;
  for (const auto& [key, value] : options.solver_specific) {
    if (std::find(ignored.begin(), ignored.end(), key) != ignored.end()) continue;
    double* target = key == "initial_damping" ? &s.initial_damping
                     : key == "max_damping"   ? &s.max_damping
                     : key == "min_progress"  ? &s.min_progress
                                              : nullptr;
    if (target == nullptr) {
      std::string valid = "initial_damping, max_damping, min_progress";
      for (const auto& k : ignored) valid += ", " + k;
      throw ConfigError(prefix + ": unknown solver option '" + key + "' (valid: " + valid + ")");
    }
    *target = positive_option(prefix, key, value);
  }
  if (s.max_damping < s.initial_damping) throw ConfigError(prefix + ": max_damping must be >= initial_damping");
  return s;
}

void scaled_violation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                      Eigen::VectorXd& v, Eigen::VectorXd* active) {
  v.setZero(g.size());
  if (active) active->setZero(g.size());
  for (Eigen::Index i = 0; i < g.size(); ++i) {
    double d = 0.0;
    if (g[i] > upper[i])
      d = g[i] - upper[i];
    else if (g[i] < lower[i])
      d = g[i] - lower[i];
    else
      continue;
    v[i] = d;
    if (active) (*active)[i] = 1.0;
  }
}

namespace {

Restoration restoration(RestorationOutcome outcome, const std::string& why, int iterations, const Eigen::VectorXd& v) {
  Restoration result;
  result.outcome = outcome;
  result.message = why;
  result.iterations = iterations;
  result.violation = v.size() > 0 ? v.cwiseAbs().maxCoeff() : 0.0;
  return result;
}

// The endings both restorations test before each step: feasible, stopped, out of steps.
std::optional<std::pair<RestorationOutcome, std::string>> ending(SolveSession& session, double largest, double tolerance,
                                                                 bool out_of_steps, const char* limit) {
  if (largest <= tolerance) return std::make_pair(RestorationOutcome::feasible, "feasible: largest scaled violation " + scientific(largest));
  if (session.should_stop()) {
    const bool time = session.stop_reason() == SolveSession::StopReason::time_limit;
    return std::make_pair(RestorationOutcome::stopped, std::string(time ? "time limit" : "stop requested"));
  }
  if (out_of_steps) return std::make_pair(RestorationOutcome::iteration_limit, std::string(limit));
  return std::nullopt;
}

}  // namespace

// The residual whose squares the Levenberg–Marquardt steps lower: each row's violation beyond half
// the tolerance. The restoration ends on the largest violation; in ‖v‖², rows already within the
// tolerance would pull back as hard as if they had to be zero, and the least-squares balance
// between them and a violated row can leave that row above the tolerance: from a MABEL gait of
// the library, the feasibility stage stalled at 1.13e-6 against 1e-6 on its speed row, every other
// row within the tolerance, and the solve gave up as infeasible. Rows within
// half the tolerance count as met; a step that pushes one beyond counts against itself.
namespace {
void excess_over_half_tolerance(const Eigen::VectorXd& v, double tolerance, Eigen::VectorXd& e) {
  const double half = 0.5 * tolerance;
  e = v.unaryExpr([half](double d) { return d > half ? d - half : (d < -half ? d + half : 0.0); });
}
}  // namespace

Restoration restore_feasibility(SolveSession& session, Eigen::VectorXd& z, const LmSettings& settings,
                                double tolerance, int max_iterations, bool report, int first_iteration) {
  const Eigen::Index n = session.num_variables(), m = session.num_constraints();
  const auto& structure = session.jacobian_structure();
  const Eigen::VectorXd &lower = session.z_lower(), &upper = session.z_upper();

  z = z.cwiseMax(lower).cwiseMin(upper);
  Eigen::VectorXd g(m), v(m), active(m), values(static_cast<Eigen::Index>(structure.size()));
  Eigen::VectorXd trial(n), g_trial(m), v_trial(m), excess(m), excess_trial(m);
  Eigen::MatrixXd J(m, n);
  Eigen::VectorXd z_previous, g_previous;
  std::vector<double> merits;  // ‖excess‖² at each iterate whose Jacobian was evaluated
  bool has_previous = false;
  double damping = settings.initial_damping;

  auto finish = [&](RestorationOutcome outcome, const std::string& why, int count) {
    return restoration(outcome, why, count, v);
  };
  if (!session.constraints(z.data(), g.data())) {
    v.setConstant(m, std::nan(""));
    return finish(RestorationOutcome::evaluation_error, "the constraints cannot be evaluated at the initial point", 0);
  }
  scaled_violation(g, session.g_lower(), session.g_upper(), v, &active);

  for (int iteration = 0;; ++iteration) {
    const double largest = m > 0 ? v.cwiseAbs().maxCoeff() : 0.0;
    if (report) {
      double f = 0.0;
      if (!session.objective(z.data(), f)) f = std::nan("");
      session.report_iteration(first_iteration + iteration, f, largest);
    }
    if (const auto end = ending(session, largest, tolerance, iteration >= max_iterations, "iteration limit"))
      return finish(end->first, end->second, iteration);

    if (!session.jacobian_values(z.data(), values.data())) {
      // A point whose values are finite but whose sensitivities are not (e.g. a guard crossed
      // tangentially): step back to the previous iterate with more damping.
      if (session.stop_reason() == SolveSession::StopReason::evaluation_error || !has_previous)
        return finish(RestorationOutcome::evaluation_error, "the constraint Jacobian cannot be evaluated", iteration);
      z = z_previous;
      g = g_previous;
      scaled_violation(g, session.g_lower(), session.g_upper(), v, &active);
      damping *= 4.0;
      has_previous = false;
      if (damping > settings.max_damping)
        return finish(RestorationOutcome::evaluation_error, "the constraint Jacobian cannot be evaluated", iteration);
      continue;
    }
    J.setZero();
    for (size_t k = 0; k < structure.size(); ++k)
      J(structure[k].row, structure[k].col) = active[structure[k].row] * values[static_cast<Eigen::Index>(k)];
    excess_over_half_tolerance(v, tolerance, excess);
    const Eigen::VectorXd gradient = J.transpose() * excess;
    // Held variables: at a bound, with the descent direction pointing out of the box.
    for (Eigen::Index j = 0; j < n; ++j) {
      const double room = 1e-12 * std::max(1.0, std::abs(z[j]));
      if ((z[j] <= lower[j] + room && gradient[j] > 0.0) || (z[j] >= upper[j] - room && gradient[j] < 0.0))
        J.col(j).setZero();
    }
    // Stagnation: accepted steps that no longer lower the violation meaningfully.
    const double merit = excess.squaredNorm();
    merits.push_back(merit);
    constexpr size_t window = 5;
    if (merits.size() > window && merits.back() > (1.0 - settings.min_progress) * merits[merits.size() - 1 - window])
      return finish(RestorationOutcome::stalled,
                    "stalled: the violation fell by less than " + scientific(100 * settings.min_progress) +
                        " % over 5 iterations (a local minimum of the violation, largest " + scientific(largest) + ")",
                    iteration);
    const Eigen::MatrixXd normal = J.transpose() * J;
    const Eigen::VectorXd rhs = -(J.transpose() * excess);

    bool accepted = false;
    while (!accepted) {
      Eigen::MatrixXd system = normal;
      system.diagonal().array() += damping * (1.0 + normal.diagonal().array());
      const Eigen::VectorXd step = system.ldlt().solve(rhs);
      trial = (z + step).cwiseMax(lower).cwiseMin(upper);
      // A trial point whose simulation fails (NaN) is a rejected step, not an error.
      if (session.constraints(trial.data(), g_trial.data())) {
        scaled_violation(g_trial, session.g_lower(), session.g_upper(), v_trial, nullptr);
        excess_over_half_tolerance(v_trial, tolerance, excess_trial);
        if (excess_trial.squaredNorm() < merit) {
          z_previous = z;
          g_previous = g;
          has_previous = true;
          z = trial;
          g = g_trial;
          scaled_violation(g, session.g_lower(), session.g_upper(), v, &active);
          damping = std::max(damping / 3.0, 1e-12);
          accepted = true;
          break;
        }
      } else if (session.stop_reason() == SolveSession::StopReason::evaluation_error) {
        return finish(RestorationOutcome::evaluation_error, "evaluation failed at a trial point", iteration);
      }
      if (session.should_stop()) break;
      damping *= 4.0;
      if (damping > settings.max_damping)
        return finish(RestorationOutcome::stalled,
                      "stalled: no step lowers the violation (a local minimum of the violation, largest " +
                          scientific(largest) + ")",
                      iteration);
    }
  }
}

Restoration restore_with_fixed_jacobian(SolveSession& session, Eigen::VectorXd& z, const Eigen::MatrixXd& J,
                                        double tolerance, int max_steps, bool secant_updates) {
  const Eigen::Index n = session.num_variables(), m = session.num_constraints();
  const Eigen::VectorXd &lower = session.z_lower(), &upper = session.z_upper();
  const Eigen::VectorXd &g_lower = session.g_lower(), &g_upper = session.g_upper();
  Eigen::VectorXd g(m), v(m);
  auto finish = [&](RestorationOutcome outcome, const std::string& why, int count) {
    return restoration(outcome, why, count, v);
  };
  z = z.cwiseMax(lower).cwiseMin(upper);
  if (!session.constraints(z.data(), g.data())) {
    v.setConstant(m, std::nan(""));
    return finish(RestorationOutcome::evaluation_error, "the constraints cannot be evaluated at the trial point", 0);
  }
  scaled_violation(g, g_lower, g_upper, v);
  // Below this multiple of the tolerance a correction's change of g is mostly integration noise,
  // and a secant update from it would spoil the matrix along the correction.
  constexpr double kSecantFloor = 30.0;
  Eigen::MatrixXd M = J;  // with secant_updates, J updated along the corrections so far (Broyden)
  bool updated = false;
  Eigen::VectorXd trial(n), g_trial(m), v_trial(m);
  for (int step = 0;; ++step) {
    const double largest = m > 0 ? v.cwiseAbs().maxCoeff() : 0.0;
    if (const auto end = ending(session, largest, tolerance, step >= max_steps, "step limit"))
      return finish(end->first, end->second, step);
    // Rows to correct: every equality (held at its value) and every violated inequality.
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = 0; i < m; ++i)
      if (g_lower[i] == g_upper[i] || v[i] != 0.0) rows.push_back(i);
    Eigen::MatrixXd A(static_cast<Eigen::Index>(rows.size()), n);
    Eigen::VectorXd r(A.rows());
    for (Eigen::Index k = 0; k < A.rows(); ++k) {
      A.row(k) = M.row(rows[static_cast<size_t>(k)]);
      r[k] = v[rows[static_cast<size_t>(k)]];
    }
    // Variables the correction would push through a bound are held there instead (one pass).
    Eigen::VectorXd correction = A.completeOrthogonalDecomposition().solve(-r);
    bool held = false;
    for (Eigen::Index j = 0; j < n; ++j)
      if (z[j] + correction[j] > upper[j] || z[j] + correction[j] < lower[j]) {
        A.col(j).setZero();
        held = true;
      }
    if (held) correction = A.completeOrthogonalDecomposition().solve(-r);
    trial = (z + correction).cwiseMax(lower).cwiseMin(upper);
    if (!session.constraints(trial.data(), g_trial.data())) {
      if (session.stop_reason() == SolveSession::StopReason::evaluation_error)
        return finish(RestorationOutcome::evaluation_error, "evaluation failed at a corrected point", step);
      return finish(RestorationOutcome::stalled, "a corrected point does not simulate", step);
    }
    scaled_violation(g_trial, g_lower, g_upper, v_trial);
    const bool halved = v_trial.cwiseAbs().maxCoeff() <= 0.5 * largest;
    // The fixed matrix is the last iterate's; the trial point is a step away, where the
    // constraints' curvature has turned their gradients. Broyden's update makes the matrix
    // reproduce the change of g along the correction just made, so a failed correction, retried
    // from the same point, or the next one, uses what the evaluation showed.
    const Eigen::VectorXd s = trial - z;
    const bool learned = secant_updates && largest > kSecantFloor * tolerance && s.squaredNorm() > 0.0;
    if (learned) M += ((g_trial - g) - M * s) * (s.transpose() / s.squaredNorm());
    updated = updated || learned;
    if (!halved) {
      if (learned) continue;
      return finish(RestorationOutcome::stalled,
                    std::string("stalled: a correction through the ") + (updated ? "updated" : "fixed") +
                        " Jacobian left the violation at " + scientific(v_trial.cwiseAbs().maxCoeff()) + " from " +
                        scientific(largest),
                    step);
    }
    z = trial;
    g = g_trial;
    v = v_trial;
  }
}

}  // namespace gait::opt::detail
