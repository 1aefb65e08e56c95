#pragma once
/// Ipopt 3.11 (MUMPS) as a gait::opt::Solver: interior point with exact first derivatives from the
/// Problem (or its finite-difference mode), the declared Jacobian sparsity and a limited-memory
/// (L-BFGS) Hessian of the Lagrangian.
///
/// Thread safety: Ipopt 3.11 with MUMPS is not thread-safe (concurrent solves crash the process,
/// sometimes with exit code 0). Every IpoptSolver::solve in a process therefore takes one
/// process-wide mutex: solves from several threads run one after the other. Run parallel
/// optimisations as separate processes.
#include "gait/opt/solver.hpp"

#include <memory>

namespace gait::solvers {

class IpoptSolver final : public opt::Solver {
 public:
  std::string name() const override { return "ipopt"; }

  /// Solves min f s.t. bounds with Ipopt, options mapped as
  ///   max_iterations -> max_iter, tolerance -> tol, constraint_tolerance -> constr_viol_tol,
  ///   print_level -> print_level, derivative_test -> derivative_test = first-order,
  ///   max_wall_time -> checked in the intermediate callback (Ipopt 3.11 has only max_cpu_time),
  ///   solver_specific -> passed through by each option's registered type.
  /// Throws gait::ConfigError for an unknown option, a value of the wrong type or out of range, and
  /// for linear_solver other than "mumps" (the only one this Ipopt build can use: ma27/57/77/86/97
  /// and pardiso fail or call exit()). Everything else, failures included, is in the result.
  opt::SolveResult solve(const opt::Problem& problem, const opt::SolverOptions& options) override;
};

/// A new IpoptSolver.
std::unique_ptr<opt::Solver> make_ipopt_solver();

}  // namespace gait::solvers
