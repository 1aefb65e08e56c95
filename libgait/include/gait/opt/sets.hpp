#pragma once
/// Building blocks of a solver-agnostic nonlinear program
///
///     min_x  sum_k w_k c_k(x)    s.t.  g_lower <= g(x) <= g_upper,   x_lower <= x <= x_upper,
///
/// described as named sets: `VariableSet` (a block of x), `ConstraintSet` (a block of g with its
/// sparse Jacobian blocks w.r.t. the variable sets it depends on) and `CostTerm` (one c_k). A
/// `Problem` (problem.hpp) composes them; solvers only ever see the composed problem.
///
/// Sets are immutable descriptions: their value functions are `const` and must be pure functions
/// of the variable values (work shared between sets goes through `Problem::set_prepare`).
#include <Eigen/Core>

#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace gait::opt {

/// Bound value meaning "no bound" (use -infinity for lower, +infinity for upper).
inline constexpr double infinity = std::numeric_limits<double>::infinity();

/// Where one named set sits in the stacked vector (x or g): entries [offset, offset + size).
struct SetSpan {
  std::string name;
  Eigen::Index offset = 0;
  Eigen::Index size = 0;
};

/// Positions of every variable set in x and every constraint set in g, in the order added.
class Layout {
 public:
  const std::vector<SetSpan>& variable_sets() const { return variables_; }
  const std::vector<SetSpan>& constraint_sets() const { return constraints_; }
  Eigen::Index num_variables() const;
  Eigen::Index num_constraints() const;

  /// Span of a named set. Throws std::out_of_range naming the valid sets if the name is unknown.
  const SetSpan& variable_set(std::string_view name) const;
  const SetSpan& constraint_set(std::string_view name) const;

  /// The set containing global index `global` of x (resp. g); `local` receives the index inside
  /// it. Throws std::out_of_range if `global` is outside [0, size).
  const SetSpan& variable_set_at(Eigen::Index global, Eigen::Index& local) const;
  const SetSpan& constraint_set_at(Eigen::Index global, Eigen::Index& local) const;

  /// Appends a set after the last one (used by Problem; names must be unique, checked there).
  void append_variable_set(const std::string& name, Eigen::Index size);
  void append_constraint_set(const std::string& name, Eigen::Index size);

 private:
  std::vector<SetSpan> variables_;
  std::vector<SetSpan> constraints_;
};

/// Read-only view of a full variable vector x that hands out the block of a named set:
/// `x("alpha_stance")` is the segment of x belonging to variable set "alpha_stance".
class VariableValues {
 public:
  VariableValues(const Eigen::VectorXd& x, const Layout& layout) : x_(x), layout_(layout) {}
  /// Block of a named variable set. Throws std::out_of_range if the set does not exist.
  Eigen::VectorBlock<const Eigen::VectorXd> operator()(std::string_view set_name) const;
  /// The whole stacked vector x (size Layout::num_variables()).
  const Eigen::VectorXd& all() const { return x_; }

 private:
  const Eigen::VectorXd& x_;
  const Layout& layout_;
};

/// One structurally non-zero entry of a Jacobian block (row and column local to the block).
struct JacobianEntry {
  Eigen::Index row = 0;
  Eigen::Index col = 0;
};

/// Declared non-zero structure of one Jacobian block (rows x cols); values are exchanged as a
/// vector ordered like `entries()`. Entries must lie inside the block and be unique.
class SparsityPattern {
 public:
  /// Throws std::invalid_argument if an entry is out of range or repeated.
  SparsityPattern(Eigen::Index rows, Eigen::Index cols, std::vector<JacobianEntry> entries);
  /// Every entry, in row-major order: value k belongs to (k / cols, k % cols).
  static SparsityPattern dense(Eigen::Index rows, Eigen::Index cols);
  /// The n diagonal entries of an n x n block, value k belongs to (k, k).
  static SparsityPattern diagonal(Eigen::Index n);

  Eigen::Index rows() const { return rows_; }
  Eigen::Index cols() const { return cols_; }
  Eigen::Index nonzeros() const { return static_cast<Eigen::Index>(entries_.size()); }
  const std::vector<JacobianEntry>& entries() const { return entries_; }

 private:
  Eigen::Index rows_;
  Eigen::Index cols_;
  std::vector<JacobianEntry> entries_;
};

