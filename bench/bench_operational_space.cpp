// Recursive (seed 000 Tables 1 and 2) against direct (eqs. 10–13 and 20–26) operational-space
// dynamics of the quadruped's torso, in one process so that the ratio is meaningful (seed:
// about 13× for the closed-chain case). Debian's libbenchmark is a DEBUG build; the timed code
// is ours, compiled in Release.
#include <benchmark/benchmark.h>

#include <random>

#include "gait/dynamics/algorithms.hpp"
#include "gait/dynamics/operational_space.hpp"
#include "model_factory.hpp"

namespace {

namespace dyn = gait::dynamics;

struct Setup {
  dyn::Model model = gait::test::quadruped_model();
  std::vector<int> contacts;
  Eigen::VectorXd q, v;
  explicit Setup(bool with_contacts) {
    if (with_contacts) contacts = {model.point_id("front_left_foot"), model.point_id("hind_right_foot")};
    std::mt19937 rng(13u);
    q = gait::test::random_configuration(model, rng, 0.5);
    v = gait::test::random_tangent(model, rng);
  }
};

void BM_Recursive(benchmark::State& state) {
  Setup setup(state.range(0) != 0);
  const dyn::OperationalSpaceModel os_model(setup.model, 1, setup.contacts);
  dyn::OperationalSpaceData os(os_model);
  state.SetLabel(state.range(0) ? "torso, 2 contacts (Table 2)" : "torso, free (Table 1)");
  for (auto _ : state) benchmark::DoNotOptimize(dyn::operational_space(os_model, os, setup.q, setup.v).bias.data());
}

void BM_Direct(benchmark::State& state) {
  Setup setup(state.range(0) != 0);
  dyn::Data<double> data(setup.model);
  state.SetLabel(state.range(0) ? "torso, 2 contacts (eqs. 20-26)" : "torso, free (eqs. 10-13)");
  for (auto _ : state)
    benchmark::DoNotOptimize(dyn::operational_space_direct(setup.model, data, setup.q, setup.v, 1, setup.contacts).bias.data());
}

void BM_RecursiveRenumbered(benchmark::State& state) {
  Setup setup(true);
  const int task = setup.model.body_id("front_right_shank");
  const dyn::OperationalSpaceModel os_model(setup.model, task, {setup.model.point_id("hind_right_foot")});
  dyn::OperationalSpaceData os(os_model);
  state.SetLabel("front right shank, 1 contact");
  for (auto _ : state) benchmark::DoNotOptimize(dyn::operational_space(os_model, os, setup.q, setup.v).bias.data());
}

BENCHMARK(BM_Recursive)->Arg(0)->Arg(1)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_Direct)->Arg(0)->Arg(1)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_RecursiveRenumbered)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
