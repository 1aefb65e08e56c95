// One step of a moderately sized analytic hybrid system (n = 18 states, np = 30 parameters, two
// events per step) simulated without sensitivities, with exact CVODES forward sensitivities, and
// with central-difference step Jacobians (2 (n + np) = 96 extra runs). Prints the FD / exact time
// ratio and the agreement of the two Jacobians at the end.
//
//   bench_sim [--benchmark_min_time=2]
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "gait/numerics/finite_difference.hpp"
#include "gait/sim/simulate.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::RowVectorXd;
using Eigen::VectorXd;
using gait::sim::HybridSystem;
using gait::sim::SimulationOptions;
using gait::sim::StopCondition;
using gait::sim::Transition;

// Nine damped oscillators in a ring, each driven by sin of its neighbour's position:
//   x_{2i}'   = x_{2i+1}
//   x_{2i+1}' = -w_i^2 x_{2i} - c_i x_{2i+1} + k_i sin(x_{2(i-1) mod 18}) + [domain 1] a   (i = 0..8)
// p = (w_0..8, c_0..8, k_0..8, d, rho, a). Domain 0 ends when x_0 falls through d, domain 1 when it
// rises through -d; both resets kick the first oscillator, x_1+ = rho x_1-.
class OscillatorRing : public HybridSystem {
 public:
  static constexpr int oscillators = 9;
  static constexpr int w = 0, c = 9, k = 18, d = 27, rho = 28, a = 29;

  int state_dim() const override { return 2 * oscillators; }
  int param_dim() const override { return 30; }
  int num_domains() const override { return 2; }

  static int neighbour(int i) { return 2 * ((i + oscillators - 1) % oscillators); }

  void flow(int domain, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    for (int i = 0; i < oscillators; ++i) {
      xdot[2 * i] = x[2 * i + 1];
      xdot[2 * i + 1] = -p[w + i] * p[w + i] * x[2 * i] - p[c + i] * x[2 * i + 1] + p[k + i] * std::sin(x[neighbour(i)]);
    }
    if (domain == 1) xdot[1] += p[a];
  }
  void flow_jacobians(int domain, double, const VectorXd& x, const VectorXd& p, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx.setZero();
    dfdp.setZero();
    for (int i = 0; i < oscillators; ++i) {
      dfdx(2 * i, 2 * i + 1) = 1;
      dfdx(2 * i + 1, 2 * i) = -p[w + i] * p[w + i];
      dfdx(2 * i + 1, 2 * i + 1) = -p[c + i];
      dfdx(2 * i + 1, neighbour(i)) += p[k + i] * std::cos(x[neighbour(i)]);
      dfdp(2 * i + 1, w + i) = -2 * p[w + i] * x[2 * i];
      dfdp(2 * i + 1, c + i) = -x[2 * i + 1];
      dfdp(2 * i + 1, k + i) = std::sin(x[neighbour(i)]);
    }
    if (domain == 1) dfdp(1, a) = 1;
  }
  int num_guards(int) const override { return 1; }
  void guards(int domain, double, const VectorXd& x, const VectorXd& p, VectorXd& g) const override {
    g[0] = domain == 0 ? x[0] - p[d] : x[0] + p[d];
  }
  void guard_gradients(int domain, int, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    dgdx.setZero();
    dgdx[0] = 1;
    dgdp.setZero();
    dgdp[d] = domain == 0 ? -1 : 1;
  }
  int guard_direction(int domain, int) const override {
    return domain == 0 ? gait::sim::GuardDirection::falling : gait::sim::GuardDirection::rising;
  }
  Transition transition(int domain, int) const override { return Transition::to(1 - domain); }
  void reset(int, int, const VectorXd& x, const VectorXd& p, VectorXd& x_plus) const override {
    x_plus = x;
    x_plus[1] = p[rho] * x[1];
  }
  void reset_jacobians(int, int, const VectorXd& x, const VectorXd& p, MatrixXd& dx, MatrixXd& dp) const override {
    dx.setIdentity();
    dx(1, 1) = p[rho];
    dp.setZero();
    dp(1, rho) = x[1];
  }
};

VectorXd ring_params() {
  VectorXd p(30);
  for (int i = 0; i < OscillatorRing::oscillators; ++i) {
    p[OscillatorRing::w + i] = 2.0 + 0.25 * i;
    p[OscillatorRing::c + i] = 0.1 + 0.01 * i;
    p[OscillatorRing::k + i] = 0.3;
  }
  p[OscillatorRing::d] = 0.2;
  p[OscillatorRing::rho] = 1.1;
  p[OscillatorRing::a] = 0.5;
  return p;
}

VectorXd ring_x0() {
  VectorXd x = VectorXd::Zero(18);
  x[0] = 1.0;
  for (int i = 1; i < OscillatorRing::oscillators; ++i) x[2 * i] = 0.1 * std::sin(i);
  return x;
}

