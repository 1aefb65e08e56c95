// The Ipopt and NLopt adapters on problems with known optima (Hock-Schittkowski), and every way
// a solve can end: converged, iteration and time limits, stop request, infeasible, evaluation
// error, bad options; plus Ipopt's derivative checker and concurrent solves.
#include "gait/errors.hpp"
#include "gait/opt/problem.hpp"
#include "gait/opt/solve_session.hpp"
#include "gait/opt/solver.hpp"
#include "gait/solvers/factory.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

namespace {

using gait::opt::ConstraintSet;
using gait::opt::CostTerm;
using gait::opt::Problem;
using gait::opt::SolveResult;
using gait::opt::SolverOptions;
using gait::opt::SolveStatus;
using gait::opt::VariableSet;
using gait::opt::VariableValues;

// ---- Hock-Schittkowski 71 ------------------------------------------------------------------
//   min x0 x3 (x0 + x1 + x2) + x2   s.t.  x0 x1 x2 x3 >= 25,  sum x_i^2 = r2,  1 <= x <= 5.
// With r2 = 40: f* = 17.0140173, x* = (1, 4.7429996, 3.8211500, 1.3794083) (Hock & Schittkowski
// 1981, digits as commonly tabulated).
// With r2 > 100 the sphere lies outside the box: infeasible.

struct Hs71Options {
  double sphere_radius_squared = 40.0;
  bool wrong_sphere_jacobian = false;
  int throw_at_evaluation = -1;  // objective evaluation (0-based) that throws
  bool nan_objective = false;    // the objective is NaN everywhere
  std::set<int> nan_at_evaluations;  // objective evaluations (0-based) that return NaN
  Eigen::Vector4d scaling = Eigen::Vector4d::Ones();
};

class Hs71Cost : public CostTerm {
 public:
  Hs71Cost(int throw_at, bool nan, std::set<int> nan_at)
      : CostTerm("hs71"), throw_at_(throw_at), nan_(nan), nan_at_(std::move(nan_at)) {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  double evaluate(const VariableValues& v) const override {
    const int evaluation = evaluations_++;
    if (evaluation == throw_at_) throw std::runtime_error("simulated model failure in hs71");
    if (nan_ || nan_at_.count(evaluation) > 0) return std::numeric_limits<double>::quiet_NaN();
    const auto x = v("x");
    return x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2];
  }
  void gradient_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
    const auto x = v("x");
    g << x[3] * (2 * x[0] + x[1] + x[2]), x[0] * x[3], x[0] * x[3] + 1.0, x[0] * (x[0] + x[1] + x[2]);
  }

 private:
  int throw_at_;
  bool nan_;
  std::set<int> nan_at_;
  mutable int evaluations_ = 0;  // test-only failure injection
};

class Hs71Product : public ConstraintSet {
 public:
  Hs71Product() : ConstraintSet("product", Eigen::VectorXd::Constant(1, 25.0), Eigen::VectorXd::Constant(1, gait::opt::infinity)) {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override { g[0] = v("x").prod(); }
  void jacobian_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> j) const override {
    const auto x = v("x");
    j << x[1] * x[2] * x[3], x[0] * x[2] * x[3], x[0] * x[1] * x[3], x[0] * x[1] * x[2];
  }
};

class Hs71Sphere : public ConstraintSet {
 public:
  Hs71Sphere(double r2, bool wrong)
      : ConstraintSet("sphere", Eigen::VectorXd::Constant(1, r2), Eigen::VectorXd::Constant(1, r2)), wrong_(wrong) {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override { g[0] = v("x").squaredNorm(); }
  void jacobian_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> j) const override {
    j = 2.0 * v("x");
    if (wrong_) j[2] += 1.0;
  }

 private:
  bool wrong_;
};

Problem hs71(const Hs71Options& options = {}) {
  Problem problem;
  problem.add_variable_set(VariableSet("x", Eigen::Vector4d(1, 5, 5, 1), Eigen::Vector4d::Constant(1.0),
                                       Eigen::Vector4d::Constant(5.0), options.scaling));
  problem.add_constraint_set(std::make_shared<Hs71Product>());
  problem.add_constraint_set(std::make_shared<Hs71Sphere>(options.sphere_radius_squared, options.wrong_sphere_jacobian));
  problem.add_cost_term(
      std::make_shared<Hs71Cost>(options.throw_at_evaluation, options.nan_objective, options.nan_at_evaluations));
  return problem;
}

constexpr double hs71_optimum = 17.0140173;
const Eigen::Vector4d hs71_solution(1.0, 4.7429996, 3.8211500, 1.3794083);

// Violation of the HS71 constraints written out by hand, independently of the library.
double hs71_violation(const Eigen::Vector4d& x, double r2 = 40.0) {
  return std::max(std::max(25.0 - x.prod(), 0.0), std::abs(x.squaredNorm() - r2));
}

