// The solver-agnostic NLP layer: layout, sparse Jacobian assembly, evaluation cache, finite-
// difference mode, derivative check, solution access, best point, solver scaling.
#include "gait/errors.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "gait/opt/derivative_check.hpp"
#include "gait/opt/evaluator.hpp"
#include "gait/opt/problem.hpp"
#include "gait/opt/solve_session.hpp"
#include "gait/opt/solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

namespace {

using gait::opt::ConstraintSet;
using gait::opt::CostTerm;
using gait::opt::JacobianEntry;
using gait::opt::Problem;
using gait::opt::SparsityPattern;
using gait::opt::VariableSet;
using gait::opt::VariableValues;

// g0 = a0 b0 + sin(a1), g1 = a1^2 b2; sparse in both a and b. `wrong_entry` corrupts dg1/db2,
// `missing_entry` leaves dg0/da1 out of the declared sparsity.
class Coupling : public ConstraintSet {
 public:
  Coupling(bool wrong_entry = false, bool missing_entry = false)
      : ConstraintSet("coupling", Eigen::Vector2d(0.5, -gait::opt::infinity), Eigen::Vector2d(0.5, 1.0)),
        wrong_entry_(wrong_entry),
        missing_entry_(missing_entry) {}
  std::vector<std::string> dependencies() const override { return {"a", "b"}; }
  void evaluate(const VariableValues& x, Eigen::Ref<Eigen::VectorXd> g) const override {
    const auto a = x("a");
    const auto b = x("b");
    g[0] = a[0] * b[0] + std::sin(a[1]);
    g[1] = a[1] * a[1] * b[2];
  }
  SparsityPattern jacobian_sparsity(const std::string& set, Eigen::Index cols) const override {
    if (set == "a") {
      if (missing_entry_) return {2, cols, {{0, 0}, {1, 1}}};
      return {2, cols, {{0, 0}, {0, 1}, {1, 1}}};
    }
    return {2, cols, {{0, 0}, {1, 2}}};
  }
  void jacobian_block(const VariableValues& x, const std::string& set, Eigen::Ref<Eigen::VectorXd> v) const override {
    const auto a = x("a");
    const auto b = x("b");
    if (set == "a") {
      if (missing_entry_) {
        v << b[0], 2.0 * a[1] * b[2];
      } else {
        v << b[0], std::cos(a[1]), 2.0 * a[1] * b[2];
      }
    } else {
      v << a[0], a[1] * a[1] + (wrong_entry_ ? 1.0 : 0.0);
    }
  }

