#pragma once
/// What a solver adapter talks to during one solve: the problem in solver coordinates,
///
///     z = x ./ s_x,   f(z) unchanged,   g_s(z) = g(x) ./ s_g,
///     df/dz_j = df/dx_j * s_x_j,   dg_s_i/dz_j = dg_i/dx_j * s_x_j / s_g_i,
///
/// with every evaluation guarded (an exception is caught, stored and reported as a `false`
/// return, so it never crosses a C callback), plus the stop request, the wall-time limit, the
/// progress callback and the assembly of the SolveResult. One session per solve, one thread.
#include "gait/opt/evaluator.hpp"
#include "gait/opt/problem.hpp"
#include "gait/opt/solver.hpp"

#include <Eigen/Core>

#include <chrono>
#include <exception>
#include <string>

namespace gait::opt {

class SolveSession {
 public:
  /// Why should_stop() became true.
  enum class StopReason { none, user_request, time_limit, evaluation_error };

  /// Both must outlive the session.
  SolveSession(const Problem& problem, const SolverOptions& options);

  Eigen::Index num_variables() const { return problem_.num_variables(); }
  Eigen::Index num_constraints() const { return problem_.num_constraints(); }
  Eigen::Index jacobian_nonzeros() const { return problem_.jacobian_nonzeros(); }
  const std::vector<JacobianEntry>& jacobian_structure() const { return problem_.jacobian_structure(); }

  /// Solver-coordinate data: z0, z bounds and scaled g bounds (infinite bounds stay infinite).
  const Eigen::VectorXd& initial_z() const { return z_initial_; }
  const Eigen::VectorXd& z_lower() const { return z_lower_; }
  const Eigen::VectorXd& z_upper() const { return z_upper_; }
  const Eigen::VectorXd& g_lower() const { return g_lower_; }
  const Eigen::VectorXd& g_upper() const { return g_upper_; }

  /// Guarded evaluations at z (size n). Each returns false, without evaluating, once an
  /// evaluation has failed; false when this one throws (recorded: should_stop() becomes true);
  /// and false, without recording anything, when a value is NaN or infinite.
  bool objective(const double* z, double& f);
  bool gradient(const double* z, double* gradient);          // size n
  bool constraints(const double* z, double* g);              // size m, scaled
  bool jacobian_values(const double* z, double* values);     // size nnz, scaled
  /// The Hessian of the Lagrangian σ f(z) + λᵀ g_s(z) (n × n, symmetric) by forward differences
  /// of the exact gradient and Jacobian: one gradient and Jacobian per variable, step
  /// `relative_step` · max(1, |z_j|), backwards where the forward point leaves the bounds, a zero
  /// column where neither side evaluates. Once a stop is requested the remaining columns are left
  /// zero (the solver stops at its next iteration). False when an evaluation failed for good.
  bool lagrangian_hessian(const double* z, double objective_factor, const double* multipliers, double relative_step,
                          Eigen::MatrixXd& hessian);
  /// Largest scaled violation at z (evaluates g through the cache); false as above.
  bool max_violation(const double* z, double& violation);

  /// Records an evaluation failure that is not an exception (e.g. a NaN a solver cannot handle);
  /// from then on should_stop() is true and the result is evaluation_error with this message.
  void record_failure(const std::string& message);

  /// Reports one iteration to the progress callback (exceptions of the callback count as an
  /// evaluation error).
  void report_iteration(int iteration, double objective, double constraint_violation);
  /// True once the stop request is set, the wall-time limit has passed or an evaluation failed.
  bool should_stop();
  StopReason stop_reason() const { return stop_reason_; }
  double elapsed_seconds() const;

  /// Assembles the result. `z_final` (may be null) is where the solver ended; it is evaluated
  /// (through the cache) for the final point unless an evaluation failed. An evaluation failure
  /// overrides `status` with evaluation_error and its message.
  SolveResult finish(SolveStatus status, std::string solver, std::string solver_status, int iterations,
                     const double* z_final);

  const Evaluator& evaluator() const { return evaluator_; }

 private:
  const Eigen::VectorXd& to_x(const double* z);
  template <class Body>
  bool guarded(const char* what, Body&& body);

  const Problem& problem_;
  const SolverOptions& options_;
  Evaluator evaluator_;
  Eigen::VectorXd x_scaling_, g_scaling_;
  Eigen::VectorXd z_initial_, z_lower_, z_upper_, g_lower_, g_upper_;
  Eigen::VectorXd x_;
  std::vector<double> jacobian_factor_;  // s_x(col) / s_g(row) per structural non-zero
  std::chrono::steady_clock::time_point start_;
  StopReason stop_reason_ = StopReason::none;
  std::exception_ptr exception_;
  std::string error_message_;
};

}  // namespace gait::opt