// ---- Hock-Schittkowski 7 (equality constrained) ---------------------------------------------
//   min log(1 + x0^2) - x1   s.t.  (1 + x0^2)^2 + x1^2 = 4,   x0 = (2, 2).
// On the constraint x1 = sqrt(4 - (1 + x0^2)^2) is largest at x0 = 0, and log(1 + x0^2) is
// smallest there too: x* = (0, sqrt 3), f* = -sqrt 3.

class Hs7Cost : public CostTerm {
 public:
  Hs7Cost() : CostTerm("hs7") {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  double evaluate(const VariableValues& v) const override { return std::log1p(v("x")[0] * v("x")[0]) - v("x")[1]; }
  void gradient_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
    const double x0 = v("x")[0];
    g << 2 * x0 / (1 + x0 * x0), -1.0;
  }
};

class Hs7Circle : public ConstraintSet {
 public:
  Hs7Circle() : ConstraintSet("circle", Eigen::VectorXd::Constant(1, 4.0), Eigen::VectorXd::Constant(1, 4.0)) {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override {
    const double a = 1 + v("x")[0] * v("x")[0];
    g[0] = a * a + v("x")[1] * v("x")[1];
  }
  void jacobian_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> j) const override {
    const double x0 = v("x")[0];
    j << 4 * x0 * (1 + x0 * x0), 2 * v("x")[1];
  }
};

Problem hs7() {
  Problem problem;
  problem.add_variable_set(VariableSet("x", Eigen::Vector2d(2.0, 2.0)));
  problem.add_constraint_set(std::make_shared<Hs7Circle>());
  problem.add_cost_term(std::make_shared<Hs7Cost>());
  return problem;
}

// ---- Rosenbrock, free and inside the disc x0^2 + x1^2 <= 2 ----------------------------------
// f = (1 - x0)^2 + 100 (x1 - x0^2)^2 >= 0 with equality only at (1, 1), which lies on the disc's
// boundary: f* = 0, x* = (1, 1) in both cases, the disc constraint active in the second.

class Rosenbrock : public CostTerm {
 public:
  Rosenbrock() : CostTerm("rosenbrock") {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  double evaluate(const VariableValues& v) const override {
    const auto x = v("x");
    return std::pow(1 - x[0], 2) + 100 * std::pow(x[1] - x[0] * x[0], 2);
  }
  void gradient_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> g) const override {
    const auto x = v("x");
    g << -2 * (1 - x[0]) - 400 * x[0] * (x[1] - x[0] * x[0]), 200 * (x[1] - x[0] * x[0]);
  }
};

class Disc : public ConstraintSet {
 public:
  Disc() : ConstraintSet("disc", Eigen::VectorXd::Constant(1, -gait::opt::infinity), Eigen::VectorXd::Constant(1, 2.0)) {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override { g[0] = v("x").squaredNorm(); }
  void jacobian_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> j) const override {
    j = 2.0 * v("x");
  }
};

Problem rosenbrock(bool with_disc) {
  Problem problem;
  problem.add_variable_set(VariableSet("x", Eigen::Vector2d(-1.2, 1.0)));
  if (with_disc) problem.add_constraint_set(std::make_shared<Disc>());
  problem.add_cost_term(std::make_shared<Rosenbrock>());
  return problem;
}

SolverOptions quiet() {
  SolverOptions options;
  options.max_iterations = 500;
  return options;
}

SolveResult solve_with(const std::string& solver, const Problem& problem, const SolverOptions& options = quiet()) {
  return gait::solvers::make_solver(solver)->solve(problem, options);
}

class GradientSolvers : public ::testing::TestWithParam<std::string> {};
INSTANTIATE_TEST_SUITE_P(Opt, GradientSolvers, ::testing::Values("ipopt", "nlopt-slsqp", "fpsqp"));

TEST_P(GradientSolvers, SolvesHs71) {
  const SolveResult result = solve_with(GetParam(), hs71());
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status << " " << result.message;
  EXPECT_NEAR(result.objective(), hs71_optimum, 1e-6 * hs71_optimum);
  const Eigen::Vector4d x = result.final_point.variables("x");
  EXPECT_LT((x - hs71_solution).cwiseAbs().maxCoeff(), 1e-5) << x.transpose();
  EXPECT_LT(hs71_violation(x), 1e-6);
  EXPECT_NEAR(result.max_violation(), hs71_violation(x), 1e-12);
  EXPECT_GT(result.iterations, 0);
  EXPECT_GT(result.evaluations.gradient, 0);
  EXPECT_GT(result.evaluations.jacobian, 0);
  // The best point is feasible and no worse than where the solver ended.
  ASSERT_FALSE(result.best_point.empty());
  EXPECT_LE(result.best_point.max_violation(), 1e-6);
  EXPECT_LE(result.best_point.objective(), result.objective() + 1e-12);
}

TEST_P(GradientSolvers, SolvesHs71InScaledVariables) {
  Hs71Options options;
  options.scaling = Eigen::Vector4d(0.5, 4.0, 2.0, 0.1);
  const SolveResult result = solve_with(GetParam(), hs71(options));
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status;
  EXPECT_NEAR(result.objective(), hs71_optimum, 1e-6 * hs71_optimum);
  // The optimum is flat along the sphere, so x is determined less sharply than f.
  EXPECT_LT((result.final_point.variables("x") - hs71_solution).cwiseAbs().maxCoeff(), 1e-3);
}

