// The MABEL running closed loop (problems/mabel_running.toml): one step (stance → flight →
// stance, three events) without and with exact sensitivities (and one RABBIT walking step), the central-difference step
// Jacobians over the whole initial state and parameter set in the same run, the simulation speed
// as a multiple of real time, and the pieces of one right-hand side.
//
// Counters: real_time_factor = simulated time / CPU time of one run; steps, rhs = CVODES work per
// run; columns = sensitivity columns (n + np). After the benchmarks a table prints the CPU-time
// ratio central differences / exact sensitivities measured in this run (target ≥ 5), the
// agreement of the two Jacobians, and the cost of central differences at rel_tol 1e-12 (still less
// accurate than exact sensitivities at 1e-8).
//
// Run: build/bin/bench_hzd [--benchmark_min_time=2]
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <string>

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
  const Eigen::VectorXd& p() const { return problem.gait.parameters; }
};

const Setup& setup() {
  static const Setup s;
  return s;
}

sim::SimulationOptions options(double rel_tol, bool sensitivities,
                               sim::SimulationOptions::Method method = sim::SimulationOptions::Method::cvodes_bdf) {
  sim::SimulationOptions o;
  o.rel_tol = rel_tol;
  o.abs_tol = rel_tol * 1e-2;
  o.sensitivities = sensitivities;
  o.method = method;
  o.record_trajectory = false;
  o.record_events = false;
  return o;
}

double cpu_seconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

/// CPU seconds per call, measured by the benchmarks and compared at the end.
std::map<std::string, double>& cpu_per_call() {
  static std::map<std::string, double> m;
  return m;
}

void report(benchmark::State& state, const sim::SimulationResult& r, double cpu_per_run, const std::string& key) {
  state.counters["real_time_factor"] = r.final_time / cpu_per_run;
  state.counters["steps"] = static_cast<double>(r.stats.steps);
  state.counters["rhs"] = static_cast<double>(r.stats.rhs_evals);
  cpu_per_call()[key] = cpu_per_run;
}

/// One step at rel_tol 10^-range(0); range(1) = 1 for Adams instead of BDF.
void BM_MabelStep(benchmark::State& state) {
  const Setup& s = setup();
  const double tol = std::pow(10.0, -static_cast<double>(state.range(0)));
  const auto method = state.range(1) ? sim::SimulationOptions::Method::cvodes_adams : sim::SimulationOptions::Method::cvodes_bdf;
  sim::Simulator simulator(*s.problem.closed_loop, options(tol, false, method));
  sim::SimulationResult r;
  const double c0 = cpu_seconds();
  for (auto _ : state) r = simulator.run(s.domain, 0.0, s.x0, s.p(), s.step());
  const double cpu = (cpu_seconds() - c0) / static_cast<double>(state.iterations());
  if (!r.reached_stop()) state.SkipWithError(("step did not complete: " + r.message).c_str());
  report(state, r, cpu, "plain " + std::to_string(state.range(0)) + (state.range(1) ? " adams" : ""));
}
BENCHMARK(BM_MabelStep)->Args({6, 0})->Args({8, 0})->Args({6, 1})->Args({8, 1})->Unit(benchmark::kMillisecond);

// RABBIT walking (problems/rabbit_walking.toml): one step, single support until heel strike. It
// has no compliant mode, so its step count shows what the closed loop's evaluation cost alone
// allows (docs/simulation.md, "Real time").
struct RabbitSetup {
  hzd::Problem problem;
  int domain = 0;
  Eigen::VectorXd x0;
  int heel_strike = -1;

  RabbitSetup() : problem(hzd::load_problem(std::string(GAIT_SOURCE_DIR) + "/problems/rabbit_walking.toml")) {
    const auto start = hzd::initial_state(*problem.closed_loop, problem.gait);
    domain = start.first;
    x0 = start.second;
    heel_strike = problem.closed_loop->guard_index(domain, "heel_strike");
  }
};

