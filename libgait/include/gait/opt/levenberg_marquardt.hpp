#pragma once
/// A feasibility solver: Levenberg–Marquardt on the constraint violation.
///
/// It ignores the cost. It looks for a point that meets every constraint and bound by minimising
///
///     ½ ‖e(z)‖²,  e_i = sign(v_i) max(|v_i| − t/2, 0),  t = SolverOptions::constraint_tolerance,
///                 v_i = g_i − b_i for an equality row,
///                 v_i = the distance of g_i outside [lower_i, upper_i] for an inequality row
///                       (0 inside),
///
/// in solver coordinates (scaled variables and constraints, see optimisation.md): rows within
/// half the tolerance count as met, so that they do not hold a violated row above t (see
/// restoration.cpp). Each iteration uses one Jacobian of g; trial steps cost values only. A step
/// solves
///     (JᵀJ + λ (I + diag JᵀJ)) Δz = −Jᵀe,
/// and is projected onto the variable bounds. A variable at a bound that the gradient pushes
/// outward is held there for the iteration. λ falls after an accepted step and rises after a
/// rejected one.
///
/// Why it exists: on the gait problems the continuity constraints of multiple shooting are a
/// nearly square, very nonlinear system. Gauss–Newton steps on it converge quadratically where
/// Ipopt with a limited-memory Hessian oscillates (docs/optimisation.md, "Feasibility first").
/// Its result is a feasible starting point for Ipopt or SLSQP (`gait optimize --init`).
///
/// Ends with
/// - converged: the largest scaled violation ≤ SolverOptions::constraint_tolerance;
/// - infeasible: no trial step lowers ‖e‖, even at the largest damping, or ‖e‖² fell by less than
///   `min_progress` (relative) over the last 5 iterations. The iterate is (near) a local minimum of
///   the violation;
/// - max_iterations, max_time, user_stop, evaluation_error, as for the other solvers.
/// Dense linear algebra: meant for problems of up to a few hundred variables.
///
/// solver_specific options: "initial_damping" (default 1e-2), "max_damping" (default 1e8),
/// "min_progress" (default 1e-2).
#include "gait/opt/solver.hpp"

#include <memory>

namespace gait::opt {

class LevenbergMarquardtSolver : public Solver {
 public:
  std::string name() const override { return "lm"; }
  SolveResult solve(const Problem& problem, const SolverOptions& options) override;
};

std::unique_ptr<Solver> make_levenberg_marquardt_solver();

}  // namespace gait::opt
