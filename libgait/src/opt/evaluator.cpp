#include "gait/opt/evaluator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace gait::opt {

namespace {
// Balances truncation against round-off: O(h) + eps/h for forward, O(h^2) + eps/h for central.
double default_relative_step(DerivativeMode mode) {
  const double eps = std::numeric_limits<double>::epsilon();
  return mode == DerivativeMode::central_difference ? std::cbrt(eps) : std::sqrt(eps);
}
}  // namespace

Evaluator::Evaluator(const Problem& problem, EvaluatorOptions options)
    : problem_(problem),
      options_(options),
      lower_(problem.variable_lower()),
      upper_(problem.variable_upper()),
      scaling_(problem.variable_scaling()),
      g_lower_(problem.constraint_lower()),
      g_upper_(problem.constraint_upper()),
      g_scaling_(problem.constraint_scaling()),
      jacobian_entries_of_column_(static_cast<std::size_t>(problem.num_variables())),
      scratch_(problem.largest_variable_set()) {
  if (options_.relative_step < 0.0 || !std::isfinite(options_.relative_step))
    throw std::invalid_argument("Evaluator: relative finite-difference step must be finite and >= 0");
  if (options_.relative_step == 0.0) options_.relative_step = default_relative_step(options_.derivatives);
  const auto& structure = problem.jacobian_structure();
  for (std::size_t k = 0; k < structure.size(); ++k)
    jacobian_entries_of_column_[static_cast<std::size_t>(structure[k].col)].push_back(static_cast<Eigen::Index>(k));
}

bool Evaluator::is_cached(const Eigen::VectorXd& x) const {
  return has_cached_x_ && x.size() == cached_x_.size() && (x.array() == cached_x_.array()).all();
}

void Evaluator::move_to(const Eigen::VectorXd& x) {
  if (x.size() != problem_.num_variables())
    throw std::invalid_argument("Evaluator: x has " + std::to_string(x.size()) + " entries, the problem has " +
                                std::to_string(problem_.num_variables()) + " variables");
  if (is_cached(x)) return;
  cached_x_ = x;
  has_cached_x_ = true;
  has_f_ = has_gradient_ = has_jacobian_ = false;
  has_g_ = problem_.num_constraints() == 0;
  if (has_g_) g_.resize(0);
  considered_ = false;
}

void Evaluator::ensure_prepared(const Eigen::VectorXd& x) {
  if (has_prepared_x_ && x.size() == prepared_x_.size() && (x.array() == prepared_x_.array()).all()) return;
  has_prepared_x_ = false;  // stays false if the hook throws
  ++counts_.points;
  problem_.prepare(VariableValues(x, problem_.layout()));
  prepared_x_ = x;
  has_prepared_x_ = true;
}

void Evaluator::values_at(const Eigen::VectorXd& x, double& f, Eigen::VectorXd& g) {
  ensure_prepared(x);
  const VariableValues values(x, problem_.layout());
  f = problem_.evaluate_objective(values);
  problem_.evaluate_constraints(values, g);
}

double Evaluator::objective(const Eigen::VectorXd& x) {
  ++counts_.objective;
  move_to(x);
  if (!has_f_) {
    ensure_prepared(cached_x_);
    f_ = problem_.evaluate_objective(VariableValues(cached_x_, problem_.layout()));
    has_f_ = true;
  }
  consider_for_best();
  return f_;
}

const Eigen::VectorXd& Evaluator::constraints(const Eigen::VectorXd& x) {
  ++counts_.constraints;
  move_to(x);
  if (!has_g_) {
    ensure_prepared(cached_x_);
    problem_.evaluate_constraints(VariableValues(cached_x_, problem_.layout()), g_);
    has_g_ = true;
  }
  consider_for_best();
  return g_;
}

const Eigen::VectorXd& Evaluator::gradient(const Eigen::VectorXd& x) {
  ++counts_.gradient;
  move_to(x);
  if (!has_gradient_) {
    if (options_.derivatives == DerivativeMode::exact) {
      ensure_prepared(cached_x_);
      problem_.evaluate_gradient(VariableValues(cached_x_, problem_.layout()), gradient_, scratch_);
      has_gradient_ = true;
    } else {
      finite_difference_derivatives();
    }
  }
  consider_for_best();
  return gradient_;
}

const Eigen::VectorXd& Evaluator::jacobian_values(const Eigen::VectorXd& x) {
  ++counts_.jacobian;
  move_to(x);
  if (!has_jacobian_) {
    if (options_.derivatives == DerivativeMode::exact) {
      ensure_prepared(cached_x_);
      problem_.evaluate_jacobian(VariableValues(cached_x_, problem_.layout()), jacobian_values_);
      has_jacobian_ = true;
    } else {
      finite_difference_derivatives();
    }
  }
  consider_for_best();
  return jacobian_values_;
}

Eigen::SparseMatrix<double> Evaluator::jacobian(const Eigen::VectorXd& x) {
  const Eigen::VectorXd& values = jacobian_values(x);
  const auto& structure = problem_.jacobian_structure();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(structure.size());
  for (std::size_t k = 0; k < structure.size(); ++k)
    triplets.emplace_back(static_cast<int>(structure[k].row), static_cast<int>(structure[k].col),
                          values[static_cast<Eigen::Index>(k)]);
  Eigen::SparseMatrix<double> jacobian(problem_.num_constraints(), problem_.num_variables());
  jacobian.setFromTriplets(triplets.begin(), triplets.end());
  return jacobian;
}