TEST_P(GradientSolvers, SolvesEqualityConstrainedHs7) {
  const SolveResult result = solve_with(GetParam(), hs7());
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status;
  EXPECT_NEAR(result.objective(), -std::sqrt(3.0), 1e-7);
  const Eigen::Vector2d x = result.final_point.variables("x");
  EXPECT_NEAR(x[0], 0.0, 1e-4);
  EXPECT_NEAR(x[1], std::sqrt(3.0), 1e-6);
  EXPECT_LT(result.final_point.max_violation("circle"), 1e-6);
}

void expect_rosenbrock_optimum(const std::string& solver, bool with_disc) {
  const SolveResult result = solve_with(solver, rosenbrock(with_disc));
  ASSERT_TRUE(result.succeeded()) << result.solver_status;
  EXPECT_LT(result.objective(), 1e-9);
  EXPECT_LT((result.final_point.variables("x") - Eigen::Vector2d(1, 1)).norm(), 1e-4);
  if (with_disc) {
    EXPECT_LT(result.max_violation(), 1e-6);
  }
}

TEST_P(GradientSolvers, SolvesRosenbrock) { expect_rosenbrock_optimum(GetParam(), false); }
TEST_P(GradientSolvers, SolvesRosenbrockWithItsOptimumOnTheDiscBoundary) { expect_rosenbrock_optimum(GetParam(), true); }

TEST_P(GradientSolvers, FiniteDifferenceModeReachesTheSameOptimumAtMoreModelEvaluations) {
  SolverOptions options = quiet();
  const SolveResult exact = solve_with(GetParam(), hs71(), options);
  options.derivatives = gait::opt::DerivativeMode::central_difference;
  const SolveResult fd = solve_with(GetParam(), hs71(), options);
  ASSERT_EQ(fd.status, SolveStatus::converged) << fd.solver_status;
  EXPECT_NEAR(fd.objective(), exact.objective(), 1e-6 * hs71_optimum);
  // Central differences cost 2n = 8 extra points at every point where derivatives are needed.
  EXPECT_GT(fd.evaluations.points, 4 * exact.evaluations.points);
}

TEST_P(GradientSolvers, IterationLimitReportsTheBestPointAndItsViolation) {
  SolverOptions options = quiet();
  options.max_iterations = 3;
  const SolveResult result = solve_with(GetParam(), hs71(), options);
  EXPECT_EQ(result.status, SolveStatus::max_iterations) << result.solver_status;
  EXPECT_FALSE(result.succeeded());
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::failure);
  ASSERT_FALSE(result.best_point.empty());
  const Eigen::Vector4d best = result.best_point.variables("x");
  EXPECT_NEAR(result.best_point.max_violation(), hs71_violation(best), 1e-12);
  const double f = best[0] * best[3] * (best[0] + best[1] + best[2]) + best[2];
  EXPECT_NEAR(result.best_point.objective(), f, 1e-12);
  EXPECT_FALSE(result.best_point.most_violated_set().empty() && result.best_point.max_violation() > 0);
}

TEST_P(GradientSolvers, EvaluationThatThrowsIsReportedNotPropagated) {
  Hs71Options options;
  options.throw_at_evaluation = 4;
  SolveResult result;
  ASSERT_NO_THROW(result = solve_with(GetParam(), hs71(options)));
  EXPECT_EQ(result.status, SolveStatus::evaluation_error) << result.solver_status;
  EXPECT_NE(result.message.find("simulated model failure in hs71"), std::string::npos) << result.message;
  ASSERT_TRUE(result.evaluation_exception);
  EXPECT_THROW(std::rethrow_exception(result.evaluation_exception), std::runtime_error);
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::software);
  EXPECT_FALSE(result.best_point.empty());  // four points were evaluated before the failure
}

TEST_P(GradientSolvers, NanEverywhereIsAnEvaluationErrorWithoutException) {
  Hs71Options options;
  options.nan_objective = true;
  const SolveResult result = solve_with(GetParam(), hs71(options));
  EXPECT_EQ(result.status, SolveStatus::evaluation_error) << result.solver_status;
  EXPECT_NE(result.message.find("NaN"), std::string::npos) << result.message;
  EXPECT_FALSE(result.evaluation_exception);
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::failure);
  EXPECT_TRUE(result.best_point.empty());  // no point with a finite objective
}

// A trial gait that falls evaluates to NaN; a line search steps back from it instead of failing.
TEST_P(GradientSolvers, NanTrialPointsAreSteppedBackFrom) {
  Hs71Options options;
  options.nan_at_evaluations = {1, 2};  // the first two trial points after the start
  const SolveResult result = solve_with(GetParam(), hs71(options));
  ASSERT_TRUE(result.succeeded()) << result.solver_status << ": " << result.message;
  const Eigen::Vector4d x = result.final_point.variables("x");
  EXPECT_LT((x - hs71_solution).cwiseAbs().maxCoeff(), 1e-4) << x.transpose();
  EXPECT_NEAR(result.objective(), hs71_optimum, 1e-5);
  EXPECT_LE(hs71_violation(x), 1e-6);
}

