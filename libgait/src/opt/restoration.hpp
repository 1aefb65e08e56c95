#pragma once
// Levenberg–Marquardt on the constraint violation, from any point of a solve session: the whole
// of the "lm" solver, and the restoration step of the feasible-path SQP solver. Private to
// libgait/src/opt.
#include <Eigen/Dense>

#include <string>

#include "gait/opt/solve_session.hpp"

namespace gait::opt::detail {

struct LmSettings {
  double initial_damping = 1e-2;
  double max_damping = 1e8;
  double min_progress = 1e-2;  // relative fall of ‖e‖² (e: the excess over half the tolerance) over 5 iterations below which it has stalled
};

/// A solver option that must be a positive number (an integer is accepted); `prefix` is the
/// solver's name in the error.
double positive_option(const std::string& prefix, const std::string& key, const OptionValue& value);

/// Reads "initial_damping", "max_damping" and "min_progress" from options.solver_specific;
/// `prefix` is the solver's name in error messages. Keys in `ignored` are left for the caller.
LmSettings read_lm_settings(const SolverOptions& options, const std::string& prefix,
                            const std::vector<std::string>& ignored = {});

enum class RestorationOutcome { feasible, stalled, iteration_limit, stopped, evaluation_error };

struct Restoration {
  RestorationOutcome outcome = RestorationOutcome::stalled;
  int iterations = 0;       ///< Jacobians used
  double violation = 0.0;   ///< largest scaled violation at the end
  std::string message;
};

/// The violation v(g) in solver scaling (equality rows: g − b; inequality rows: the distance
/// outside [lower, upper], 0 inside) and optionally which rows it counts (1) or not (0).
void scaled_violation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                      Eigen::VectorXd& v, Eigen::VectorXd* active = nullptr);

/// Minimises ½‖e(z)‖², e the excess of v over half of `tolerance`, from z (clamped to the bounds)
/// until the largest violation is ≤ `tolerance`, it stalls, or `max_iterations` Jacobians are
/// used; z is the last accepted point.
/// With `report`, every iteration goes to the session's progress callback, numbered from
/// `first_iteration`.
Restoration restore_feasibility(SolveSession& session, Eigen::VectorXd& z, const LmSettings& settings,
                                double tolerance, int max_iterations, bool report, int first_iteration = 0);

/// Simplified Newton from a trial point near a feasible one: minimum-norm corrections through a
/// fixed Jacobian `J` (all rows, solver scaling; typically the last iterate's), one constraint
/// evaluation and no new Jacobian per step. Each step corrects the violated rows and every
/// equality row; it must halve the largest violation, otherwise the outcome is `stalled` with z
/// at the best point reached (the caller then falls back to restore_feasibility). With
/// `secant_updates`, every correction evaluated well above the tolerance also updates the matrix
/// (Broyden), and a correction that did not halve the violation is retried from the same point
/// through the updated matrix, within the same `max_steps` evaluations. `iterations` counts the
/// evaluations; evaluation_error when z cannot be evaluated (z unchanged).
Restoration restore_with_fixed_jacobian(SolveSession& session, Eigen::VectorXd& z, const Eigen::MatrixXd& J,
                                        double tolerance, int max_steps, bool secant_updates);

std::string scientific(double value);

}  // namespace gait::opt::detail