/// One RABBIT step at rel_tol 10^-range(0); range(1) = 1 for Adams instead of BDF.
void BM_RabbitStep(benchmark::State& state) {
  static const RabbitSetup s;
  const double tol = std::pow(10.0, -static_cast<double>(state.range(0)));
  const auto method = state.range(1) ? sim::SimulationOptions::Method::cvodes_adams : sim::SimulationOptions::Method::cvodes_bdf;
  sim::Simulator simulator(*s.problem.closed_loop, options(tol, false, method));
  sim::SimulationResult r;
  const double c0 = cpu_seconds();
  for (auto _ : state)
    r = simulator.run(s.domain, 0.0, s.x0, s.problem.gait.parameters, sim::StopCondition::at_event(s.domain, s.heel_strike));
  const double cpu = (cpu_seconds() - c0) / static_cast<double>(state.iterations());
  if (!r.reached_stop()) state.SkipWithError(("step did not complete: " + r.message).c_str());
  report(state, r, cpu, "rabbit " + std::to_string(state.range(0)) + (state.range(1) ? " adams" : ""));
}
BENCHMARK(BM_RabbitStep)->Args({6, 0})->Args({6, 1})->Args({4, 1})->Unit(benchmark::kMillisecond);

void BM_MabelStepExactSensitivities(benchmark::State& state) {
  const Setup& s = setup();
  sim::Simulator simulator(*s.problem.closed_loop, options(1e-8, true));
  sim::SimulationResult r;
  const double c0 = cpu_seconds();
  for (auto _ : state) r = simulator.run(s.domain, 0.0, s.x0, s.p(), s.step());
  const double cpu = (cpu_seconds() - c0) / static_cast<double>(state.iterations());
  if (!r.jacobians) state.SkipWithError("no sensitivities");
  report(state, r, cpu, "exact");
  state.counters["columns"] = static_cast<double>(s.x0.size() + s.p().size());
}
BENCHMARK(BM_MabelStepExactSensitivities)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_MabelStepCentralDifferences(benchmark::State& state) {
  const Setup& s = setup();
  const double c0 = cpu_seconds();
  for (auto _ : state) {
    const auto j = sim::finite_difference_step_jacobians(*s.problem.closed_loop, s.domain, 0.0, s.x0, s.p(), s.step(),
                                                         options(1e-8, false), 1e-5);
    benchmark::DoNotOptimize(j.dxf_dp.data());
  }
  cpu_per_call()["central differences"] = (cpu_seconds() - c0) / static_cast<double>(state.iterations());
  state.counters["runs"] = 2.0 * static_cast<double>(s.x0.size() + s.p().size()) + 1.0;
}
BENCHMARK(BM_MabelStepCentralDifferences)->Unit(benchmark::kMillisecond)->Iterations(1);

/// The central differences of one run at rel_tol 1e-12, for the accuracy comparison at the end.
sim::StepJacobians& tight_differences() {
  static sim::StepJacobians j;
  return j;
}

/// Central differences with the integration tightened to rel_tol 1e-12: what it costs to bring
/// them nearer the accuracy that exact sensitivities have at 1e-8 (compared at the end).
void BM_MabelStepCentralDifferencesTight(benchmark::State& state) {
  const Setup& s = setup();
  const double c0 = cpu_seconds();
  for (auto _ : state)
    tight_differences() = sim::finite_difference_step_jacobians(*s.problem.closed_loop, s.domain, 0.0, s.x0, s.p(),
                                                                s.step(), options(1e-12, false), 1e-5);
  cpu_per_call()["central differences 1e-12"] = (cpu_seconds() - c0) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_MabelStepCentralDifferencesTight)->Unit(benchmark::kMillisecond)->Iterations(1);

void BM_Flow(benchmark::State& state) {
  const Setup& s = setup();
  Eigen::VectorXd xdot;
  for (auto _ : state) {
    s.problem.closed_loop->flow(s.domain, 0.0, s.x0, s.p(), xdot);
    benchmark::DoNotOptimize(xdot.data());
  }
}
BENCHMARK(BM_Flow)->Unit(benchmark::kMicrosecond);