 private:
  bool wrong_entry_, missing_entry_;
};

// g = b0 + b1^2 + exp(b2) <= 4, dense w.r.t. b.
class Budget : public ConstraintSet {
 public:
  Budget() : ConstraintSet("budget", Eigen::VectorXd::Constant(1, -gait::opt::infinity), Eigen::VectorXd::Constant(1, 4.0)) {}
  std::vector<std::string> dependencies() const override { return {"b"}; }
  void evaluate(const VariableValues& x, Eigen::Ref<Eigen::VectorXd> g) const override {
    const auto b = x("b");
    g[0] = b[0] + b[1] * b[1] + std::exp(b[2]);
  }
  void jacobian_block(const VariableValues& x, const std::string&, Eigen::Ref<Eigen::VectorXd> v) const override {
    const auto b = x("b");
    gait::opt::dense_block(v, 1, 3) << 1.0, 2.0 * b[1], std::exp(b[2]);
  }
};

// c = a0^2 + a1 b1 + b2^4
class Smooth : public CostTerm {
 public:
  Smooth() : CostTerm("smooth", 2.0) {}
  std::vector<std::string> dependencies() const override { return {"a", "b"}; }
  double evaluate(const VariableValues& x) const override {
    const auto a = x("a");
    const auto b = x("b");
    return a[0] * a[0] + a[1] * b[1] + std::pow(b[2], 4);
  }
  void gradient_block(const VariableValues& x, const std::string& set, Eigen::Ref<Eigen::VectorXd> g) const override {
    const auto a = x("a");
    const auto b = x("b");
    if (set == "a")
      g << 2.0 * a[0], b[1];
    else
      g << 0.0, a[1], 4.0 * std::pow(b[2], 3);
  }
};

// c = (b0 - 1)^2
class Anchor : public CostTerm {
 public:
  Anchor() : CostTerm("anchor", 0.5) {}
  std::vector<std::string> dependencies() const override { return {"b"}; }
  double evaluate(const VariableValues& x) const override { return std::pow(x("b")[0] - 1.0, 2); }
  void gradient_block(const VariableValues& x, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
    g << 2.0 * (x("b")[0] - 1.0), 0.0, 0.0;
  }
};

Problem make_problem(bool wrong_entry = false, bool missing_entry = false) {
  Problem problem;
  problem.add_variable_set(VariableSet("a", Eigen::Vector2d(0.3, -0.7), Eigen::Vector2d(-2, -2), Eigen::Vector2d(2, 2),
                                       Eigen::Vector2d(1.0, 0.5)));
  problem.add_variable_set(VariableSet("b", Eigen::Vector3d(1.1, 0.4, -0.2)));
  problem.add_constraint_set(std::make_shared<Coupling>(wrong_entry, missing_entry));
  problem.add_constraint_set(std::make_shared<Budget>());
  problem.add_cost_term(std::make_shared<Smooth>());
  problem.add_cost_term(std::make_shared<Anchor>());
  return problem;
}

// The stacked functions written out by hand, independently of the layout code.
double objective_by_hand(const Eigen::VectorXd& x) {
  return 2.0 * (x[0] * x[0] + x[1] * x[3] + std::pow(x[4], 4)) + 0.5 * std::pow(x[2] - 1.0, 2);
}
Eigen::Vector3d constraints_by_hand(const Eigen::VectorXd& x) {
  return {x[0] * x[2] + std::sin(x[1]), x[1] * x[1] * x[4], x[2] + x[3] * x[3] + std::exp(x[4])};
}

Eigen::VectorXd test_point() {
  Eigen::VectorXd x(5);
  x << 0.8, -0.4, 1.3, 0.6, 0.35;
  return x;
}

TEST(OptProblem, LayoutStacksSetsInOrder) {
  const Problem problem = make_problem();
  EXPECT_EQ(problem.num_variables(), 5);
  EXPECT_EQ(problem.num_constraints(), 3);
  EXPECT_EQ(problem.layout().variable_set("b").offset, 2);
  EXPECT_EQ(problem.layout().constraint_set("budget").offset, 2);
  Eigen::Index local = -1;
  EXPECT_EQ(problem.layout().variable_set_at(4, local).name, "b");
  EXPECT_EQ(local, 2);
  // 3 + 2 entries of coupling, 3 of budget.
  EXPECT_EQ(problem.jacobian_nonzeros(), 8);
  EXPECT_EQ(problem.variable_lower()[0], -2.0);
  EXPECT_EQ(problem.variable_upper()[3], gait::opt::infinity);
  EXPECT_EQ(problem.variable_scaling()[1], 0.5);
  EXPECT_EQ(problem.constraint_lower()[0], problem.constraint_upper()[0]);
}

TEST(OptProblem, ValuesMatchTheFunctionsWrittenOut) {
  const Problem problem = make_problem();
  gait::opt::Evaluator evaluator(problem);
  const Eigen::VectorXd x = test_point();
  EXPECT_NEAR(evaluator.objective(x), objective_by_hand(x), 1e-14);
  EXPECT_LT((evaluator.constraints(x) - constraints_by_hand(x)).norm(), 1e-14);
}

TEST(OptProblem, SparseJacobianAndGradientMatchCentralDifferences) {
  const Problem problem = make_problem();
  gait::opt::Evaluator evaluator(problem);
  const Eigen::VectorXd x = test_point();
  const Eigen::MatrixXd fd_jacobian = gait::numerics::central_difference_jacobian(
      [](const Eigen::VectorXd& y, Eigen::VectorXd& g) { g = constraints_by_hand(y); }, x, 3);
  const Eigen::MatrixXd fd_gradient = gait::numerics::central_difference_jacobian(
      [](const Eigen::VectorXd& y, Eigen::VectorXd& f) { f[0] = objective_by_hand(y); }, x, 1);
  const Eigen::MatrixXd jacobian = Eigen::MatrixXd(evaluator.jacobian(x));
  EXPECT_LT(gait::numerics::max_relative_error(jacobian, fd_jacobian), 1e-7);
  EXPECT_LT(gait::numerics::max_relative_error(evaluator.gradient(x).transpose(), fd_gradient), 1e-7);
  // Structural zeros really are zero in the difference quotients.
  EXPECT_EQ(fd_jacobian(1, 0), 0.0);
  EXPECT_EQ(fd_jacobian(0, 3), 0.0);
}

TEST(OptProblem, FiniteDifferenceModesApproximateTheExactDerivatives) {
  const Problem problem = make_problem();
  const Eigen::VectorXd x = test_point();
  gait::opt::Evaluator exact(problem);
  const Eigen::VectorXd gradient = exact.gradient(x);
  const Eigen::VectorXd jacobian = exact.jacobian_values(x);
  for (auto [mode, tolerance] : {std::pair{gait::opt::DerivativeMode::forward_difference, 1e-6},
                                 std::pair{gait::opt::DerivativeMode::central_difference, 1e-9}}) {
    gait::opt::EvaluatorOptions options;
    options.derivatives = mode;
    gait::opt::Evaluator fd(problem, options);
    EXPECT_LT((fd.gradient(x) - gradient).cwiseAbs().maxCoeff(), tolerance);
    EXPECT_LT((fd.jacobian_values(x) - jacobian).cwiseAbs().maxCoeff(), tolerance);
  }
}

TEST(OptProblem, FiniteDifferenceStepsStayInsideBounds) {
  // a0 sits on its upper bound; a set that throws outside the box must never be called there.
  class Guarded : public CostTerm {
   public:
    Guarded() : CostTerm("guarded") {}
    std::vector<std::string> dependencies() const override { return {"a"}; }
    double evaluate(const VariableValues& x) const override {
      if (x("a")[0] > 1.0) throw std::domain_error("outside the box");
      return std::sqrt(1.0 - x("a")[0]) + x("a")[0] * x("a")[0];
    }
    void gradient_block(const VariableValues& x, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
      g[0] = -0.5 / std::sqrt(1.0 - x("a")[0]) + 2.0 * x("a")[0];
    }
  };
  Problem problem;
  problem.add_variable_set(VariableSet("a", Eigen::VectorXd::Constant(1, 1.0), Eigen::VectorXd::Constant(1, -1.0),
                                       Eigen::VectorXd::Constant(1, 1.0)));
  problem.add_cost_term(std::make_shared<Guarded>());
  for (auto mode : {gait::opt::DerivativeMode::forward_difference, gait::opt::DerivativeMode::central_difference}) {
    gait::opt::EvaluatorOptions options;
    options.derivatives = mode;
    gait::opt::Evaluator fd(problem, options);
    const Eigen::VectorXd x = Eigen::VectorXd::Constant(1, 0.75);
    EXPECT_NO_THROW(fd.gradient(Eigen::VectorXd::Constant(1, 1.0)));  // steps inwards at the bound
    // Away from the bound the quotient approximates -1/(2 sqrt(1-x)) + 2x.
    EXPECT_NEAR(fd.gradient(x)[0], -0.5 / std::sqrt(0.25) + 1.5, 1e-6);
  }
}

TEST(OptProblem, CachePreparesEachPointOnce) {
  Problem problem = make_problem();
  int prepared = 0;
  problem.set_prepare([&](const VariableValues&) { ++prepared; });
  gait::opt::Evaluator evaluator(problem);
  const Eigen::VectorXd x = test_point();
  evaluator.objective(x);
  evaluator.constraints(x);
  evaluator.gradient(x);
  evaluator.jacobian_values(x);
  evaluator.objective(x);
  EXPECT_EQ(prepared, 1);
  EXPECT_EQ(evaluator.counts().points, 1);
  EXPECT_EQ(evaluator.counts().objective, 2);
  Eigen::VectorXd y = x;
  y[3] += 1e-3;
  evaluator.constraints(y);
  EXPECT_EQ(prepared, 2);
  EXPECT_EQ(evaluator.counts().constraints, 2);
}

TEST(OptProblem, PrepareHookSeesThePointBeforeTheSets) {
  // A cost that reads what the hook computed: the shared-work pattern of simulation-based sets.
  auto shared = std::make_shared<double>(0.0);
  class FromHook : public CostTerm {
   public:
    explicit FromHook(std::shared_ptr<double> value) : CostTerm("from_hook"), value_(std::move(value)) {}
    std::vector<std::string> dependencies() const override { return {"a"}; }
    double evaluate(const VariableValues&) const override { return *value_; }
    void gradient_block(const VariableValues& x, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
      g << 2.0 * x("a")[0], 0.0;
    }
   private:
    std::shared_ptr<double> value_;
  };
  Problem problem;
  problem.add_variable_set(VariableSet("a", Eigen::Vector2d(0.0, 0.0)));
  problem.add_cost_term(std::make_shared<FromHook>(shared));
  problem.set_prepare([shared](const VariableValues& x) { *shared = x("a")[0] * x("a")[0]; });
  gait::opt::EvaluatorOptions options;
  options.derivatives = gait::opt::DerivativeMode::central_difference;
  gait::opt::Evaluator evaluator(problem, options);
  const Eigen::Vector2d x(1.5, 0.0);
  EXPECT_DOUBLE_EQ(evaluator.objective(x), 2.25);
  EXPECT_NEAR(evaluator.gradient(x)[0], 3.0, 1e-8);  // every perturbed point was prepared too
  EXPECT_EQ(evaluator.counts().points, 1 + 2 * 2);
}

TEST(OptProblem, FiniteDifferenceSweepCostsOnePointPerStep) {
  for (auto [mode, per_variable] : {std::pair{gait::opt::DerivativeMode::forward_difference, 1},
                                    std::pair{gait::opt::DerivativeMode::central_difference, 2}}) {
    const Problem problem = make_problem();
    gait::opt::EvaluatorOptions options;
    options.derivatives = mode;
    gait::opt::Evaluator evaluator(problem, options);
    const Eigen::VectorXd x = test_point();
    evaluator.objective(x);
    evaluator.constraints(x);
    evaluator.gradient(x);
    evaluator.jacobian_values(x);  // same sweep as the gradient
    EXPECT_EQ(evaluator.counts().points, 1 + per_variable * 5);
  }
}

TEST(OptProblem, DerivativeCheckPassesOnCorrectDerivatives) {
  const Problem problem = make_problem();
  const auto report = gait::opt::check_derivatives(problem, test_point());
  EXPECT_TRUE(report.passed()) << report.to_string();
  EXPECT_EQ(report.entries_checked, 4 * 5);
  EXPECT_LT(report.max_error, 1e-8);
}

TEST(OptProblem, DerivativeCheckNamesAWrongJacobianEntry) {
  const Problem problem = make_problem(/*wrong_entry=*/true);
  const auto report = gait::opt::check_derivatives(problem, test_point());
  ASSERT_FALSE(report.passed());
  EXPECT_EQ(report.failures, 1);
  ASSERT_FALSE(report.worst.empty());
  const auto& worst = report.worst.front();
  EXPECT_EQ(worst.function_set, "coupling");
  EXPECT_EQ(worst.function_row, 1);
  EXPECT_EQ(worst.variable_set, "b");
  EXPECT_EQ(worst.variable_index, 2);
  EXPECT_TRUE(worst.declared);
  EXPECT_NEAR(worst.analytic - worst.finite_difference, 1.0, 1e-8);
  EXPECT_NE(report.to_string().find("coupling[1] / d b[2]"), std::string::npos) << report.to_string();
}

TEST(OptProblem, DerivativeCheckFindsAnEntryMissingFromTheSparsity) {
  const Problem problem = make_problem(false, /*missing_entry=*/true);
  const auto report = gait::opt::check_derivatives(problem, test_point());
  ASSERT_FALSE(report.passed());
  const auto& worst = report.worst.front();
  EXPECT_EQ(worst.function_set, "coupling");
  EXPECT_EQ(worst.function_row, 0);
  EXPECT_EQ(worst.variable_set, "a");
  EXPECT_EQ(worst.variable_index, 1);
  EXPECT_FALSE(worst.declared);
  EXPECT_NEAR(worst.finite_difference, std::cos(test_point()[1]), 1e-8);
}

TEST(OptProblem, SolutionGivesNamedAccessAndTheWorstViolation) {
  const Problem problem = make_problem();
  gait::opt::Evaluator evaluator(problem);
  const Eigen::VectorXd x = test_point();
  const gait::opt::Solution solution = evaluator.solution(x);
  EXPECT_EQ(solution.variables("b"), x.tail(3));
  const Eigen::Vector3d g = constraints_by_hand(x);
  EXPECT_NEAR(solution.constraint_values("budget")[0], g[2], 1e-14);
  // coupling row 0 is an equality with target 0.5; budget (<= 4) and row 1 (<= 1) hold here.
  ASSERT_LT(g[2], 4.0);
  ASSERT_LT(g[1], 1.0);
  EXPECT_NEAR(solution.max_violation(), std::abs(g[0] - 0.5), 1e-14);
  EXPECT_EQ(solution.most_violated_set(), "coupling");
  EXPECT_EQ(solution.most_violated_row(), 0);
  EXPECT_EQ(solution.max_violation("budget"), 0.0);
  EXPECT_THROW(solution.variables("c"), std::out_of_range);
  EXPECT_THROW(solution.constraint_values("a"), std::out_of_range);
}

TEST(OptProblem, BestPointPrefersFeasibleThenLowerObjective) {
  // min x0 + x1  s.t.  x0^2 + x1^2 <= 1
  class Disc : public ConstraintSet {
   public:
    Disc() : ConstraintSet("disc", Eigen::VectorXd::Constant(1, -gait::opt::infinity), Eigen::VectorXd::Constant(1, 1.0)) {}
    std::vector<std::string> dependencies() const override { return {"x"}; }
    void evaluate(const VariableValues& x, Eigen::Ref<Eigen::VectorXd> g) const override { g[0] = x("x").squaredNorm(); }
    void jacobian_block(const VariableValues& x, const std::string&, Eigen::Ref<Eigen::VectorXd> v) const override {
      v = 2.0 * x("x");
    }
  };
  class Sum : public CostTerm {
   public:
    Sum() : CostTerm("sum") {}
    std::vector<std::string> dependencies() const override { return {"x"}; }
    double evaluate(const VariableValues& x) const override { return x("x").sum(); }
    void gradient_block(const VariableValues&, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
      g.setOnes();
    }
  };
  Problem problem;
  problem.add_variable_set(VariableSet("x", Eigen::Vector2d::Zero()));
  problem.add_constraint_set(std::make_shared<Disc>());
  problem.add_cost_term(std::make_shared<Sum>());
  gait::opt::Evaluator evaluator(problem);
  auto visit = [&](double a, double b) {
    const Eigen::Vector2d x(a, b);
    evaluator.objective(x);
    evaluator.constraints(x);
  };
  visit(3.0, 3.0);    // infeasible, violation 17
  EXPECT_NEAR(evaluator.best().max_violation(), 17.0, 1e-12);
  visit(1.0, 1.0);    // infeasible, violation 1: better
  EXPECT_NEAR(evaluator.best().objective(), 2.0, 1e-12);
  visit(0.5, 0.5);    // feasible, f = 1
  visit(-2.0, -2.0);  // lower f but infeasible: not better
  visit(-0.6, 0.0);   // feasible, f = -0.6: better
  visit(0.0, 0.0);    // feasible, higher f
  const auto best = evaluator.best();
  EXPECT_DOUBLE_EQ(best.objective(), -0.6);
  EXPECT_EQ(best.max_violation(), 0.0);
  EXPECT_EQ(best.variables("x"), Eigen::Vector2d(-0.6, 0.0));
}

TEST(OptProblem, SessionScalesValuesAndDerivativesConsistently) {
  // Non-trivial scalings on both sides: the session's derivatives must be those of its own
  // (scaled) functions.
  Problem problem;
  problem.add_variable_set(VariableSet("a", Eigen::Vector2d(0.3, -0.7), Eigen::Vector2d(-2, -2), Eigen::Vector2d(2, 2),
                                       Eigen::Vector2d(4.0, 0.25)));
  problem.add_variable_set(VariableSet("b", Eigen::Vector3d(1.1, 0.4, -0.2), Eigen::Vector3d::Constant(-5),
                                       Eigen::Vector3d::Constant(5), Eigen::Vector3d(2.0, 3.0, 0.5)));
  problem.add_constraint_set(std::make_shared<Coupling>());
  problem.add_constraint_set(std::make_shared<Budget>());
  problem.add_cost_term(std::make_shared<Smooth>());
  gait::opt::SolverOptions options;
  gait::opt::SolveSession session(problem, options);
  const Eigen::Vector<double, 5> z = (Eigen::Vector<double, 5>() << 0.2, -1.6, 0.65, 0.2, 0.7).finished();
  auto g_of_z = [&](const Eigen::VectorXd& zz, Eigen::VectorXd& g) {
    g.resize(3);
    ASSERT_TRUE(session.constraints(zz.data(), g.data()));
  };
  auto f_of_z = [&](const Eigen::VectorXd& zz, Eigen::VectorXd& f) {
    f.resize(1);
    ASSERT_TRUE(session.objective(zz.data(), f[0]));
  };
  const Eigen::MatrixXd fd_jacobian = gait::numerics::central_difference_jacobian(g_of_z, z, 3);
  const Eigen::MatrixXd fd_gradient = gait::numerics::central_difference_jacobian(f_of_z, z, 1);
  Eigen::VectorXd values(problem.jacobian_nonzeros());
  ASSERT_TRUE(session.jacobian_values(z.data(), values.data()));
  Eigen::MatrixXd jacobian = Eigen::MatrixXd::Zero(3, 5);
  for (std::size_t k = 0; k < problem.jacobian_structure().size(); ++k)
    jacobian(problem.jacobian_structure()[k].row, problem.jacobian_structure()[k].col) = values[k];
  Eigen::VectorXd gradient(5);
  ASSERT_TRUE(session.gradient(z.data(), gradient.data()));
  EXPECT_LT(gait::numerics::max_relative_error(jacobian, fd_jacobian), 1e-7);
  EXPECT_LT(gait::numerics::max_relative_error(gradient.transpose(), fd_gradient), 1e-7);
  // z bounds are x bounds divided by the scaling.
  EXPECT_DOUBLE_EQ(session.z_upper()[0], 0.5);
  EXPECT_DOUBLE_EQ(session.z_lower()[2], -5.0 / 2.0);
  EXPECT_DOUBLE_EQ(session.z_lower()[3], -5.0 / 3.0);
  EXPECT_DOUBLE_EQ(session.initial_z()[1], -0.7 / 0.25);
}

TEST(OptProblem, SessionCatchesExceptionsAndStops) {
  class Throws : public CostTerm {
   public:
    Throws() : CostTerm("throws") {}
    std::vector<std::string> dependencies() const override { return {"a"}; }
    double evaluate(const VariableValues&) const override { throw gait::DataError("model blew up"); }
    void gradient_block(const VariableValues&, const std::string&, Eigen::Ref<Eigen::VectorXd>) const override {}
  };
  Problem problem;
  problem.add_variable_set(VariableSet("a", Eigen::Vector2d(0, 0)));
  problem.add_cost_term(std::make_shared<Throws>());
  gait::opt::SolverOptions options;
  gait::opt::SolveSession session(problem, options);
  double f = 0;
  const double z[2] = {0, 0};
  EXPECT_FALSE(session.objective(z, f));
  EXPECT_TRUE(session.should_stop());
  EXPECT_EQ(session.stop_reason(), gait::opt::SolveSession::StopReason::evaluation_error);
  const auto result = session.finish(gait::opt::SolveStatus::other, "test", "test", 0, nullptr);
  EXPECT_EQ(result.status, gait::opt::SolveStatus::evaluation_error);
  EXPECT_NE(result.message.find("model blew up"), std::string::npos);
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::data_error);
}

