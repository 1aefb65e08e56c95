// The MABEL running closed loop (problems/mabel_running.toml): one step (stance → flight →
// stance) without and with exact sensitivities, the central-difference step Jacobians over the
// whole initial state and parameter set, and the pieces of one right-hand side.
//
// Counters: real_time_factor = simulated time / wall time; steps, rhs = CVODES work per run.
// Run: build/bin/bench_hzd [--benchmark_min_time=2]
#include <benchmark/benchmark.h>

#include <chrono>

#include "gait/hzd/problem.hpp"
#include "gait/sim/simulate.hpp"

namespace {

using namespace gait;

struct Setup {
  hzd::Problem problem;
  int domain = 0;
  Eigen::VectorXd x0;
  int flight = -1, touchdown = -1;

  Setup() : problem(hzd::load_problem(std::string(GAIT_SOURCE_DIR) + "/problems/mabel_running.toml")) {
    const auto start = hzd::initial_state(*problem.closed_loop, problem.gait);
    domain = start.first;
    x0 = start.second;
    flight = problem.closed_loop->domain_index("flight");
    touchdown = problem.closed_loop->guard_index(flight, "touchdown");
  }
  sim::StopCondition step() const { return sim::StopCondition::at_event(flight, touchdown); }
};

const Setup& setup() {
  static const Setup s;
  return s;
}

sim::SimulationOptions options(double rel_tol, bool sensitivities) {
  sim::SimulationOptions o;
  o.rel_tol = rel_tol;
  o.abs_tol = rel_tol * 1e-2;
  o.sensitivities = sensitivities;
  o.record_trajectory = false;
  o.record_events = false;
  return o;
}

void report(benchmark::State& state, const sim::SimulationResult& r, double wall) {
  state.counters["real_time_factor"] = r.final_time / wall;
  state.counters["steps"] = static_cast<double>(r.stats.steps);
  state.counters["rhs"] = static_cast<double>(r.stats.rhs_evals);
}

void BM_MabelStep(benchmark::State& state) {
  const Setup& s = setup();
  const double tol = std::pow(10.0, -static_cast<double>(state.range(0)));
  sim::Simulator simulator(*s.problem.closed_loop, options(tol, false));
  sim::SimulationResult r;
  double wall = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    r = simulator.run(s.domain, 0.0, s.x0, s.problem.gait.parameters, s.step());
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  if (!r.reached_stop()) state.SkipWithError(("step did not complete: " + r.message).c_str());
  report(state, r, wall / static_cast<double>(state.iterations()));
}
BENCHMARK(BM_MabelStep)->Arg(6)->Arg(8)->Unit(benchmark::kMillisecond);

void BM_MabelStepExactSensitivities(benchmark::State& state) {
  const Setup& s = setup();
  sim::Simulator simulator(*s.problem.closed_loop, options(1e-8, true));
  sim::SimulationResult r;
  double wall = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    r = simulator.run(s.domain, 0.0, s.x0, s.problem.gait.parameters, s.step());
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  if (!r.jacobians) state.SkipWithError("no sensitivities");
  report(state, r, wall / static_cast<double>(state.iterations()));
  state.counters["columns"] = static_cast<double>(s.x0.size() + s.problem.gait.parameters.size());
}
BENCHMARK(BM_MabelStepExactSensitivities)->Unit(benchmark::kMillisecond);

void BM_MabelStepCentralDifferences(benchmark::State& state) {
  const Setup& s = setup();
  for (auto _ : state) {
    const auto j = sim::finite_difference_step_jacobians(*s.problem.closed_loop, s.domain, 0.0, s.x0,
                                                         s.problem.gait.parameters, s.step(), options(1e-8, false), 1e-5);
    benchmark::DoNotOptimize(j.dxf_dp.data());
  }
  state.counters["runs"] = 2.0 * static_cast<double>(s.x0.size() + s.problem.gait.parameters.size()) + 1.0;
}
BENCHMARK(BM_MabelStepCentralDifferences)->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_Flow(benchmark::State& state) {
  const Setup& s = setup();
  Eigen::VectorXd xdot;
  for (auto _ : state) {
    s.problem.closed_loop->flow(s.domain, 0.0, s.x0, s.problem.gait.parameters, xdot);
    benchmark::DoNotOptimize(xdot.data());
  }
}
BENCHMARK(BM_Flow)->Unit(benchmark::kMicrosecond);

void BM_Guards(benchmark::State& state) {
  const Setup& s = setup();
  Eigen::VectorXd g;
  for (auto _ : state) {
    s.problem.closed_loop->guards(s.domain, 0.0, s.x0, s.problem.gait.parameters, g);
    benchmark::DoNotOptimize(g.data());
  }
}
BENCHMARK(BM_Guards)->Unit(benchmark::kMicrosecond);

void BM_PlantDynamics(benchmark::State& state) {
  const Setup& s = setup();
  const int n = s.problem.closed_loop->state_layout().num_coordinates;
  const Eigen::VectorXd q = s.x0.head(n), dq = s.x0.segment(n, n);
  hzd::AffineDynamics<double> dyn;
  for (auto _ : state) {
    s.problem.plant->dynamics(0, q, dq, dyn);
    benchmark::DoNotOptimize(dyn.ddq_drift.data());
  }
}
BENCHMARK(BM_PlantDynamics)->Unit(benchmark::kMicrosecond);

void BM_FlowJacobians(benchmark::State& state) {
  const Setup& s = setup();
  Eigen::MatrixXd dfdx, dfdp;
  for (auto _ : state) {
    s.problem.closed_loop->flow_jacobians(s.domain, 0.0, s.x0, s.problem.gait.parameters, dfdx, dfdp);
    benchmark::DoNotOptimize(dfdx.data());
  }
}
BENCHMARK(BM_FlowJacobians)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