void BM_Guards(benchmark::State& state) {
  const Setup& s = setup();
  Eigen::VectorXd g;
  for (auto _ : state) {
    s.problem.closed_loop->guards(s.domain, 0.0, s.x0, s.p(), g);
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

/// The robot's constrained dynamics differentiated in (q, q̇): the first layer of flow_jacobians.
void BM_PlantDynamicsDerivatives(benchmark::State& state) {
  const Setup& s = setup();
  const int n = s.problem.closed_loop->state_layout().num_coordinates;
  hzd::Vector<hzd::ADPlantScalar> q(n), dq(n);
  for (int k = 0; k < n; ++k) {
    q[k] = hzd::ADPlantScalar(s.x0[k], 2 * n, k);
    dq[k] = hzd::ADPlantScalar(s.x0[n + k], 2 * n, n + k);
  }
  hzd::AffineDynamics<hzd::ADPlantScalar> dyn;
  for (auto _ : state) {
    s.problem.plant->dynamics(0, q, dq, dyn);
    benchmark::DoNotOptimize(dyn.ddq_drift.data());
  }
}
BENCHMARK(BM_PlantDynamicsDerivatives)->Unit(benchmark::kMicrosecond);

void BM_FlowJacobians(benchmark::State& state) {
  const Setup& s = setup();
  Eigen::MatrixXd dfdx, dfdp;
  for (auto _ : state) {
    s.problem.closed_loop->flow_jacobians(s.domain, 0.0, s.x0, s.p(), dfdx, dfdp);
    benchmark::DoNotOptimize(dfdx.data());
  }
}
BENCHMARK(BM_FlowJacobians)->Unit(benchmark::kMicrosecond);

/// Max relative difference of A from the reference R on the entries above 1e-4 of their row's
/// largest (rows floored at 1e-4: all-tiny rows are integration noise).
double worst_relative_difference(const sim::StepJacobians& a, const sim::StepJacobians& r) {
  Eigen::MatrixXd A(a.dxf_dx0.rows(), a.dxf_dx0.cols() + a.dxf_dp.cols()), R(A.rows(), A.cols());
  A << a.dxf_dx0, a.dxf_dp;
  R << r.dxf_dx0, r.dxf_dp;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < A.rows(); ++i) {
    const double scale = std::max(R.row(i).cwiseAbs().maxCoeff(), 1e-4);
    for (Eigen::Index j = 0; j < A.cols(); ++j)
      if (std::abs(R(i, j)) > 1e-4 * scale) worst = std::max(worst, std::abs(A(i, j) - R(i, j)) / std::abs(R(i, j)));
  }
  return worst;
}

/// The cost ratio measured above, and how accurate both Jacobians at rel_tol 1e-8 are against
/// exact sensitivities at rel_tol 1e-11.
void print_summary() {
  const auto& m = cpu_per_call();
  const auto exact = m.find("exact"), fd = m.find("central differences");
  if (exact == m.end() || fd == m.end()) return;
  const Setup& s = setup();
  auto jacobians = [&](double tol, sim::JacobianMethod method) {
    return sim::step_jacobians(*s.problem.closed_loop, s.domain, 0.0, s.x0, s.p(), s.step(),
                               options(tol, method == sim::JacobianMethod::exact_sensitivities), method, 1e-5);
  };
  const auto reference = jacobians(1e-11, sim::JacobianMethod::exact_sensitivities);
  const auto a = jacobians(1e-8, sim::JacobianMethod::exact_sensitivities);
  const auto b = jacobians(1e-8, sim::JacobianMethod::central_differences);
  std::printf("\nMABEL step, rel_tol 1e-8, %ld sensitivity columns (CPU time per call)\n",
              static_cast<long>(s.x0.size() + s.p().size()));
  for (const auto& [name, seconds] : m) std::printf("  %-22s %10.1f ms\n", name.c_str(), 1e3 * seconds);
  std::printf("  central differences / exact sensitivities = %.2f (target >= 5)\n", fd->second / exact->second);
  std::printf("  against exact sensitivities at rel_tol 1e-11, max relative difference on entries > 1e-4 of their row:\n");
  std::printf("    exact sensitivities       %.2e\n", worst_relative_difference(a, reference));
  std::printf("    central differences h=1e-5 %.2e\n", worst_relative_difference(b, reference));
  const auto tight = m.find("central differences 1e-12");
  if (tight != m.end()) {
    std::printf("    central differences h=1e-5 at rel_tol 1e-12: %.2e\n",
                worst_relative_difference(tight_differences(), reference));
    std::printf("  central differences at rel_tol 1e-12 / exact sensitivities at 1e-8 = %.1f\n",
                tight->second / exact->second);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_summary();
  return 0;
}