TEST_P(GradientSolvers, ProgressCallbackThatThrowsEndsTheSolveCleanly) {
  SolverOptions options = quiet();
  options.progress = [](const gait::opt::IterationProgress& progress) {
    if (progress.iteration == 2) throw std::runtime_error("printer on fire");
  };
  const SolveResult result = solve_with(GetParam(), hs71(), options);
  EXPECT_EQ(result.status, SolveStatus::evaluation_error) << result.solver_status;
  EXPECT_NE(result.message.find("progress callback: printer on fire"), std::string::npos) << result.message;
  EXPECT_FALSE(result.best_point.empty());
}

TEST_P(GradientSolvers, StopRequestFromTheProgressCallbackEndsTheSolve) {
  constexpr int stop_after = 3;
  std::atomic<bool> stop{false};
  int last_iteration = -1, reports = 0;
  double last_elapsed = -1.0;
  bool monotone = true;
  SolverOptions options = quiet();
  options.stop_request = &stop;
  options.progress = [&](const gait::opt::IterationProgress& progress) {
    monotone = monotone && progress.iteration > last_iteration && progress.elapsed_seconds >= last_elapsed;
    last_iteration = progress.iteration;
    last_elapsed = progress.elapsed_seconds;
    if (++reports == stop_after) stop = true;
  };
  const SolveResult result = solve_with(GetParam(), hs71(), options);
  EXPECT_EQ(result.status, SolveStatus::user_stop) << result.solver_status;
  EXPECT_EQ(reports, stop_after);
  EXPECT_TRUE(monotone);
  EXPECT_FALSE(result.best_point.empty());
  EXPECT_FALSE(result.final_point.empty());
}

TEST_P(GradientSolvers, WallTimeLimitEndsTheSolve) {
  SolverOptions options = quiet();
  options.max_wall_time = 1e-9;
  const SolveResult result = solve_with(GetParam(), hs71(), options);
  EXPECT_EQ(result.status, SolveStatus::max_time) << result.solver_status;
}

TEST_P(GradientSolvers, InfeasibleProblemIsReportedInfeasible) {
  Hs71Options options;
  options.sphere_radius_squared = 120.0;  // > 4 * 5^2: no point of the box reaches the sphere
  const SolveResult result = solve_with(GetParam(), hs71(options));
  EXPECT_EQ(result.status, SolveStatus::infeasible) << result.solver_status;
  ASSERT_FALSE(result.best_point.empty());
  // The least violation possible is at x = 5: |100 - 120| = 20 (less a hair: Ipopt relaxes the
  // bounds by 1e-8 relative, so x may reach 5 + 5e-8).
  EXPECT_GE(result.best_point.max_violation(), 20.0 - 1e-4);
  EXPECT_EQ(result.best_point.most_violated_set(), "sphere");
}

TEST(OptSolvers, IpoptAndSlsqpAgreeOnTheOptimum) {
  for (const Problem& problem : {hs71(), hs7()}) {
    const SolveResult ipopt = solve_with("ipopt", problem);
    const SolveResult slsqp = solve_with("nlopt-slsqp", problem);
    ASSERT_TRUE(ipopt.succeeded() && slsqp.succeeded());
    EXPECT_NEAR(ipopt.objective(), slsqp.objective(), 1e-6 * std::abs(ipopt.objective()));
  }
}

// The differenced Hessian of the Lagrangian against HS71's closed-form second derivatives, in
// scaled solver coordinates (H_z = S H_x S, g scaled) and at HS71's start, where x1 and x2 sit on
// their upper bounds (their columns are differenced backwards).
TEST(OptSolvers, DifferencedLagrangianHessianMatchesTheClosedForm) {
  Hs71Options scaled;
  scaled.scaling = Eigen::Vector4d(2.0, 0.5, 1.0, 3.0);
  const Problem problem = hs71(scaled);
  const SolverOptions options = quiet();
  gait::opt::SolveSession session(problem, options);
  const Eigen::VectorXd z = session.initial_z();
  const Eigen::Vector4d x = z.cwiseProduct(problem.variable_scaling());
  const Eigen::Vector2d lambda(-0.7, 1.9);
  const double sigma = 0.8;
  Eigen::MatrixXd H;
  ASSERT_TRUE(session.lagrangian_hessian(z.data(), sigma, lambda.data(), 1e-6, H));
  Eigen::Matrix4d f = Eigen::Matrix4d::Zero(), product = Eigen::Matrix4d::Zero();
  f(0, 0) = 2 * x[3];
  f(0, 1) = f(1, 0) = f(0, 2) = f(2, 0) = x[3];
  f(0, 3) = f(3, 0) = 2 * x[0] + x[1] + x[2];
  f(1, 3) = f(3, 1) = f(2, 3) = f(3, 2) = x[0];
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      if (i != j) product(i, j) = x.prod() / (x[i] * x[j]);
  const Eigen::VectorXd gs = problem.constraint_scaling();
  const Eigen::Matrix4d Hx = sigma * f + lambda[0] / gs[0] * product + lambda[1] / gs[1] * 2.0 * Eigen::Matrix4d::Identity();
  const Eigen::Matrix4d S = problem.variable_scaling().asDiagonal();
  const Eigen::Matrix4d expected = S * Hx * S;
  EXPECT_LT((H - expected).cwiseAbs().maxCoeff(), 1e-5 * expected.cwiseAbs().maxCoeff()) << H << "\n\n" << expected;
}