TEST(OptProblem, RejectsInconsistentDescriptions) {
  using gait::DataError;
  EXPECT_THROW(VariableSet("v", Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(0, 1)), DataError);
  EXPECT_THROW(VariableSet("v", Eigen::Vector2d(0, NAN)), DataError);
  EXPECT_THROW(VariableSet("v", Eigen::Vector2d(0, 0), Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1),
                           Eigen::Vector2d(1, 0)),
               DataError);
  EXPECT_THROW(SparsityPattern(2, 2, {{0, 0}, {0, 0}}), std::invalid_argument);
  EXPECT_THROW(SparsityPattern(2, 2, {{2, 0}}), std::invalid_argument);

  Problem problem;
  EXPECT_THROW(problem.add_constraint_set(std::make_shared<Budget>()), std::invalid_argument);  // b unknown yet
  problem.add_variable_set(VariableSet("b", Eigen::Vector3d::Zero()));
  EXPECT_THROW(problem.add_variable_set(VariableSet("b", Eigen::Vector3d::Zero())), std::invalid_argument);
  problem.add_constraint_set(std::make_shared<Budget>());
  EXPECT_THROW(problem.add_constraint_set(std::make_shared<Budget>()), std::invalid_argument);
  EXPECT_THROW(problem.add_cost_term(std::make_shared<Smooth>()), std::invalid_argument);  // a unknown
  EXPECT_EQ(problem.num_constraints(), 1);  // failed additions leave the problem unchanged
  EXPECT_EQ(problem.jacobian_nonzeros(), 3);
}

TEST(OptProblem, StatusNamesAndExitCodes) {
  gait::opt::SolveResult result;
  result.status = gait::opt::SolveStatus::converged;
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::ok);
  result.status = gait::opt::SolveStatus::max_iterations;
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::failure);
  result.status = gait::opt::SolveStatus::evaluation_error;
  result.evaluation_exception = std::make_exception_ptr(std::runtime_error("x"));
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::software);
  EXPECT_EQ(gait::opt::to_string(gait::opt::SolveStatus::restoration_failed), "restoration_failed");
  EXPECT_EQ(gait::opt::to_string(gait::opt::SolveStatus::user_stop), "user_stop");
}

}  // namespace
