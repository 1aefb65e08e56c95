// Gait design by optimisation: cold-start solve time of MABEL running and RABBIT walking with exact
// derivatives (simulation sensitivities) and with forward finite differences, same solver, same
// start, in one run; plus the cost of one NLP evaluation (values only, and values + Jacobian).
// RABBIT runs in both formulations: multiple shooting (BM_RabbitWalking_*) and the zero dynamics
// (BM_RabbitWalkingZeroDynamics_*, exact against forward and central differences). MABEL's whole
// design takes an hour, so BM_MabelRunning_TenIpoptIterations_* compare exact and forward-difference
// derivatives end to end on its first ten Ipopt iterations from the cold start.
//
//   cmake --build build --target bench_gaitopt -j2 && build/bin/bench_gaitopt
//
// Counters: iterations, model points (distinct NLP points simulated, finite-difference steps
// included), seconds per point, final cost, largest violation, converged (1/0). The evaluation
// benchmarks alone (seconds): --benchmark_filter=Evaluation. The argument is the number of threads
// simulating the phases of a step (/1 against /2 is the parallel speed-up). Results: docs/optimisation.md.
#include <benchmark/benchmark.h>

#include <fstream>
#include <sstream>
#include <string>

#include "gait/gaitopt/design.hpp"
#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/gaitopt/zero_dynamics_nlp.hpp"
#include "gait/opt/evaluator.hpp"
#include "gait/solvers/factory.hpp"
#include "paths.hpp"

namespace {

using namespace gait;

struct Setup {
  gaitopt::OptimisationProblem problem;
  gaitopt::GaitPoint start;
  std::unique_ptr<gaitopt::GaitNlp> nlp;
};

// threads: phases simulated concurrently (SimulationSettings::threads; RABBIT's step is one phase).
Setup make(const std::string& problem_file, bool seeded_sensitivities = true, int threads = 1,
           gaitopt::Formulation formulation = gaitopt::Formulation::multiple_shooting) {
  Setup s{gaitopt::load_optimisation_problem(test::source_path("problems/" + problem_file)), {}, nullptr};
  s.problem.description.formulation = formulation;
  s.problem.description.simulation.seeded_sensitivities = seeded_sensitivities;
  s.problem.description.simulation.threads = threads;
  s.start = gaitopt::initial_gait(s.problem, s.problem.description.speed);
  s.nlp = std::make_unique<gaitopt::GaitNlp>(s.problem.closed_loop, s.problem.description, s.problem.description.speed,
                                             s.start);
  return s;
}

// The whole design as `gait optimize` runs it (feasibility stages, main solve, polish, finishing
// solve: gaitopt::design_gait), timed end to end; the counters are the last solve's.
void solve(benchmark::State& state, const char* problem_file, opt::DerivativeMode mode,
           gaitopt::Formulation formulation = gaitopt::Formulation::multiple_shooting) {
  const Setup s = make(problem_file, true, static_cast<int>(state.range(0)), formulation);
  gaitopt::DesignOptions options;
  options.solve.derivatives = mode;
  // A cap, so that a design that does not converge ends; the label says how it ended.
  options.solve.max_time = 900.0;
  const gaitopt::SolverFactory factory = [](const std::string& name) { return solvers::make_solver(name); };
  gaitopt::DesignResult design;
  for (auto _ : state) {
    design = gaitopt::design_gait(s.problem, s.problem.description.speed, s.start, options, factory);
    benchmark::DoNotOptimize(design.result.solve.status);
  }
  const opt::SolveResult& last = design.result.solve;
  const opt::Solution& best = !last.best_point.empty() ? last.best_point : last.final_point;
  state.counters["iterations"] = last.iterations;
  state.counters["points"] = last.evaluations.points;
  state.counters["s_per_point"] = last.evaluations.points > 0 ? last.wall_time / last.evaluations.points : 0.0;
  state.counters["jacobians"] = last.evaluations.jacobian;
  state.counters["cost"] = design.result.best_cost;
  state.counters["violation"] = best.empty() ? -1.0 : best.max_violation();
  state.counters["converged"] = last.succeeded() ? 1.0 : 0.0;
  state.counters["accepted"] = last.succeeded() && design.result.acceptance.passed ? 1.0 : 0.0;
  state.SetLabel(std::string(opt::to_string(last.status)) + " (" + last.solver_status + ")");
}

// One evaluation of an NLP (values, or values and Jacobian) at a fresh point each time, so that no
// cache helps.
void evaluate_repeatedly(benchmark::State& state, const opt::Problem& P, bool jacobian) {
  Eigen::VectorXd w = P.initial_point();
  int k = 0;
  for (auto _ : state) {
    w[0] += (k++ % 2 == 0 ? 1e-9 : -1e-9);
    opt::Evaluator e(P);
    benchmark::DoNotOptimize(e.constraints(w));
    if (jacobian) benchmark::DoNotOptimize(e.jacobian_values(w));
  }
}

// seeded: sensitivities along the decision variables each phase depends on (the default), else
// along all of its start state and parameters (n + np columns), chained with dz/dw afterwards.
void evaluation(benchmark::State& state, const char* problem_file, bool jacobian, bool seeded = true) {
  const Setup s = make(problem_file, seeded, static_cast<int>(state.range(0)));
  evaluate_repeatedly(state, s.nlp->problem(), jacobian);
}

// One evaluation of the zero-dynamics NLP (RABBIT walking at its cold start).
void zero_dynamics_evaluation(benchmark::State& state, bool jacobian) {
  const Setup s = make("rabbit_walking.toml");
  const gaitopt::ZeroDynamicsNlp zd(s.problem.closed_loop, s.problem.description, s.problem.description.speed, s.start,
                                    s.problem.description.zero_dynamics.intervals);
  evaluate_repeatedly(state, zd.problem(), jacobian);
}

constexpr auto kZeroDynamics = gaitopt::Formulation::zero_dynamics;
void BM_RabbitWalkingZeroDynamics_Exact(benchmark::State& state) {
  solve(state, "rabbit_walking.toml", opt::DerivativeMode::exact, kZeroDynamics);
}
void BM_RabbitWalkingZeroDynamics_ForwardDifference(benchmark::State& state) {
  solve(state, "rabbit_walking.toml", opt::DerivativeMode::forward_difference, kZeroDynamics);
}
void BM_RabbitWalkingZeroDynamics_CentralDifference(benchmark::State& state) {
  solve(state, "rabbit_walking.toml", opt::DerivativeMode::central_difference, kZeroDynamics);
}
void BM_RabbitZeroDynamicsEvaluation_Values(benchmark::State& state) { zero_dynamics_evaluation(state, false); }
void BM_RabbitZeroDynamicsEvaluation_Jacobian(benchmark::State& state) { zero_dynamics_evaluation(state, true); }
BENCHMARK(BM_RabbitZeroDynamicsEvaluation_Values)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RabbitZeroDynamicsEvaluation_Jacobian)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RabbitWalkingZeroDynamics_Exact)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_RabbitWalkingZeroDynamics_ForwardDifference)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_RabbitWalkingZeroDynamics_CentralDifference)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(5);

