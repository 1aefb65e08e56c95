#pragma once
/// A feasible-path SQP solver ("fpsqp"): every iterate meets the constraints.
///
/// Each iteration, at a feasible point z with cost gradient ∇f and constraint Jacobian J:
/// 1. The working set A: the equality rows, the inequality rows within `activity` of a bound
///    whose gradient is not zero, and the variables at a bound.
/// 2. The step d minimises ∇f·d + ½ dᵀBd subject to A d = −r (r: the working rows' residuals,
///    all ≤ the constraint tolerance), by a null-space decomposition (SVD of A). B is a damped
///    BFGS approximation of the Hessian of the Lagrangian (Powell's update). Rows whose
///    least-squares multiplier has the wrong sign (the cost wants to leave the bound) leave the
///    working set. d is cut to the trust radius Δ (∞-norm, solver coordinates).
/// 3. The trial point z + d is pulled back onto the constraints by Levenberg–Marquardt (the
///    "lm" solver's iteration, at most `max_restoration_iterations` Jacobians).
/// 4. The restored point is accepted when its cost is lower by at least 1e-4 of the predicted
///    decrease; then Δ may grow. Otherwise Δ shrinks by 4 and the step is retried.
///
/// Why it exists: on the gait problems the constraints (multiple-shooting continuity through
/// impacts) are so nonlinear that Ipopt (limited-memory Hessian) and SLSQP trade feasibility for
/// cost and oscillate at violations of 1e-4–1e-1, while the restoration converges quadratically
/// (docs/optimisation.md). Keeping every iterate feasible costs a few Jacobians per iteration.
///
/// Ends with
/// - converged: the projected gradient ‖Zᵀ∇f‖∞ (Z: null space of the working set) is ≤
///   SolverOptions::tolerance · max(1, ‖∇f‖∞), and the multipliers have the right signs;
/// - acceptable: the trust radius fell below `min_trust_radius`, or 5 accepted steps lowered the
///   cost by less than SolverOptions::tolerance · |f|, with the projected gradient ≤
///   `acceptable_tolerance` · max(1, ‖∇f‖∞);
/// - infeasible: the starting point cannot be restored; other: stalled above the acceptable level;
/// - max_iterations, max_time, user_stop, evaluation_error, as for the other solvers.
/// Dense linear algebra: meant for problems of up to a few hundred variables.
///
/// solver_specific options: "initial_trust_radius" (0.05), "min_trust_radius" (1e-8),
/// "max_trust_radius" (1), "activity" (1e-6), "acceptable_tolerance" (1e-3),
/// "max_restoration_iterations" (8), and the lm options "initial_damping", "max_damping",
/// "min_progress" of the restoration. SolverOptions::print_level ≥ 1 prints one line per
/// iteration on stderr (cost, projected gradient, trust radius, step, working-set size).
#include "gait/opt/solver.hpp"

#include <memory>

namespace gait::opt {

class FeasiblePathSqpSolver : public Solver {
 public:
  std::string name() const override { return "fpsqp"; }
  SolveResult solve(const Problem& problem, const SolverOptions& options) override;
};

std::unique_ptr<Solver> make_feasible_path_sqp_solver();

}  // namespace gait::opt
