#include "gait/opt/levenberg_marquardt.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "gait/opt/solve_session.hpp"

namespace gait::opt {

namespace {

struct Settings {
  double initial_damping = 1e-2;
  double max_damping = 1e8;
  double min_progress = 1e-2;  // relative fall of ‖v‖² over 5 iterations below which it has stalled
};

std::string scientific(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3e", value);
  return text;
}

Settings read_settings(const SolverOptions& options) {
  Settings s;
  for (const auto& [key, value] : options.solver_specific) {
    double* target = key == "initial_damping" ? &s.initial_damping
                     : key == "max_damping"   ? &s.max_damping
                     : key == "min_progress"  ? &s.min_progress
                                              : nullptr;
    if (target == nullptr)
      throw ConfigError("lm: unknown solver option '" + key + "' (valid: initial_damping, max_damping, min_progress)");
    if (const double* d = std::get_if<double>(&value))
      *target = *d;
    else if (const int* i = std::get_if<int>(&value))
      *target = *i;
    else
      throw ConfigError("lm: solver option '" + key + "' must be a number");
    if (!(*target > 0.0)) throw ConfigError("lm: solver option '" + key + "' must be > 0");
  }
  if (s.max_damping < s.initial_damping) throw ConfigError("lm: max_damping must be >= initial_damping");
  return s;
}

// The violation v(g) and its derivative dv/dg (0 or 1 per row) in solver scaling.
void violation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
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

}  // namespace

SolveResult LevenbergMarquardtSolver::solve(const Problem& problem, const SolverOptions& options) {
  if (options.derivative_test) throw ConfigError("lm has no derivative checker (derivative_test is an Ipopt option)");
  const Settings settings = read_settings(options);
  SolveSession session(problem, options);
  const Eigen::Index n = session.num_variables(), m = session.num_constraints();
  const auto& structure = session.jacobian_structure();
  const Eigen::VectorXd &lower = session.z_lower(), &upper = session.z_upper();

  Eigen::VectorXd z = session.initial_z().cwiseMax(lower).cwiseMin(upper);
  Eigen::VectorXd g(m), v(m), active(m), values(static_cast<Eigen::Index>(structure.size()));
  Eigen::VectorXd trial(n), g_trial(m), v_trial(m);
  Eigen::MatrixXd J(m, n);
  Eigen::VectorXd z_previous, g_previous;
  std::vector<double> merits;  // ½‖v‖² at each iterate whose Jacobian was evaluated
  bool has_previous = false;
  double damping = settings.initial_damping;

  auto finish = [&](SolveStatus status, const std::string& why, int iterations) {
    SolveResult r = session.finish(status, name(), why, iterations, z.data());
    if (r.message.empty()) r.message = why;
    return r;
  };
  if (!session.constraints(z.data(), g.data()))
    return finish(SolveStatus::evaluation_error, "the constraints cannot be evaluated at the initial point", 0);
  violation(g, session.g_lower(), session.g_upper(), v, &active);

  for (int iteration = 0;; ++iteration) {
    const double largest = m > 0 ? v.cwiseAbs().maxCoeff() : 0.0;
    double f = 0.0;
    if (!session.objective(z.data(), f)) f = std::nan("");
    session.report_iteration(iteration, f, largest);
    if (largest <= options.constraint_tolerance)
      return finish(SolveStatus::converged, "feasible: largest scaled violation " + scientific(largest), iteration);
    if (session.should_stop()) {
      const auto reason = session.stop_reason();
      return finish(reason == SolveSession::StopReason::time_limit ? SolveStatus::max_time : SolveStatus::user_stop,
                    reason == SolveSession::StopReason::time_limit ? "time limit" : "stop requested", iteration);
    }
    if (iteration >= options.max_iterations) return finish(SolveStatus::max_iterations, "iteration limit", iteration);

    if (!session.jacobian_values(z.data(), values.data())) {
      // A point whose values are finite but whose sensitivities are not (e.g. a guard crossed
      // tangentially): step back to the previous iterate with more damping.
      if (session.stop_reason() == SolveSession::StopReason::evaluation_error || !has_previous)
        return finish(SolveStatus::evaluation_error, "the constraint Jacobian cannot be evaluated", iteration);
      z = z_previous;
      g = g_previous;
      violation(g, session.g_lower(), session.g_upper(), v, &active);
      damping *= 4.0;
      has_previous = false;
      if (damping > settings.max_damping)
        return finish(SolveStatus::evaluation_error, "the constraint Jacobian cannot be evaluated", iteration);
      continue;
    }
    J.setZero();
    for (size_t k = 0; k < structure.size(); ++k)
      J(structure[k].row, structure[k].col) = active[structure[k].row] * values[static_cast<Eigen::Index>(k)];
    const Eigen::VectorXd gradient = J.transpose() * v;
    // Held variables: at a bound, with the descent direction pointing out of the box.
    for (Eigen::Index j = 0; j < n; ++j) {
      const double room = 1e-12 * std::max(1.0, std::abs(z[j]));
      if ((z[j] <= lower[j] + room && gradient[j] > 0.0) || (z[j] >= upper[j] - room && gradient[j] < 0.0))
        J.col(j).setZero();
    }
    // Stagnation: accepted steps that no longer lower the violation meaningfully.
    merits.push_back(v.squaredNorm());
    constexpr size_t window = 5;
    if (merits.size() > window && merits.back() > (1.0 - settings.min_progress) * merits[merits.size() - 1 - window])
      return finish(SolveStatus::infeasible,
                    "stalled: the violation fell by less than " + scientific(100 * settings.min_progress) +
                        " % over 5 iterations (a local minimum of the violation, largest " + scientific(largest) + ")",
                    iteration);
    const Eigen::MatrixXd normal = J.transpose() * J;
    const Eigen::VectorXd rhs = -(J.transpose() * v);
    const double merit = v.squaredNorm();

    bool accepted = false;
    while (!accepted) {
      Eigen::MatrixXd system = normal;
      system.diagonal().array() += damping * (1.0 + normal.diagonal().array());
      const Eigen::VectorXd step = system.ldlt().solve(rhs);
      trial = (z + step).cwiseMax(lower).cwiseMin(upper);
      // A trial point whose simulation fails (NaN) is a rejected step, not an error.
      if (session.constraints(trial.data(), g_trial.data())) {
        violation(g_trial, session.g_lower(), session.g_upper(), v_trial, nullptr);
        if (v_trial.squaredNorm() < merit) {
          z_previous = z;
          g_previous = g;
          has_previous = true;
          z = trial;
          g = g_trial;
          violation(g, session.g_lower(), session.g_upper(), v, &active);
          damping = std::max(damping / 3.0, 1e-12);
          accepted = true;
          break;
        }
      } else if (session.stop_reason() == SolveSession::StopReason::evaluation_error) {
        return finish(SolveStatus::evaluation_error, "evaluation failed at a trial point", iteration);
      }
      if (session.should_stop()) break;
      damping *= 4.0;
      if (damping > settings.max_damping)
        return finish(SolveStatus::infeasible,
                      "stalled: no step lowers the violation (a local minimum of the violation, largest " +
                          scientific(largest) + ")",
                      iteration);
    }
  }
}

std::unique_ptr<Solver> make_levenberg_marquardt_solver() { return std::make_unique<LevenbergMarquardtSolver>(); }

}  // namespace gait::opt