void BM_MabelRunning_Exact(benchmark::State& state) { solve(state, "mabel_running.toml", opt::DerivativeMode::exact); }
void BM_MabelRunning_FiniteDifference(benchmark::State& state) {
  solve(state, "mabel_running.toml", opt::DerivativeMode::forward_difference);
}
void BM_RabbitWalking_Exact(benchmark::State& state) { solve(state, "rabbit_walking.toml", opt::DerivativeMode::exact); }
void BM_RabbitWalking_FiniteDifference(benchmark::State& state) {
  solve(state, "rabbit_walking.toml", opt::DerivativeMode::forward_difference);
}
// The first ten Ipopt iterations on MABEL's multiple-shooting NLP from the cold start, exact against
// forward differences: the whole design takes an hour with exact derivatives, so the end-to-end
// ratio is measured on a solve truncated at the same iteration count (same solver, start, path).
void mabel_ten_ipopt_iterations(benchmark::State& state, opt::DerivativeMode mode) {
  const Setup s = make("mabel_running.toml", true, static_cast<int>(state.range(0)));
  gaitopt::OptimiseOptions options;
  options.solver = "ipopt";
  options.max_iterations = 10;
  options.derivatives = mode;
  options.refine_periodic_start = false;
  const auto solver = solvers::make_solver("ipopt");
  gaitopt::OptimiseResult result;
  for (auto _ : state) {
    result = gaitopt::optimise(*s.nlp, *solver, options, gaitopt::default_criteria(s.problem.description));
    benchmark::DoNotOptimize(result.solve.status);
  }
  const opt::SolveResult& last = result.solve;
  state.counters["iterations"] = last.iterations;
  state.counters["points"] = last.evaluations.points;
  state.counters["jacobians"] = last.evaluations.jacobian;
  state.counters["s_per_iteration"] = last.iterations > 0 ? last.wall_time / last.iterations : 0.0;
  state.counters["cost"] = result.best_cost;
  state.SetLabel(std::string(opt::to_string(last.status)) + " (" + last.solver_status + ")");
}
void BM_MabelRunning_TenIpoptIterations_Exact(benchmark::State& state) {
  mabel_ten_ipopt_iterations(state, opt::DerivativeMode::exact);
}
void BM_MabelRunning_TenIpoptIterations_ForwardDifference(benchmark::State& state) {
  mabel_ten_ipopt_iterations(state, opt::DerivativeMode::forward_difference);
}
void BM_MabelEvaluation_Values(benchmark::State& state) { evaluation(state, "mabel_running.toml", false); }
void BM_MabelEvaluation_Jacobian(benchmark::State& state) { evaluation(state, "mabel_running.toml", true); }
void BM_RabbitEvaluation_Values(benchmark::State& state) { evaluation(state, "rabbit_walking.toml", false); }
void BM_RabbitEvaluation_Jacobian(benchmark::State& state) { evaluation(state, "rabbit_walking.toml", true); }
void BM_MabelEvaluation_JacobianAllColumns(benchmark::State& state) {
  evaluation(state, "mabel_running.toml", true, false);
}
void BM_RabbitEvaluation_JacobianAllColumns(benchmark::State& state) {
  evaluation(state, "rabbit_walking.toml", true, false);
}

BENCHMARK(BM_RabbitEvaluation_Values)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RabbitEvaluation_Jacobian)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RabbitEvaluation_JacobianAllColumns)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MabelEvaluation_Values)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MabelEvaluation_Jacobian)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MabelEvaluation_JacobianAllColumns)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RabbitWalking_Exact)->Arg(1)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_RabbitWalking_FiniteDifference)->Arg(1)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MabelRunning_TenIpoptIterations_Exact)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MabelRunning_TenIpoptIterations_ForwardDifference)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MabelRunning_Exact)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_MabelRunning_FiniteDifference)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