// The step: from domain 0 through the falling crossing to domain 1 and on to the rising crossing.
const StopCondition step = StopCondition::at_event(1, 0, StopCondition::Side::after_reset, 1);

SimulationOptions bench_options(bool sensitivities) {
  SimulationOptions o;
  o.rel_tol = 1e-8;
  o.abs_tol = 1e-10;
  o.sensitivities = sensitivities;
  o.record_trajectory = false;
  o.record_events = false;
  return o;
}

void BM_StepWithoutSensitivities(benchmark::State& state) {
  const OscillatorRing model;
  gait::sim::Simulator simulator(model, bench_options(false));
  const VectorXd x0 = ring_x0(), p = ring_params();
  long steps = 0;
  for (auto _ : state) {
    const auto r = simulator.run(0, 0.0, x0, p, step);
    if (!r.reached_stop()) state.SkipWithError(r.message.c_str());
    steps = r.stats.steps;
    benchmark::DoNotOptimize(r.final_state.data());
  }
  state.counters["cvodes_steps"] = static_cast<double>(steps);
}

void BM_StepExactSensitivities(benchmark::State& state) {
  const OscillatorRing model;
  gait::sim::Simulator simulator(model, bench_options(true));
  const VectorXd x0 = ring_x0(), p = ring_params();
  long steps = 0;
  for (auto _ : state) {
    const auto r = simulator.run(0, 0.0, x0, p, step);
    if (!r.reached_stop()) state.SkipWithError(r.message.c_str());
    steps = r.stats.steps;
    benchmark::DoNotOptimize(r.jacobians->dxf_dp.data());
  }
  state.counters["cvodes_steps"] = static_cast<double>(steps);
}

void BM_StepFiniteDifferenceJacobians(benchmark::State& state) {
  const OscillatorRing model;
  const VectorXd x0 = ring_x0(), p = ring_params();
  for (auto _ : state) {
    const auto j = gait::sim::finite_difference_step_jacobians(model, 0, 0.0, x0, p, step, bench_options(false), 1e-6);
    benchmark::DoNotOptimize(j.dxf_dp.data());
  }
  state.counters["runs"] = 1 + 2 * (18 + 30);
}

BENCHMARK(BM_StepWithoutSensitivities)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StepExactSensitivities)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StepFiniteDifferenceJacobians)->Unit(benchmark::kMillisecond);

// Keeps the console output and remembers the CPU time per iteration of each benchmark (CPU time,
// because the machine is shared and wall time includes waiting for the other jobs).
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  RatioReporter() : ConsoleReporter(OO_Tabular) {}  // no colour codes in logs
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const auto& run : runs)
      if (run.run_type == Run::RT_Iteration && !run.error_occurred)
        seconds[run.run_name.function_name] = run.cpu_accumulated_time / static_cast<double>(run.iterations);
  }
  std::map<std::string, double> seconds;
};

void report_agreement() {
  const OscillatorRing model;
  const VectorXd x0 = ring_x0(), p = ring_params();
  SimulationOptions tight = bench_options(true);
  tight.rel_tol = 1e-11;
  tight.abs_tol = 1e-13;
  const auto exact = gait::sim::simulate(model, 0, 0.0, x0, p, step, tight);
  if (!exact.jacobians) {
    std::printf("exact run failed: %s\n", exact.message.c_str());
    return;
  }
  const auto fd = gait::sim::finite_difference_step_jacobians(model, 0, 0.0, x0, p, step, tight, 1e-5);
  MatrixXd e(19, 48), f(19, 48);
  e << exact.jacobians->dxf_dx0, exact.jacobians->dxf_dp, exact.jacobians->dtf_dx0, exact.jacobians->dtf_dp;
  f << fd.dxf_dx0, fd.dxf_dp, fd.dtf_dx0, fd.dtf_dp;
  std::printf("step: %d events, tf = %.6f s; exact vs FD Jacobian (rel_tol 1e-11): max |diff| / max |J| = %.2e\n",
              exact.num_events, exact.final_time, (e - f).cwiseAbs().maxCoeff() / f.cwiseAbs().maxCoeff());
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  const auto& s = reporter.seconds;
  const auto plain = s.find("BM_StepWithoutSensitivities"), exact = s.find("BM_StepExactSensitivities"),
             fd = s.find("BM_StepFiniteDifferenceJacobians");
  if (plain != s.end() && exact != s.end())
    std::printf("CPU time, exact sensitivities / plain step: %.2f\n", exact->second / plain->second);
  if (exact != s.end() && fd != s.end())
    std::printf("CPU time, FD Jacobians / exact sensitivities: %.2f\n", fd->second / exact->second);
  report_agreement();
  return 0;
}
