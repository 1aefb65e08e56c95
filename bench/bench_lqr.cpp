// DARE solvers side by side: structure-preserving doubling (solve_dare) against the Riccati
// difference equation (solve_dare_by_iteration) for n = 6, 12, 24 states (m = n/3 inputs) on
// the same random unstable systems, with cheap and with expensive inputs. After the runs a
// table gives the CPU-time ratio iteration/doubling per case (CPU time, because the machine
// may be shared and wall time then measures the neighbours).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "gait/stability/eigen_report.hpp"
#include "gait/stability/riccati.hpp"

namespace {

struct System {
  Eigen::MatrixXd A, B, Q, R;
};

// Open-loop spectral radius 1.5, Q = I, R = r I: an unstable step-to-step linearisation.
// r = 1 gives a fast closed loop; expensive inputs (r = 1e4) leave it slow (ρ(A+BK) near 1),
// which is where the iteration needs many steps and doubling pays off.
System make_system(int n, double input_weight) {
  std::mt19937 rng(1000 + n);
  std::normal_distribution<double> g;
  const int m = n / 3;
  System s;
  s.A.resize(n, n);
  s.B.resize(n, m);
  for (Eigen::Index i = 0; i < s.A.size(); ++i) s.A.data()[i] = g(rng);
  for (Eigen::Index i = 0; i < s.B.size(); ++i) s.B.data()[i] = g(rng);
  s.A *= 1.5 / gait::stability::eigenvalue_report(s.A).spectral_radius;
  s.Q = Eigen::MatrixXd::Identity(n, n);
  s.R = input_weight * Eigen::MatrixXd::Identity(m, m);
  return s;
}

template <bool kDoubling>
void BM_dare(benchmark::State& state) {
  const System s = make_system(static_cast<int>(state.range(0)), std::pow(10.0, double(state.range(1))));
  gait::stability::DareSolution solution;
  for (auto _ : state) {
    solution = kDoubling ? gait::stability::solve_dare(s.A, s.B, s.Q, s.R)
                         : gait::stability::solve_dare_by_iteration(s.A, s.B, s.Q, s.R);
    benchmark::DoNotOptimize(solution.P.data());
  }
  state.counters["iterations"] = solution.iterations;
  state.counters["residual"] = solution.relative_residual;
  state.counters["rho_closed"] = solution.closed_loop_spectral_radius;
}

// Arguments: n, log10 of the input weight r.
BENCHMARK_TEMPLATE(BM_dare, true)
    ->Name("dare_doubling")
    ->ArgsProduct({{6, 12, 24}, {0, 4}})
    ->ArgNames({"n", "log10r"})
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_dare, false)
    ->Name("dare_iteration")
    ->ArgsProduct({{6, 12, 24}, {0, 4}})
    ->ArgNames({"n", "log10r"})
    ->Unit(benchmark::kMicrosecond);

// Console output as usual, plus the per-size ratio iteration/doubling at the end.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& run : runs) {
      const std::string name = run.benchmark_name();
      const auto slash = name.find('/');
      if (slash == std::string::npos || run.aggregate_name.size()) continue;
      const std::string method = name.substr(0, slash), size = name.substr(slash + 1);
      if (!times_.count(size)) order_.push_back(size);
      times_[size][method] = run.GetAdjustedCPUTime();
    }
    ConsoleReporter::ReportRuns(runs);
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    std::printf("\nCPU time per solve\n%-18s %14s %15s %8s\n", "case", "doubling [us]", "iteration [us]", "ratio");
    for (const std::string& size : order_) {
      const auto& t = times_.at(size);
      if (!t.count("dare_doubling") || !t.count("dare_iteration")) continue;
      std::printf("%-18s %14.1f %15.1f %8.1f\n", size.c_str(), t.at("dare_doubling"), t.at("dare_iteration"),
                  t.at("dare_iteration") / t.at("dare_doubling"));
    }
  }

 private:
  std::map<std::string, std::map<std::string, double>> times_;
  std::vector<std::string> order_;  // cases in the order they ran
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
