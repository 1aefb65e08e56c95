// Cost of the stability pipeline's building blocks on RABBIT walking (touchdown section, N = 9
// local coordinates, 1 event parameter): one application of the Poincaré map without
// derivatives, with CVODES forward sensitivities (A, B, C), and with central differences
// (2(N + P) + 1 map applications), plus one closed-loop outer-loop step with Γ^β. The orbit is
// found once before the runs. CPU time is reported: the machine may be shared.
#include <benchmark/benchmark.h>

#include <memory>
#include <string>

#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"

namespace {

using namespace gait::analysis;

struct Rabbit {
  GaitSource source;
  PeriodicOrbit orbit;
  EventLqr lqr;
};

const Rabbit& rabbit() {
  static const Rabbit r = [] {
    Rabbit x{load_gait_source(std::string(GAIT_SOURCE_DIR) + "/problems/rabbit_walking.toml"), {}, {}};
    OrbitOptions options;
    options.finite_differences = false;
    x.orbit = find_gait_orbit(x.source, "touchdown", options);
    if (x.orbit.converged) x.lqr = design_event_lqr(x.orbit);
    return x;
  }();
  return r;
}

void map_step(benchmark::State& state, JacobianMode mode) {
  const Rabbit& r = rabbit();
  if (!r.orbit.converged) {
    state.SkipWithError("no periodic orbit");
    return;
  }
  PoincareMap& map = *r.orbit.map;
  for (auto _ : state) {
    const PoincareStep s = map.step(r.orbit.fixed_point, {}, mode);
    benchmark::DoNotOptimize(s.z_next.data());
  }
  state.counters["N"] = map.dimension();
}

void BM_MapValue(benchmark::State& state) { map_step(state, JacobianMode::none); }
void BM_MapSensitivities(benchmark::State& state) { map_step(state, JacobianMode::sensitivities); }
void BM_MapCentralDifferences(benchmark::State& state) { map_step(state, JacobianMode::central_differences); }

void BM_OuterStepWithGammaBeta(benchmark::State& state) {
  const Rabbit& r = rabbit();
  if (!r.orbit.converged) {
    state.SkipWithError("no periodic orbit");
    return;
  }
  RunSettings settings;
  settings.cost_of_transport = false;
  ClosedLoopRunner runner(r.orbit, &r.lqr, nullptr, {}, nullptr, settings);
  ClosedLoopRunner::OuterState from, to;
  from.z = r.orbit.fixed_point;
  for (auto _ : state) {
    if (!runner.outer_step(from, to)) state.SkipWithError("the step fell");
    benchmark::DoNotOptimize(to.z.data());
  }
}

BENCHMARK(BM_MapValue)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
BENCHMARK(BM_MapSensitivities)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
BENCHMARK(BM_MapCentralDifferences)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();
BENCHMARK(BM_OuterStepWithGammaBeta)->Unit(benchmark::kMillisecond)->MeasureProcessCPUTime();

}  // namespace

BENCHMARK_MAIN();