// With hessian_approximation = "exact" the adapter gives Ipopt that differenced Hessian: Newton's
// method instead of the limited-memory quasi-Newton one. Same optima; on Rosenbrock, where the
// curvature is everything, in about half the iterations (22 against 47 free, 29 against 55 on the
// disc). HS71 and HS7, whose quasi-Newton solves are already short, gain nothing (8 against 8,
// 28 against 9: Newton's path from HS7's start is longer).
TEST(OptSolvers, IpoptWithTheDifferencedHessianReachesTheSameOptima) {
  SolverOptions newton_options = quiet();
  newton_options.solver_specific["hessian_approximation"] = std::string("exact");
  const std::vector<std::pair<Problem, double>> cases = {
      {hs71(), hs71_optimum}, {hs7(), -std::sqrt(3.0)}, {rosenbrock(false), 0.0}, {rosenbrock(true), 0.0}};
  for (size_t k = 0; k < cases.size(); ++k) {
    const auto& [problem, optimum] = cases[k];
    const SolveResult quasi_newton = solve_with("ipopt", problem);
    const SolveResult newton = solve_with("ipopt", problem, newton_options);
    ASSERT_EQ(newton.status, SolveStatus::converged) << "case " << k << ": " << newton.solver_status;
    EXPECT_NEAR(newton.objective(), optimum, 1e-6 * std::max(1.0, std::abs(optimum))) << "case " << k;
    if (k >= 2) EXPECT_LT(newton.iterations, 0.7 * quasi_newton.iterations) << "case " << k;
  }
}

TEST(OptSolvers, CobylaSolvesHs71WithoutDerivatives) {
  SolverOptions options = quiet();
  options.max_iterations = 5000;
  options.tolerance = 1e-10;
  const SolveResult result = solve_with("nlopt-cobyla", hs71(), options);
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status;
  EXPECT_NEAR(result.objective(), hs71_optimum, 1e-5 * hs71_optimum);
  EXPECT_EQ(result.evaluations.gradient, 0);
  EXPECT_EQ(result.evaluations.jacobian, 0);
}

TEST(OptSolvers, IpoptDerivativeCheckerPassesOnCorrectDerivatives) {
  SolverOptions options = quiet();
  options.derivative_test = true;
  const SolveResult result = solve_with("ipopt", hs71(), options);
  ASSERT_TRUE(result.derivative_test.ran);
  EXPECT_EQ(result.derivative_test.errors, 0);
  EXPECT_TRUE(result.derivative_test.findings.empty());
  EXPECT_EQ(result.status, SolveStatus::converged);
}

TEST(OptSolvers, IpoptDerivativeCheckerFlagsAWrongEntryByName) {
  Hs71Options wrong;
  wrong.wrong_sphere_jacobian = true;
  SolverOptions options = quiet();
  options.derivative_test = true;
  const SolveResult result = solve_with("ipopt", hs71(wrong), options);
  ASSERT_TRUE(result.derivative_test.ran);
  EXPECT_EQ(result.derivative_test.errors, 1);
  ASSERT_EQ(result.derivative_test.findings.size(), 1u);
  EXPECT_NE(result.derivative_test.findings[0].find("d sphere[0] / d x[2]"), std::string::npos)
      << result.derivative_test.findings[0];
}

TEST(OptSolvers, ConcurrentIpoptSolvesAreSerialisedAndCorrect) {
  using Clock = std::chrono::steady_clock;
  struct Span {
    Clock::time_point first, last;
  };
  Span spans[2];
  SolveResult results[2];
  auto run = [&](int k) {
    SolverOptions options = quiet();
    bool started = false;
    options.progress = [&, k](const gait::opt::IterationProgress&) {
      const auto now = Clock::now();
      if (!started) spans[k].first = now;
      started = true;
      spans[k].last = now;
    };
    results[k] = solve_with("ipopt", hs71(), options);
  };
  std::thread a(run, 0), b(run, 1);
  a.join();
  b.join();
  for (const auto& result : results) {
    ASSERT_EQ(result.status, SolveStatus::converged);
    EXPECT_NEAR(result.objective(), hs71_optimum, 1e-6 * hs71_optimum);
  }
  // One solve's iterations all come before the other's.
  EXPECT_TRUE(spans[0].last < spans[1].first || spans[1].last < spans[0].first);
}

