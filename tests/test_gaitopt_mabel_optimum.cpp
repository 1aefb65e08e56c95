// MABEL running at its two shipped optima (how they were found: data/gaits/README.md; the solves
// take tens of minutes and are recorded in docs/optimisation.md, "Status" of sessions 9 and 10):
// - mabel_running_1.34.h5, a local optimum reached from an earlier gait (cost 13.92), and
// - mabel_running_1.34_cold_start.h5, where the shipped cold start converges (cost 10.37).
// Each passes issue #5's acceptance checks by simulation; NLopt's SLSQP started there neither finds
// a feasible gait 1 % cheaper nor ends more than 1 % away, and fpsqp finds nothing worth 0.3 %
// (the solvers' agreement at an optimum).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "gait/gaitopt/design.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/solvers/factory.hpp"
#include "paths.hpp"

namespace {

using namespace gait;

struct AtTheOptimum {
  gaitopt::OptimisationProblem problem;
  gaitopt::GaitPoint gait;
};

constexpr const char* kLocalOptimum = "data/gaits/mabel_running_1.34.h5";
constexpr const char* kColdStartOptimum = "data/gaits/mabel_running_1.34_cold_start.h5";

AtTheOptimum load(const std::string& gait_file) {
  AtTheOptimum a{gaitopt::load_optimisation_problem(
                     test::shipped_problem_copy("mabel_running.toml", "gaitopt_mabel_optimum")),
                 {}};
  a.problem.description.simulation.threads = 0;  // one per core: the three phases side by side
  a.gait = gaitopt::gait_from_table(io::read_gait_table(test::source_path(gait_file)),
                                    *a.problem.closed_loop);
  return a;
}

gaitopt::OptimiseResult solve(const AtTheOptimum& a, const std::string& solver, int max_iterations) {
  const gaitopt::GaitNlp nlp(a.problem.closed_loop, a.problem.description, a.problem.description.speed, a.gait);
  const std::unique_ptr<opt::Solver> s = solvers::make_solver(solver);
  gaitopt::OptimiseOptions options;
  options.solver = solver;
  options.max_iterations = max_iterations;
  options.max_time = 300.0;
  return gaitopt::optimise(nlp, *s, options, gaitopt::default_criteria(a.problem.description));
}

class MabelRunningOptimum : public ::testing::TestWithParam<std::string> {};

TEST_P(MabelRunningOptimum, PassesEveryAcceptanceCheck) {
  const AtTheOptimum a = load(GetParam());
  // No iteration: the start judged as it is (periodic refinement and simulation of one step).
  const gaitopt::OptimiseResult r = solve(a, "lm", 0);
  ASSERT_TRUE(r.acceptance.metrics.simulated) << r.acceptance.metrics.failure;
  for (const auto& check : r.acceptance.checks) EXPECT_TRUE(check.passed) << check.name << ": " << check.detail;
  const gaitopt::GaitMetrics& m = r.acceptance.metrics;
  const double speed = a.problem.description.speed;
  EXPECT_LE(m.periodicity_error, 1e-6);
  EXPECT_NEAR(m.speed, speed, 0.01 * speed);
  EXPECT_GT(m.min_normal_force, 0.0);
  EXPECT_GT(m.min_toe_clearance, 0.0);
}

TEST_P(MabelRunningOptimum, SlsqpStartedThereStaysWithinOnePercent) {
  const AtTheOptimum a = load(GetParam());
  const gaitopt::OptimiseResult start = solve(a, "lm", 0);
  const gaitopt::OptimiseResult s = solve(a, "nlopt-slsqp", 100);
  ASSERT_FALSE(s.solve.final_point.empty());
  if (s.solve.final_point.max_violation() <= a.problem.description.solver.constraint_tolerance) {
    EXPECT_GT(s.best_cost, 0.99 * start.best_cost) << "SLSQP found a feasible gait 1 % cheaper than the optimum";
  }
  EXPECT_NEAR(s.best_cost, start.best_cost, 0.01 * start.best_cost);
  // Where SLSQP's own optimality test stopped it: the same cost within 1 %, nearly feasible
  // (measured from the 13.92 gait: 0.01 % below, violation 1e-5 after 17 evaluations; from the
  // 10.37 gait: 0.1 % below, violation 3.1e-6 after 14).
  EXPECT_GE(s.solve.iterations, 2) << "SLSQP did not move";
  const double reference = start.solve.final_point.objective();
  EXPECT_NEAR(s.solve.final_point.objective(), reference, 0.01 * std::abs(reference));
  EXPECT_LE(s.solve.final_point.max_violation(), 100 * a.problem.description.solver.constraint_tolerance);
}

// Far from an optimum, fpsqp's first iterations lower MABEL's cost by about 0.1 % each (from the
// 14.34 gait of session 7: 0.77 % in 8 iterations); at the optimum they find nothing worth 0.3 %.
TEST_P(MabelRunningOptimum, FpsqpStartedThereFindsNoLowerCost) {
  const AtTheOptimum a = load(GetParam());
  const gaitopt::OptimiseResult start = solve(a, "lm", 0);
  const gaitopt::OptimiseResult f = solve(a, "fpsqp", 8);
  ASSERT_FALSE(f.solve.best_point.empty()) << f.solve.solver_status;
  EXPECT_GT(f.best_cost, 0.997 * start.best_cost) << "fpsqp lowered the cost by more than 0.3 %";
  EXPECT_LE(f.best_cost, start.best_cost * (1 + 1e-6));
}

INSTANTIATE_TEST_SUITE_P(ShippedGaits, MabelRunningOptimum,
                         ::testing::Values(kLocalOptimum, kColdStartOptimum),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param == kColdStartOptimum ? std::string("ColdStartOptimum")
                                                                  : std::string("LocalOptimum");
                         });

// The cold start's path leads to a cheaper basin than the earlier gait's.
TEST(MabelRunningColdStart, ReachesACheaperOptimumThanTheWarmStartedOne) {
  const double local = solve(load(kLocalOptimum), "lm", 0).best_cost;
  const double cold = solve(load(kColdStartOptimum), "lm", 0).best_cost;
  EXPECT_LT(cold, 0.8 * local);
}

}  // namespace
