// RABBIT walking designed from its problem file's cold start, as `gait optimize` runs it, in both
// formulations.
//  - Multiple shooting: the design converges (Ipopt, or SLSQP finishing from Ipopt's best point
//    when Ipopt hovers: which one depends on roundoff), the gait passes the acceptance checks by
//    simulation, Ipopt's best point is within 1 % of the optimum, and SLSQP started at the optimum
//    finds no lower cost (issue #5's acceptance on RABBIT; the cold-start SLSQP solve that reaches
//    the same cost takes minutes and is measured in bench/bench_gaitopt instead).
//  - Zero dynamics (the file's formulation): SLSQP converges in about a second, the closed loop's
//    simulation of the gait passes every check at the cost the quadrature computed, SLSQP on the
//    multiple-shooting NLP started there finds no cheaper gait, and Ipopt (differenced Hessian)
//    reaches the same optimum from the same cold start.
#include <gtest/gtest.h>

#include <string>

#include "gait/gaitopt/design.hpp"
#include "gait/gaitopt/description.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/solvers/factory.hpp"
#include "paths.hpp"

namespace {

using namespace gait;


const gaitopt::SolverFactory factory = [](const std::string& name) { return solvers::make_solver(name); };

// SLSQP on the multiple-shooting NLP started at `gait`: a cheaper feasible point there would mean
// that the solve which produced `gait` stopped short of the optimum.
gaitopt::OptimiseResult slsqp_from(const gaitopt::OptimisationProblem& problem, const gaitopt::GaitPoint& gait) {
  const gaitopt::GaitNlp warm(problem.closed_loop, problem.description, problem.description.speed, gait);
  const std::unique_ptr<opt::Solver> slsqp = solvers::make_solver("nlopt-slsqp");
  gaitopt::OptimiseOptions options;
  options.solver = "nlopt-slsqp";
  options.max_time = 300.0;
  return gaitopt::optimise(warm, *slsqp, options, gaitopt::default_criteria(problem.description));
}

TEST(RabbitWalkingDesign, ColdStartConvergesToAGaitThatPassesEveryCheck) {
  gaitopt::OptimisationProblem problem = gaitopt::load_optimisation_problem(
      test::shipped_problem_copy("rabbit_walking.toml", "gaitopt_rabbit_design"));
  problem.description.formulation = gaitopt::Formulation::multiple_shooting;
  const double speed = problem.description.speed;
  gaitopt::DesignOptions options;
  options.solve.max_time = 900.0;  // measured: 34 s on the 2-core machine (Ipopt 100 iterations, SLSQP ~80 evaluations)
  const gaitopt::DesignResult design =
      gaitopt::design_gait(problem, speed, gaitopt::initial_gait(problem, speed), options, factory);
  const gaitopt::OptimiseResult& r = design.result;
  ASSERT_TRUE(r.solve.succeeded()) << opt::to_string(r.solve.status) << " " << r.solve.solver_status;
  for (const auto& check : r.acceptance.checks) EXPECT_TRUE(check.passed) << check.name << ": " << check.detail;
  const gaitopt::GaitMetrics& m = r.acceptance.metrics;
  EXPECT_LE(m.periodicity_error, 1e-6);
  EXPECT_NEAR(m.speed, speed, 0.01 * speed);
  EXPECT_GT(m.min_normal_force, 0.0);
  EXPECT_GT(m.min_toe_clearance, 0.0);

  // Ipopt and SLSQP reach the same optimum: when SLSQP finished the design, Ipopt's own best
  // feasible point must already be within 1 % of it.
  if (design.main_solve && !design.main_solve->best_point.empty()) {
    const double ipopt_cost = design.main_solve->best_point.objective() / design.nlp->cost_weight();
    EXPECT_NEAR(ipopt_cost, r.best_cost, 0.01 * r.best_cost) << "Ipopt's best point and the finished optimum differ";
  }

  // SLSQP from Ipopt's optimum: a lower feasible cost would mean Ipopt stopped short.
  const gaitopt::OptimiseResult s = slsqp_from(problem, r.best);
  ASSERT_FALSE(s.solve.final_point.empty());
  if (s.solve.final_point.max_violation() <= problem.description.solver.constraint_tolerance) {
    EXPECT_GT(s.best_cost, 0.99 * r.best_cost) << "SLSQP found a feasible gait 1 % cheaper than Ipopt's optimum";
  }
  EXPECT_NEAR(s.best_cost, r.best_cost, 0.01 * r.best_cost);
}

TEST(RabbitWalkingDesign, ZeroDynamicsColdStartReachesTheOptimumOfTheMultipleShootingNlp) {
  const gaitopt::OptimisationProblem problem = gaitopt::load_optimisation_problem(
      test::shipped_problem_copy("rabbit_walking.toml", "gaitopt_rabbit_design_zero_dynamics"));
  ASSERT_EQ(problem.description.formulation, gaitopt::Formulation::zero_dynamics);
  const double speed = problem.description.speed;
  const gaitopt::GaitPoint start = gaitopt::initial_gait(problem, speed);
  gaitopt::DesignOptions options;
  options.solve.max_time = 120.0;  // measured: 0.7 s
  const gaitopt::DesignResult design = gaitopt::design_gait(problem, speed, start, options, factory);
  const gaitopt::OptimiseResult& r = design.result;
  ASSERT_TRUE(r.solve.succeeded()) << opt::to_string(r.solve.status) << " " << r.solve.solver_status;
  EXPECT_EQ(r.solve.solver, "nlopt-slsqp");
  for (const auto& check : r.acceptance.checks) EXPECT_TRUE(check.passed) << check.name << ": " << check.detail;
  const gaitopt::GaitMetrics& m = r.acceptance.metrics;
  EXPECT_LE(m.periodicity_error, 1e-6);
  EXPECT_NEAR(m.speed, speed, 0.01 * speed);
  // The simulated step costs what the quadrature said it would.
  EXPECT_NEAR(m.cost, r.best_cost, 1e-5 * r.best_cost);

  // An optimum of the multiple-shooting NLP too: SLSQP there finds no cheaper feasible gait.
  const gaitopt::OptimiseResult s = slsqp_from(problem, r.best);
  ASSERT_FALSE(s.solve.best_point.empty());
  EXPECT_LE(s.solve.best_point.max_violation(), problem.description.solver.constraint_tolerance);
  EXPECT_NEAR(s.best_cost, r.best_cost, 1e-3 * r.best_cost);

  // Ipopt from the same cold start reaches the same optimum, with the file's zero-dynamics options
  // for it: the Hessian of the Lagrangian by differences of the exact Jacobians.
  gaitopt::DesignOptions ipopt_options = options;
  ipopt_options.solve.solver = "ipopt";
  const gaitopt::DesignResult ipopt = gaitopt::design_gait(problem, speed, start, ipopt_options, factory);
  ASSERT_TRUE(ipopt.result.solve.succeeded()) << ipopt.result.solve.solver_status;
  EXPECT_EQ(ipopt.result.solve.solver, "ipopt");
  EXPECT_NEAR(ipopt.result.best_cost, r.best_cost, 1e-4 * r.best_cost);
}

}  // namespace
