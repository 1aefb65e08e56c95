#pragma once
/// Evaluation workspace of a Problem for one solve: a cache keyed on x (so f, g, grad f and J at
/// the same x cost one `prepare(x)` and one evaluation of each set), exact or finite-difference
/// derivatives, evaluation counts and the best point seen.
#include "gait/opt/problem.hpp"

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <vector>

namespace gait::opt {

/// Where the first derivatives come from.
enum class DerivativeMode {
  exact,               ///< the sets' gradient_block / jacobian_block
  forward_difference,  ///< (v(x + h e_k) - v(x)) / h: n extra points per gradient, O(h) error
  central_difference,  ///< (v(x + h e_k) - v(x - h e_k)) / 2h: 2n extra points, O(h^2) error
};

/// How often each quantity was requested, and how many distinct points the value functions ran
/// at (`points` = calls of the prepare hook, including finite-difference perturbations; this is
/// what an expensive model pays for).
struct EvaluationCounts {
  int objective = 0;
  int gradient = 0;
  int constraints = 0;
  int jacobian = 0;
  int points = 0;
};

struct EvaluatorOptions {
  DerivativeMode derivatives = DerivativeMode::exact;
  /// Finite-difference step relative to max(|x_k|, scaling_k); 0 picks sqrt(eps) for forward and
  /// cbrt(eps) for central differences. Steps are mirrored to stay inside the variable bounds.
  double relative_step = 0.0;
  /// A point whose largest scaled constraint violation is at most this is "near-feasible" for
  /// the best-point bookkeeping.
  double feasibility_tolerance = 1e-6;
};

/// Cached evaluation of one Problem (which must outlive it). Not thread-safe: one per solve.
///
/// The best point is chosen among the points where both f and g were requested (finite-
/// difference perturbations excluded) with the lexicographic merit: a near-feasible point beats
/// an infeasible one; among near-feasible points the lower objective wins; among infeasible ones
/// the lower violation wins. Exceptions thrown by the sets or the prepare hook propagate.
class Evaluator {
 public:
  explicit Evaluator(const Problem& problem, EvaluatorOptions options = {});

  /// f(x) = sum_k w_k c_k(x); x has size n.
  double objective(const Eigen::VectorXd& x);
  /// grad f(x), size n.
  const Eigen::VectorXd& gradient(const Eigen::VectorXd& x);
  /// g(x), size m.
  const Eigen::VectorXd& constraints(const Eigen::VectorXd& x);
  /// Values of J(x) = dg/dx at Problem::jacobian_structure() (size Problem::jacobian_nonzeros()).
  const Eigen::VectorXd& jacobian_values(const Eigen::VectorXd& x);
  /// J(x) as an m x n sparse matrix (assembled from jacobian_values).
  Eigen::SparseMatrix<double> jacobian(const Eigen::VectorXd& x);
  /// f and g at x packed with the layout for named access.
  Solution solution(const Eigen::VectorXd& x);

  /// Dense (1 + m) x n table of difference quotients at x by this evaluator's (finite-
  /// difference) mode: row 0 approximates grad f^T, rows 1..m approximate J, every entry
  /// including those outside the declared sparsity. Throws std::logic_error in exact mode.
  Eigen::MatrixXd difference_table(const Eigen::VectorXd& x);

  /// Largest scaled violation of g (size m) against the problem's constraint bounds.
  double max_violation(const Eigen::VectorXd& g) const;
  /// Largest scaled violation at x, through the cache; not counted as a constraints request.
  double max_violation_at(const Eigen::VectorXd& x);

  const EvaluationCounts& counts() const { return counts_; }
  const Problem& problem() const { return problem_; }
  const EvaluatorOptions& options() const { return options_; }
  /// Whether any point has been complete (f and g known) yet, and the best of them.
  bool has_best() const { return best_known_; }
  /// Throws std::logic_error if has_best() is false.
  Solution best() const;

 private:
  bool is_cached(const Eigen::VectorXd& x) const;
  void move_to(const Eigen::VectorXd& x);  // makes x the cached point (invalidating the cache)
  void ensure_prepared(const Eigen::VectorXd& x);
  void values_at(const Eigen::VectorXd& x, double& f, Eigen::VectorXd& g);  // uncached
  void finite_difference_derivatives();
  // Calls column(k, f_plus, f_minus, g_plus, g_minus, step) for every variable k.
  template <class Column>
  void difference_sweep(const Eigen::VectorXd& x, double f_base, const Eigen::VectorXd& g_base, Column&& column);
  void consider_for_best();

  const Problem& problem_;
  EvaluatorOptions options_;
  Eigen::VectorXd lower_, upper_, scaling_, g_lower_, g_upper_, g_scaling_;
  std::vector<std::vector<Eigen::Index>> jacobian_entries_of_column_;

  Eigen::VectorXd cached_x_, prepared_x_;
  bool has_cached_x_ = false, has_prepared_x_ = false;
  bool has_f_ = false, has_gradient_ = false, has_g_ = false, has_jacobian_ = false;
  bool considered_ = false;
  double f_ = 0.0;
  Eigen::VectorXd gradient_, g_, jacobian_values_, scratch_;
  Eigen::VectorXd fd_x_, fd_g_plus_, fd_g_minus_;

  bool best_known_ = false;
  Eigen::VectorXd best_x_, best_g_;
  double best_f_ = 0.0, best_violation_ = 0.0;

  EvaluationCounts counts_;
};

}  // namespace gait::opt