template <class Column>
void Evaluator::difference_sweep(const Eigen::VectorXd& x, double f_base, const Eigen::VectorXd& g_base,
                                 Column&& column) {
  fd_x_ = x;
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    const double h = options_.relative_step * std::max(std::abs(x[k]), scaling_[k]);
    const bool plus_inside = x[k] + h <= upper_[k];
    const bool minus_inside = x[k] - h >= lower_[k];
    double f_plus = 0.0, f_minus = f_base, step = 0.0;
    const Eigen::VectorXd* g_minus = &g_base;
    if (options_.derivatives == DerivativeMode::central_difference && plus_inside && minus_inside) {
      fd_x_[k] = x[k] + h;
      const double up = fd_x_[k] - x[k];  // the step actually representable
      values_at(fd_x_, f_plus, fd_g_plus_);
      fd_x_[k] = x[k] - h;
      const double down = x[k] - fd_x_[k];
      values_at(fd_x_, f_minus, fd_g_minus_);
      g_minus = &fd_g_minus_;
      step = up + down;
    } else {
      // One-sided, mirrored inwards when the forward step would leave the box.
      fd_x_[k] = (plus_inside || !minus_inside) ? x[k] + h : x[k] - h;
      step = fd_x_[k] - x[k];
      values_at(fd_x_, f_plus, fd_g_plus_);
    }
    fd_x_[k] = x[k];
    column(k, f_plus, f_minus, fd_g_plus_, *g_minus, step);
  }
}

// Both derivatives come from one sweep: every perturbed point costs one prepare() and yields f
// and g together, which is what makes finite differences affordable for simulation-based sets.
void Evaluator::finite_difference_derivatives() {
  if (!has_f_ || !has_g_) {
    values_at(cached_x_, f_, g_);
    has_f_ = has_g_ = true;
  }
  const Eigen::VectorXd x = cached_x_;
  const auto& structure = problem_.jacobian_structure();
  gradient_.resize(x.size());
  jacobian_values_.resize(problem_.jacobian_nonzeros());
  difference_sweep(x, f_, g_,
                   [&](Eigen::Index k, double f_plus, double f_minus, const Eigen::VectorXd& g_plus,
                       const Eigen::VectorXd& g_minus, double step) {
                     gradient_[k] = (f_plus - f_minus) / step;
                     for (Eigen::Index entry : jacobian_entries_of_column_[static_cast<std::size_t>(k)]) {
                       const Eigen::Index row = structure[static_cast<std::size_t>(entry)].row;
                       jacobian_values_[entry] = (g_plus[row] - g_minus[row]) / step;
                     }
                   });
  has_gradient_ = has_jacobian_ = true;
}

Eigen::MatrixXd Evaluator::difference_table(const Eigen::VectorXd& x) {
  if (options_.derivatives == DerivativeMode::exact)
    throw std::logic_error("Evaluator::difference_table needs a finite-difference derivative mode");
  move_to(x);
  if (!has_f_ || !has_g_) {
    values_at(cached_x_, f_, g_);
    has_f_ = has_g_ = true;
  }
  const Eigen::VectorXd base = cached_x_;
  Eigen::MatrixXd table(1 + problem_.num_constraints(), base.size());
  difference_sweep(base, f_, g_,
                   [&](Eigen::Index k, double f_plus, double f_minus, const Eigen::VectorXd& g_plus,
                       const Eigen::VectorXd& g_minus, double step) {
                     table(0, k) = (f_plus - f_minus) / step;
                     table.col(k).tail(g_plus.size()) = (g_plus - g_minus) / step;
                   });
  return table;
}

double Evaluator::max_violation(const Eigen::VectorXd& g) const {
  if (g.size() == 0) return 0.0;
  return constraint_violation(g, g_lower_, g_upper_, g_scaling_).maxCoeff();
}

double Evaluator::max_violation_at(const Eigen::VectorXd& x) {
  move_to(x);
  if (!has_g_) {
    ensure_prepared(cached_x_);
    problem_.evaluate_constraints(VariableValues(cached_x_, problem_.layout()), g_);
    has_g_ = true;
  }
  consider_for_best();
  return max_violation(g_);
}

void Evaluator::consider_for_best() {
  if (considered_ || !has_f_ || !has_g_) return;
  considered_ = true;
  const double violation = max_violation(g_);
  if (!std::isfinite(f_) || !std::isfinite(violation)) return;
  const double tol = options_.feasibility_tolerance;
  const bool feasible = violation <= tol;
  bool better = !best_known_;
  if (best_known_) {
    const bool best_feasible = best_violation_ <= tol;
    if (feasible != best_feasible)
      better = feasible;
    else
      better = feasible ? f_ < best_f_ : violation < best_violation_;
  }
  if (!better) return;
  best_known_ = true;
  best_x_ = cached_x_;
  best_g_ = g_;
  best_f_ = f_;
  best_violation_ = violation;
}

Solution Evaluator::best() const {
  if (!best_known_) throw std::logic_error("Evaluator::best: no point with both f and g evaluated yet");
  return problem_.make_solution(best_x_, best_f_, best_g_);
}

Solution Evaluator::solution(const Eigen::VectorXd& x) {
  move_to(x);
  if (!has_f_ || !has_g_) {
    double f = 0.0;
    Eigen::VectorXd g;
    values_at(cached_x_, f, g);
    f_ = f;
    g_ = g;
    has_f_ = has_g_ = true;
  }
  consider_for_best();
  return problem_.make_solution(cached_x_, f_, g_);
}

}  // namespace gait::opt
