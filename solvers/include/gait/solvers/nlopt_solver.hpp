#pragma once
/// NLopt 2.7 as a gait::opt::Solver: SLSQP (gradient-based SQP, exact or finite-difference
/// derivatives from the Problem) or COBYLA (derivative-free, linear approximations).
///
/// Constraints go to NLopt as two vector constraints in solver scaling: one equality
/// h(z) = g_s(z) - b = 0 for the rows with lower = upper, one inequality c(z) <= 0 with
/// c = g_s - upper for finite upper bounds and c = lower - g_s for finite lower bounds (a
/// double-sided row becomes two). NLopt has no iterations: one "iteration" is one objective
/// evaluation. NLopt objects are independent, so solves may run in parallel threads.
#include "gait/opt/solver.hpp"

#include <memory>

namespace gait::solvers {

enum class NloptAlgorithm {
  slsqp,   ///< NLOPT_LD_SLSQP, uses gradients
  cobyla,  ///< NLOPT_LN_COBYLA, derivative-free
};

class NloptSolver final : public opt::Solver {
 public:
  explicit NloptSolver(NloptAlgorithm algorithm) : algorithm_(algorithm) {}
  /// "nlopt-slsqp" or "nlopt-cobyla".
  std::string name() const override;

  /// Options: max_iterations -> maxeval, max_wall_time -> maxtime, tolerance -> ftol_rel and
  /// xtol_rel, constraint_tolerance -> the tolerance of every constraint row; solver_specific
  /// accepts the numbers xtol_rel, xtol_abs, ftol_rel, ftol_abs, stopval, initial_step (scalar,
  /// in solver scaling) and maxeval (integer). Throws gait::ConfigError for other names, wrong
  /// types, or derivative_test (NLopt has no checker: use gait::opt::check_derivatives).
  /// NaN values from the problem end the solve as evaluation_error.
  opt::SolveResult solve(const opt::Problem& problem, const opt::SolverOptions& options) override;

 private:
  NloptAlgorithm algorithm_;
};

/// A new NloptSolver for `algorithm`.
std::unique_ptr<opt::Solver> make_nlopt_solver(NloptAlgorithm algorithm);

}  // namespace gait::solvers