TEST(OptSolvers, ConcurrentNloptSolvesAreCorrect) {
  SolveResult results[2];
  std::thread a([&] { results[0] = solve_with("nlopt-slsqp", hs71()); });
  std::thread b([&] { results[1] = solve_with("nlopt-slsqp", hs7()); });
  a.join();
  b.join();
  EXPECT_NEAR(results[0].objective(), hs71_optimum, 1e-6 * hs71_optimum);
  EXPECT_NEAR(results[1].objective(), -std::sqrt(3.0), 1e-7);
}

TEST(OptSolvers, BadOptionsAreConfigErrors) {
  SolverOptions options = quiet();
  options.solver_specific["linear_solver"] = std::string("ma27");
  EXPECT_THROW(solve_with("ipopt", hs71(), options), gait::ConfigError);
  options.solver_specific["linear_solver"] = std::string("mumps");
  EXPECT_NO_THROW(solve_with("ipopt", hs71(), options));
  options.solver_specific = {{"no_such_option", 1}};
  EXPECT_THROW(solve_with("ipopt", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"mu_strategy", 3.0}};  // a string option given a number
  EXPECT_THROW(solve_with("ipopt", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"hessian_approximation", std::string("bfgs")}};
  EXPECT_THROW(solve_with("ipopt", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"hessian_step", 1e-4}};  // the differenced Hessian's, without it
  EXPECT_THROW(solve_with("ipopt", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"hessian_approximation", std::string("exact")}, {"hessian_step", 0.5}};
  EXPECT_THROW(solve_with("ipopt", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"xtol_rell", 1e-8}};
  EXPECT_THROW(solve_with("nlopt-slsqp", hs71(), options), gait::ConfigError);
  options.solver_specific.clear();
  options.derivative_test = true;
  EXPECT_THROW(solve_with("nlopt-slsqp", hs71(), options), gait::ConfigError);
  try {
    gait::solvers::make_solver("snopt");
    FAIL() << "unknown solver accepted";
  } catch (const gait::ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("ipopt, nlopt-slsqp, nlopt-cobyla"), std::string::npos);
  }
}

TEST(OptSolvers, PassThroughOptionsReachIpopt) {
  SolverOptions options = quiet();
  options.solver_specific = {{"max_iter", 2}};  // overrides max_iterations
  const SolveResult result = solve_with("ipopt", hs71(), options);
  EXPECT_EQ(result.status, SolveStatus::max_iterations);
  EXPECT_EQ(result.iterations, 2);
}

// ---- the Levenberg–Marquardt feasibility solver ---------------------------------------------
// It ignores the cost: the checks are the constraints and bounds, computed here by hand.

TEST(LevenbergMarquardt, FindsAFeasiblePointOfHs71InsideTheBox) {
  SolverOptions options = quiet();
  options.constraint_tolerance = 1e-10;
  const SolveResult result = solve_with("lm", hs71(), options);
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status << " " << result.message;
  const Eigen::Vector4d x = result.final_point.variables("x");
  EXPECT_LE(hs71_violation(x), 1e-9);
  EXPECT_GE(x.minCoeff(), 1.0);
  EXPECT_LE(x.maxCoeff(), 5.0);
}

TEST(LevenbergMarquardt, ConvergesSuperlinearlyOnTheCircleOfHs7) {
  std::vector<double> violations;
  SolverOptions options = quiet();
  options.constraint_tolerance = 1e-13;
  options.progress = [&](const gait::opt::IterationProgress& p) { violations.push_back(p.constraint_violation); };
  const SolveResult result = solve_with("lm", hs7(), options);
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status << " " << result.message;
  const Eigen::Vector2d x = result.final_point.variables("x");
  EXPECT_NEAR(std::pow(1 + x[0] * x[0], 2) + x[1] * x[1], 4.0, 1e-12);
  // Gauss–Newton with vanishing damping converges superlinearly: from a violation of 25 to 1e-13
  // in a handful of steps (a method that halves the violation would need about 48).
  EXPECT_LE(violations.size(), 15u);
  EXPECT_GT(violations.front(), 20.0);
}

