#pragma once
/// The composed nonlinear program: named variable sets stacked into x, constraint sets stacked
/// into g, cost terms summed into f,
///
///     f(x) = sum_k w_k c_k(x),   g(x) = [g_1(x); g_2(x); ...],   J = dg/dx (sparse, triplets).
///
/// A Problem is a description; evaluating it (with caching, finite differences, counting) is the
/// job of an `Evaluator` (evaluator.hpp), one per solve.
#include "gait/opt/sets.hpp"

#include <Eigen/Core>

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace gait::opt {

/// Per-row violation of lower <= g <= upper in scaled units:
/// v_i = max(lower_i - g_i, g_i - upper_i, 0) / scaling_i. All vectors have the same size.
Eigen::VectorXd constraint_violation(const Eigen::VectorXd& g, const Eigen::VectorXd& lower,
                                     const Eigen::VectorXd& upper, const Eigen::VectorXd& scaling);

/// A point x with its objective and constraint values, readable by set name.
/// Violations are in the constraint sets' scaled units (equal to their own units for scaling 1).
class Solution {
 public:
  /// No point (e.g. a solve that failed before evaluating anything); `empty()` is true.
  Solution() = default;
  /// `row_violation` as from constraint_violation(); all sizes must match `layout`.
  Solution(Layout layout, Eigen::VectorXd x, double objective, Eigen::VectorXd g, Eigen::VectorXd row_violation);

  bool empty() const { return empty_; }
  /// Values of one variable set. Throws std::out_of_range naming the valid sets.
  Eigen::VectorXd variables(std::string_view set_name) const;
  /// g values of one constraint set. Throws std::out_of_range naming the valid sets.
  Eigen::VectorXd constraint_values(std::string_view set_name) const;
  /// Largest violation of one constraint set.
  double max_violation(std::string_view set_name) const;

  const Eigen::VectorXd& x() const { return x_; }
  const Eigen::VectorXd& g() const { return g_; }
  double objective() const { return objective_; }
  /// Largest row violation over all constraints (0 if feasible or unconstrained; +inf if empty).
  double max_violation() const { return max_violation_; }
  /// Name of the constraint set holding the largest violation ("" if nothing is violated) and the
  /// row inside that set.
  const std::string& most_violated_set() const { return most_violated_set_; }
  Eigen::Index most_violated_row() const { return most_violated_row_; }
  const Layout& layout() const { return layout_; }

 private:
  bool empty_ = true;
  Layout layout_;
  Eigen::VectorXd x_, g_, row_violation_;
  double objective_ = std::numeric_limits<double>::quiet_NaN();
  double max_violation_ = infinity;
  std::string most_violated_set_;
  Eigen::Index most_violated_row_ = -1;
};

class Evaluator;

/// Named sets composed into one NLP. Add variable sets before the constraint sets and cost terms
/// that depend on them; names are unique within each kind.
class Problem {
 public:
  /// Called with x before any set is evaluated at a new x, so that expensive work shared by
  /// several sets (e.g. one simulation of a step) is done once per point. The hook may update
  /// state the sets read; a problem with such a hook must not be solved concurrently.
  using PrepareHook = std::function<void(const VariableValues&)>;

  /// Throws std::invalid_argument if the name is already used or the set is empty.
  void add_variable_set(VariableSet set);
  /// Throws std::invalid_argument if the set is null, its name is used, it depends on an unknown
  /// (or repeated) variable set, or a declared sparsity does not have the block's dimensions.
  void add_constraint_set(std::shared_ptr<const ConstraintSet> set);
  /// Throws std::invalid_argument if the term is null, its name is used or it depends on an
  /// unknown (or repeated) variable set.
  void add_cost_term(std::shared_ptr<const CostTerm> term);
  void set_prepare(PrepareHook hook) { prepare_ = std::move(hook); }

  const Layout& layout() const { return layout_; }
  Eigen::Index num_variables() const { return layout_.num_variables(); }
  Eigen::Index num_constraints() const { return layout_.num_constraints(); }
  /// Number of structural non-zeros of J (sum over constraint sets and their dependencies).
  Eigen::Index jacobian_nonzeros() const { return static_cast<Eigen::Index>(jacobian_structure_.size()); }
  /// Global (row in g, column in x) of every structural non-zero of J, in the order in which
  /// Evaluator::jacobian_values returns the values.
  const std::vector<JacobianEntry>& jacobian_structure() const { return jacobian_structure_; }

  /// Throws std::out_of_range naming the valid sets.
  const VariableSet& variable_set(std::string_view name) const;
  const ConstraintSet& constraint_set(std::string_view name) const;
  std::vector<std::string> cost_term_names() const;

  /// Stacked initial point, bounds and scalings (size n for x, m for g).
  Eigen::VectorXd initial_point() const;
  Eigen::VectorXd variable_lower() const;
  Eigen::VectorXd variable_upper() const;
  Eigen::VectorXd variable_scaling() const;
  Eigen::VectorXd constraint_lower() const;
  Eigen::VectorXd constraint_upper() const;
  Eigen::VectorXd constraint_scaling() const;

  /// Builds the Solution record of x with already evaluated f and g (sizes n and m).
  Solution make_solution(const Eigen::VectorXd& x, double objective, const Eigen::VectorXd& g) const;

 private:
  friend class Evaluator;
  struct Dependency {
    std::string name;                 // variable set
    Eigen::Index variable_set_index;  // into variable_sets_
    SparsityPattern pattern;
    Eigen::Index value_offset;        // first value of this block in the stacked Jacobian values
  };
  struct ConstraintEntry {
    std::shared_ptr<const ConstraintSet> set;
    std::vector<Dependency> dependencies;
  };
  struct CostEntry {
    std::shared_ptr<const CostTerm> term;
    std::vector<std::pair<std::string, Eigen::Index>> dependencies;  // (name, variable set index)
  };

  // Raw evaluation, used by Evaluator after it has called prepare(x).
  void prepare(const VariableValues& x) const;
  double evaluate_objective(const VariableValues& x) const;
  void evaluate_gradient(const VariableValues& x, Eigen::VectorXd& gradient, Eigen::VectorXd& scratch) const;
  void evaluate_constraints(const VariableValues& x, Eigen::VectorXd& g) const;
  void evaluate_jacobian(const VariableValues& x, Eigen::VectorXd& values) const;
  Eigen::Index largest_variable_set() const;
  Eigen::Index variable_set_index(const std::string& name, const std::string& user) const;

  Layout layout_;
  std::vector<VariableSet> variable_sets_;
  std::vector<ConstraintEntry> constraint_sets_;
  std::vector<CostEntry> cost_terms_;
  std::vector<JacobianEntry> jacobian_structure_;
  PrepareHook prepare_;
};

}  // namespace gait::opt
