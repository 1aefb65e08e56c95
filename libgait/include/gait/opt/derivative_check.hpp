#pragma once
/// Derivative check of a Problem: the exact gradient of f and the exact sparse Jacobian of g are
/// compared, entry by entry over the full dense n x (1 + m) table, with central (or forward)
/// differences of the value functions. Entries outside the declared sparsity count as analytic 0,
/// so a missing structural non-zero is found as well as a wrong value.
#include "gait/opt/evaluator.hpp"
#include "gait/opt/problem.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace gait::opt {

struct DerivativeCheckOptions {
  /// Reference derivatives; DerivativeMode::exact is not a reference (std::invalid_argument).
  DerivativeMode reference = DerivativeMode::central_difference;
  /// Step relative to max(|x_k|, scaling_k); 0 picks the default of the mode (see Evaluator).
  double relative_step = 0.0;
  /// An entry fails if |analytic - fd| / max(|analytic|, |fd|, absolute_floor) > tolerance.
  double tolerance = 1e-5;
  /// Below this magnitude errors are judged absolutely, so that round-off in the difference
  /// quotient of an entry that is 0 is not flagged.
  double absolute_floor = 1.0;
  /// How many of the worst entries to keep in the report.
  int worst_count = 10;
};

/// One compared entry of grad f or J.
struct DerivativeMismatch {
  std::string function_set;   ///< constraint set name, or "objective" for grad f
  Eigen::Index function_row;  ///< row inside that constraint set (0 for the objective)
  std::string variable_set;   ///< variable set of the column
  Eigen::Index variable_index;///< index inside that variable set
  double analytic;            ///< exact value (0 if the entry is not in the declared sparsity)
  double finite_difference;
  double error;               ///< relative error as defined in DerivativeCheckOptions::tolerance
  bool declared;              ///< whether the entry is in the declared Jacobian sparsity
};

struct DerivativeCheckReport {
  double max_error = 0.0;
  double tolerance = 0.0;  ///< the tolerance the entries were judged with
  Eigen::Index entries_checked = 0;
  Eigen::Index failures = 0;              ///< entries with error > tolerance
  std::vector<DerivativeMismatch> worst;  ///< the worst entries, largest error first
  bool passed() const { return failures == 0; }
  /// Human-readable table of the worst entries, one per line, naming sets and indices; failing
  /// entries end with "FAIL".
  std::string to_string() const;
};

/// Compares exact with finite-difference derivatives at x (size n). Costs n (forward) or 2n
/// (central) evaluations of f and g. Exceptions of the sets propagate; a wrong-sized x throws
/// std::invalid_argument.
DerivativeCheckReport check_derivatives(const Problem& problem, const Eigen::VectorXd& x,
                                        const DerivativeCheckOptions& options = {});

}  // namespace gait::opt