/// Row-major matrix view of the values of a dense block, so that a set can write
/// `dense_block(values, rows, cols)(i, j) = dg_i/dx_j` for a `SparsityPattern::dense` block.
inline Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> dense_block(
    Eigen::Ref<Eigen::VectorXd> values, Eigen::Index rows, Eigen::Index cols) {
  return {values.data(), rows, cols};
}

/// A named block of decision variables with bounds, initial values and scaling.
///
/// Scaling s_i > 0 is the characteristic magnitude of x_i: solvers work with z_i = x_i / s_i, so
/// that a well-chosen s makes every z_i of order one. Bounds use +/-opt::infinity for "none".
class VariableSet {
 public:
  /// Unbounded set, scaling 1. Throws gait::DataError if `initial` has a NaN or infinite entry.
  VariableSet(std::string name, Eigen::VectorXd initial);
  /// Throws gait::DataError naming the set if sizes differ, lower > upper, a value is NaN, an
  /// initial value is infinite, or a scaling is not finite and positive (empty scaling = ones).
  VariableSet(std::string name, Eigen::VectorXd initial, Eigen::VectorXd lower, Eigen::VectorXd upper,
              Eigen::VectorXd scaling = {});

  const std::string& name() const { return name_; }
  Eigen::Index size() const { return initial_.size(); }
  const Eigen::VectorXd& initial() const { return initial_; }
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }
  const Eigen::VectorXd& scaling() const { return scaling_; }

  /// Replaces the initial values (warm start). Throws gait::DataError on size mismatch or NaN.
  void set_initial(const Eigen::VectorXd& initial);

 private:
  void validate() const;
  std::string name_;
  Eigen::VectorXd initial_, lower_, upper_, scaling_;
};

/// A named block of constraints g_lower <= g(x) <= g_upper (equalities: lower = upper).
///
/// Derived classes implement the value g(x) and, for each variable set in `dependencies()`, the
/// Jacobian block dg/dx_set with the structure declared by `jacobian_sparsity` (dense unless
/// overridden). Dependencies and sparsity are read once, when the set is added to a Problem.
/// Scaling c_i > 0 is the characteristic magnitude of g_i: solvers see g_i / c_i, and violations
/// are reported in these units.
class ConstraintSet {
 public:
  /// Throws gait::DataError naming the set if sizes differ, lower > upper, a bound is NaN or a
  /// scaling is not finite and positive (empty scaling = ones).
  ConstraintSet(std::string name, Eigen::VectorXd lower, Eigen::VectorXd upper, Eigen::VectorXd scaling = {});
  virtual ~ConstraintSet() = default;

  const std::string& name() const { return name_; }
  Eigen::Index size() const { return lower_.size(); }
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }
  const Eigen::VectorXd& scaling() const { return scaling_; }

  /// Names of the variable sets g depends on (each at most once).
  virtual std::vector<std::string> dependencies() const = 0;
  /// Writes g(x) (size()) into `g`.
  virtual void evaluate(const VariableValues& x, Eigen::Ref<Eigen::VectorXd> g) const = 0;
  /// Structure of dg/dx_set, a size() x set_size block; default: dense.
  virtual SparsityPattern jacobian_sparsity(const std::string& variable_set, Eigen::Index set_size) const;
  /// Writes the values of dg/dx_set, ordered as the entries of jacobian_sparsity(variable_set).
  virtual void jacobian_block(const VariableValues& x, const std::string& variable_set,
                              Eigen::Ref<Eigen::VectorXd> values) const = 0;

 private:
  std::string name_;
  Eigen::VectorXd lower_, upper_, scaling_;
};

/// One named term w * c(x) of the objective, with its gradient w.r.t. each variable set it uses.
class CostTerm {
 public:
  /// Throws gait::DataError if the weight is not finite.
  explicit CostTerm(std::string name, double weight = 1.0);
  virtual ~CostTerm() = default;

  const std::string& name() const { return name_; }
  double weight() const { return weight_; }

  /// Names of the variable sets c depends on (each at most once).
  virtual std::vector<std::string> dependencies() const = 0;
  /// The unweighted value c(x).
  virtual double evaluate(const VariableValues& x) const = 0;
  /// Writes the unweighted gradient dc/dx_set (size of that set) into `gradient`.
  virtual void gradient_block(const VariableValues& x, const std::string& variable_set,
                              Eigen::Ref<Eigen::VectorXd> gradient) const = 0;

 private:
  std::string name_;
  double weight_;
};

}  // namespace gait::opt
