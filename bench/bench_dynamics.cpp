// Per-call cost of RNEA, CRBA and ABA (double) on the factory's models. Target: ABA ≤ 1 µs on
// the 7-DoF planar tree. Debian's libbenchmark is a DEBUG build (it says so); the timed code
// is ours, compiled in Release, so the figures are usable.
#include <benchmark/benchmark.h>

#include <random>

#include "gait/dynamics/algorithms.hpp"
#include "model_factory.hpp"

namespace {

namespace dyn = gait::dynamics;

struct Fixture {
  dyn::Model model;
  dyn::Data<double> data;
  Eigen::VectorXd q, v, a;
  explicit Fixture(dyn::Model m) : model(std::move(m)), data(model) {
    std::mt19937 rng(11u);
    q = gait::test::random_configuration(model, rng);
    v = gait::test::random_tangent(model, rng);
    a = gait::test::random_tangent(model, rng);
  }
};

dyn::Model model_by_index(int index) {
  switch (index) {
    case 0: return gait::test::rabbit_model();
    case 1: return gait::test::mabel_linkage_model();
    case 2: return gait::test::planar_chain_model(4);
    case 3: return gait::test::quadruped_model();
    default: return gait::test::random_tree_model(36, 2u);
  }
}
const char* const kNames[] = {"rabbit", "mabel_linkage", "planar_chain_7dof", "quadruped_18dof", "random_tree_36dof"};

void BM_Rnea(benchmark::State& state) {
  Fixture f(model_by_index(static_cast<int>(state.range(0))));
  state.SetLabel(kNames[state.range(0)]);
  for (auto _ : state) benchmark::DoNotOptimize(dyn::rnea(f.model, f.data, f.q, f.v, f.a).data());
}
void BM_Crba(benchmark::State& state) {
  Fixture f(model_by_index(static_cast<int>(state.range(0))));
  state.SetLabel(kNames[state.range(0)]);
  for (auto _ : state) benchmark::DoNotOptimize(dyn::crba(f.model, f.data, f.q).data());
}
void BM_Aba(benchmark::State& state) {
  Fixture f(model_by_index(static_cast<int>(state.range(0))));
  state.SetLabel(kNames[state.range(0)]);
  for (auto _ : state) benchmark::DoNotOptimize(dyn::aba(f.model, f.data, f.q, f.v, f.a).data());
}
void BM_ForwardKinematicsAndJacobian(benchmark::State& state) {
  Fixture f(model_by_index(static_cast<int>(state.range(0))));
  state.SetLabel(kNames[state.range(0)]);
  Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, f.model.nv());
  for (auto _ : state) {
    dyn::point_jacobian(f.model, f.data, f.q, 0, J);
    benchmark::DoNotOptimize(J.data());
  }
}

BENCHMARK(BM_Rnea)->DenseRange(0, 4)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_Crba)->DenseRange(0, 4)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_Aba)->DenseRange(0, 4)->Unit(benchmark::kNanosecond);
BENCHMARK(BM_ForwardKinematicsAndJacobian)->DenseRange(0, 4)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