// Two equality rows on one variable, x = a and b x = 0, with a = 1.5 t and b = 1.5 for a
// tolerance t: |x − a| ≤ t and |b x| ≤ t hold together for x in [0.5 t, 0.667 t]. The least-squares
// point of the two rows, x = a / (1 + b²) = 0.46 t, leaves the first at 1.04 t: a restoration that
// lowers ‖v‖² ends there, above the tolerance, because the second row, already within it, pulls
// back as hard as if it had to be zero. Counting only the excess over half the tolerance, the
// balance moves to x = 0.54 t, where both rows are met.
class TwoLinearRows : public ConstraintSet {
 public:
  TwoLinearRows(double a, double b)
      : ConstraintSet("rows", Eigen::Vector2d(a, 0.0), Eigen::Vector2d(a, 0.0)), b_(b) {}
  std::vector<std::string> dependencies() const override { return {"x"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override {
    g << v("x")[0], b_ * v("x")[0];
  }
  void jacobian_block(const VariableValues&, const std::string&, Eigen::Ref<Eigen::VectorXd> j) const override {
    j << 1.0, b_;
  }

 private:
  double b_;
};

TEST(LevenbergMarquardt, RowsWithinTheToleranceDoNotHoldAViolatedRowAboveIt) {
  const double t = 1e-6;
  Problem problem;
  // Both rows off their targets from the start (a row exactly on target is left out of the
  // first step's model).
  problem.add_variable_set(VariableSet("x", Eigen::VectorXd::Constant(1, 0.1 * t)));
  problem.add_constraint_set(std::make_shared<TwoLinearRows>(1.5 * t, 1.5));
  SolverOptions options = quiet();
  options.constraint_tolerance = t;
  const SolveResult result = solve_with("lm", problem, options);
  ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status;
  const double x = result.final_point.variables("x")[0];
  EXPECT_LE(std::abs(x - 1.5 * t), t);
  EXPECT_LE(std::abs(1.5 * x), t);
}

TEST(LevenbergMarquardt, InfeasibleProblemStallsAtTheLeastViolationAndSaysSo) {
  Hs71Options hs;
  hs.sphere_radius_squared = 120.0;  // the box corner x = 5 reaches 100 at most
  const SolveResult result = solve_with("lm", hs71(hs));
  EXPECT_EQ(result.status, SolveStatus::infeasible) << result.solver_status;
  EXPECT_NE(result.solver_status.find("local minimum of the violation"), std::string::npos) << result.solver_status;
  const Eigen::Vector4d x = result.final_point.variables("x");
  EXPECT_LE(x.maxCoeff(), 5.0);  // bounds are kept exactly
  EXPECT_NEAR(result.final_point.max_violation(), 20.0, 1e-6);
  EXPECT_EQ(gait::opt::exit_code(result), gait::ExitCode::failure);
}

TEST(LevenbergMarquardt, EvaluationFailuresAndLimitsAreReported) {
  Hs71Options throwing;
  throwing.throw_at_evaluation = 0;
  SolveResult result;
  // The cost is evaluated for the progress report; its exception ends the solve cleanly.
  ASSERT_NO_THROW(result = solve_with("lm", hs71(throwing)));
  EXPECT_EQ(result.status, SolveStatus::evaluation_error);
  SolverOptions options = quiet();
  options.max_wall_time = 1e-9;
  EXPECT_EQ(solve_with("lm", hs71(), options).status, SolveStatus::max_time);
  options = quiet();
  options.max_iterations = 0;
  EXPECT_EQ(solve_with("lm", hs71(), options).status, SolveStatus::max_iterations);
  options = quiet();
  options.solver_specific = {{"damping", 1.0}};
  EXPECT_THROW(solve_with("lm", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"initial_damping", -1.0}};
  EXPECT_THROW(solve_with("lm", hs71(), options), gait::ConfigError);
  options.solver_specific.clear();
  options.derivative_test = true;
  EXPECT_THROW(solve_with("lm", hs71(), options), gait::ConfigError);
}

// ---- Feasible-path SQP ----------------------------------------------------------------------

// Its defining property: once the start is restored, every iterate meets the constraints.
TEST(FeasiblePathSqp, EveryIterateIsFeasibleAndTheOptimumIsReached) {
  for (const bool circle : {false, true}) {
    std::vector<double> violations;
    SolverOptions options = quiet();
    options.progress = [&](const gait::opt::IterationProgress& p) { violations.push_back(p.constraint_violation); };
    const SolveResult result = solve_with("fpsqp", circle ? hs7() : hs71(), options);
    ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status;
    ASSERT_GE(violations.size(), 3u);
    for (size_t k = 0; k < violations.size(); ++k) EXPECT_LE(violations[k], options.constraint_tolerance) << "iteration " << k;
    if (circle) {
      EXPECT_NEAR(result.objective(), -std::sqrt(3.0), 1e-6);  // the circle holds to constraint_tolerance (1e-6)
    } else {
      EXPECT_NEAR(result.objective(), hs71_optimum, 1e-6);
      EXPECT_LE(hs71_violation(result.final_point.variables("x")), options.constraint_tolerance);
    }
  }
}

// The circle of HS7, counting its Jacobian evaluations.
class CountedHs7Circle : public Hs7Circle {
 public:
  explicit CountedHs7Circle(std::shared_ptr<int> jacobians) : jacobians_(std::move(jacobians)) {}
  void jacobian_block(const VariableValues& v, const std::string& set, Eigen::Ref<Eigen::VectorXd> j) const override {
    ++*jacobians_;
    Hs7Circle::jacobian_block(v, set, j);
  }

 private:
  std::shared_ptr<int> jacobians_;
};

// A trial step leaves a second-order violation; simplified Newton through the iterate's Jacobian
// removes it without new Jacobians, so the same optimum costs fewer of them than with the
// Levenberg–Marquardt restoration alone (max_correction_steps = 0). Broyden updates of that
// Jacobian along the corrections (secant_corrections, the default) rescue corrections the
// circle's curvature stalls, and save more.
TEST(FeasiblePathSqp, CorrectionsThroughTheIteratesJacobianSaveJacobians) {
  struct Variant {
    int corrections;
    const char* secant;
  };
  const Variant variants[] = {{0, "no"}, {6, "no"}, {6, "yes"}};
  int jacobians[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    auto count = std::make_shared<int>(0);
    Problem problem;
    problem.add_variable_set(VariableSet("x", Eigen::Vector2d(2.0, 2.0)));
    problem.add_constraint_set(std::make_shared<CountedHs7Circle>(count));
    problem.add_cost_term(std::make_shared<Hs7Cost>());
    std::vector<double> violations;
    SolverOptions options = quiet();
    options.solver_specific = {{"max_correction_steps", variants[k].corrections},
                               {"secant_corrections", std::string(variants[k].secant)}};
    options.progress = [&](const gait::opt::IterationProgress& p) { violations.push_back(p.constraint_violation); };
    const SolveResult result = solve_with("fpsqp", problem, options);
    ASSERT_EQ(result.status, SolveStatus::converged) << result.solver_status;
    EXPECT_NEAR(result.objective(), -std::sqrt(3.0), 1e-6);
    for (size_t i = 0; i < violations.size(); ++i) EXPECT_LE(violations[i], options.constraint_tolerance) << "iteration " << i;
    jacobians[k] = *count;
  }
  EXPECT_LT(jacobians[1], jacobians[0]) << "Jacobians with lm alone " << jacobians[0] << ", with corrections " << jacobians[1];
  EXPECT_LT(jacobians[2], jacobians[1]) << "Jacobians with fixed corrections " << jacobians[1] << ", with secant ones " << jacobians[2];
}

// With the reduced Hessian differenced at every iteration the method is a trust-region Newton
// method: on Rosenbrock (free, and with its optimum on the disc boundary) it needs fewer
// iterations than with BFGS alone, and on HS71 and HS7 (curved constraints, so the Lagrangian's
// Hessian differs from the cost's) it reaches the same optima.
TEST(FeasiblePathSqp, DifferencedReducedHessianNeedsFewerIterationsThanBfgs) {
  for (const bool with_disc : {false, true}) {
    int iterations[2] = {0, 0};
    for (const int refresh : {0, 1}) {
      SolverOptions options = quiet();
      options.solver_specific = {{"hessian_refresh", refresh}};
      const SolveResult result = solve_with("fpsqp", rosenbrock(with_disc), options);
      ASSERT_TRUE(result.succeeded()) << result.solver_status;
      EXPECT_LT((result.final_point.variables("x") - Eigen::Vector2d(1, 1)).norm(), 1e-4);
      iterations[refresh] = result.iterations;
    }
    EXPECT_LT(iterations[1], iterations[0]) << (with_disc ? "disc" : "free") << ": BFGS " << iterations[0] << ", differenced " << iterations[1];
  }
  SolverOptions options = quiet();
  options.solver_specific = {{"hessian_refresh", 1}};
  const SolveResult hs71_result = solve_with("fpsqp", hs71(), options);
  ASSERT_EQ(hs71_result.status, SolveStatus::converged) << hs71_result.solver_status;
  EXPECT_NEAR(hs71_result.objective(), hs71_optimum, 1e-6);
  const SolveResult hs7_result = solve_with("fpsqp", hs7(), options);
  ASSERT_EQ(hs7_result.status, SolveStatus::converged) << hs7_result.solver_status;
  EXPECT_NEAR(hs7_result.objective(), -std::sqrt(3.0), 1e-6);
}

TEST(FeasiblePathSqp, InfeasibleStartsAndBadOptionsAreReported) {
  Hs71Options hs;
  hs.sphere_radius_squared = 120.0;  // outside the box: no feasible point
  const SolveResult result = solve_with("fpsqp", hs71(hs));
  EXPECT_EQ(result.status, SolveStatus::infeasible) << result.solver_status;
  EXPECT_NE(result.solver_status.find("cannot be made feasible"), std::string::npos) << result.solver_status;
  SolverOptions options = quiet();
  options.solver_specific = {{"trust_radius", 1.0}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"initial_trust_radius", 10.0}};  // above max_trust_radius
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"max_restoration_iterations", 2.5}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"max_correction_steps", -1}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"hessian_refresh", 1.5}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"hessian_step", 0.0}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"secant_corrections", 1}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"secant_corrections", std::string("true")}};
  EXPECT_THROW(solve_with("fpsqp", hs71(), options), gait::ConfigError);
  options.solver_specific = {{"initial_damping", 1e-3}, {"activity", 1e-7}};  // lm and own options together
  EXPECT_EQ(solve_with("fpsqp", hs71(), options).status, SolveStatus::converged);
}

}  // namespace
