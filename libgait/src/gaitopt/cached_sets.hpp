#pragma once
// Constraint sets and cost terms read from one cached evaluation of the whole decision vector, for
// both NLP formulations (multiple shooting: GaitNlp; zero dynamics: ZeroDynamicsNlp). The
// evaluation may fail (a point that does not simulate, a node off its surface): the set's entries
// are then NaN, which every solver adapter reports as an evaluation error, so no exception
// crosses a solver callback.
#include <Eigen/Core>

#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "gait/opt/sets.hpp"

namespace gait::gaitopt::detail {

/// Result: the cached evaluation, with a member `bool ok`.
template <class Result>
using CachedEvaluation = std::function<const Result&(const Eigen::VectorXd& w, bool with_jacobians)>;

template <class Result>
class CachedConstraintSet final : public opt::ConstraintSet {
 public:
  /// Writes the set's rows of an evaluation into g.
  using Rows = std::function<void(const Result&, Eigen::Ref<Eigen::VectorXd> g)>;
  /// Writes the entries of d(rows)/d(variable_set) as ConstraintSet::jacobian_block does.
  using JacobianBlock =
      std::function<void(const Result&, const std::string& variable_set, Eigen::Ref<Eigen::VectorXd> values)>;

  CachedConstraintSet(std::string name, Eigen::VectorXd lower, Eigen::VectorXd upper, Eigen::VectorXd scaling,
                      std::vector<std::string> dependencies, CachedEvaluation<Result> evaluation, Rows rows,
                      JacobianBlock jacobian)
      : ConstraintSet(std::move(name), std::move(lower), std::move(upper), std::move(scaling)),
        dependencies_(std::move(dependencies)),
        evaluation_(std::move(evaluation)),
        rows_(std::move(rows)),
        jacobian_(std::move(jacobian)) {}

  std::vector<std::string> dependencies() const override { return dependencies_; }

  void evaluate(const opt::VariableValues& x, Eigen::Ref<Eigen::VectorXd> g) const override {
    const Result& e = evaluation_(x.all(), false);
    if (!e.ok) {
      g.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    rows_(e, g);
  }

  void jacobian_block(const opt::VariableValues& x, const std::string& variable_set,
                      Eigen::Ref<Eigen::VectorXd> values) const override {
    const Result& e = evaluation_(x.all(), true);
    if (!e.ok) {
      values.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    jacobian_(e, variable_set, values);
  }

 private:
  std::vector<std::string> dependencies_;
  CachedEvaluation<Result> evaluation_;
  Rows rows_;
  JacobianBlock jacobian_;
};

template <class Result>
class CachedCostTerm final : public opt::CostTerm {
 public:
  using Value = std::function<double(const Result&)>;
  /// Writes d(cost)/d(variable_set) as CostTerm::gradient_block does.
  using GradientBlock =
      std::function<void(const Result&, const std::string& variable_set, Eigen::Ref<Eigen::VectorXd> gradient)>;

  CachedCostTerm(std::string name, double weight, std::vector<std::string> dependencies,
                 CachedEvaluation<Result> evaluation, Value value, GradientBlock gradient)
      : CostTerm(std::move(name), weight),
        dependencies_(std::move(dependencies)),
        evaluation_(std::move(evaluation)),
        value_(std::move(value)),
        gradient_(std::move(gradient)) {}

  std::vector<std::string> dependencies() const override { return dependencies_; }

  double evaluate(const opt::VariableValues& x) const override {
    const Result& e = evaluation_(x.all(), false);
    return e.ok ? value_(e) : std::numeric_limits<double>::quiet_NaN();
  }

  void gradient_block(const opt::VariableValues& x, const std::string& variable_set,
                      Eigen::Ref<Eigen::VectorXd> gradient) const override {
    const Result& e = evaluation_(x.all(), true);
    if (!e.ok) {
      gradient.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    gradient_(e, variable_set, gradient);
  }

 private:
  std::vector<std::string> dependencies_;
  CachedEvaluation<Result> evaluation_;
  Value value_;
  GradientBlock gradient_;
};

}  // namespace gait::gaitopt::detail
