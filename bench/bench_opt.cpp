// Exact gradients versus the finite-difference mode, same solver, same problem, in one run.
//
// Problem: chained Rosenbrock in n = 50 variables, split into two named sets ("head", "tail")
// so that the cost and constraints cross set boundaries, with
//   f(x) = sum_{i<n-1} 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2,
//   "mean":  (1/n) sum x_i = 0.9                     (one dense equality),
//   "discs": x_{2k}^2 + x_{2k+1}^2 <= 1.5, k < 5     (five sparse inequalities),
//   start x_i = -1.2 for even i, 1 for odd i.
// The model points are nearly free here, so the second argument of each benchmark emulates an
// expensive model (a simulated step) by spinning for that many microseconds in the prepare hook
// at every point: 0 shows the solver's own cost, 100 shows what finite differences cost a
// simulation-based problem.
// Reported per solve: wall time (the benchmark's own), solver iterations, objective / gradient
// requests, model points (distinct x at which f and g ran, finite-difference steps included),
// final objective and violation; status 0 = converged/acceptable.
#include "gait/opt/problem.hpp"
#include "gait/opt/solver.hpp"
#include "gait/solvers/factory.hpp"

#include <benchmark/benchmark.h>

#include <chrono>
#include <memory>

namespace {

using gait::opt::VariableValues;

constexpr Eigen::Index n_total = 50;
constexpr Eigen::Index n_head = 25;

// The stacked x of both sets, so the chain can be written on global indices.
Eigen::VectorXd stacked(const VariableValues& v) {
  Eigen::VectorXd x(n_total);
  x << v("head"), v("tail");
  return x;
}

class ChainedRosenbrock : public gait::opt::CostTerm {
 public:
  ChainedRosenbrock() : CostTerm("rosenbrock") {}
  std::vector<std::string> dependencies() const override { return {"head", "tail"}; }
  double evaluate(const VariableValues& v) const override {
    const Eigen::VectorXd x = stacked(v);
    double f = 0.0;
    for (Eigen::Index i = 0; i + 1 < n_total; ++i)
      f += 100.0 * std::pow(x[i + 1] - x[i] * x[i], 2) + std::pow(1.0 - x[i], 2);
    return f;
  }
  void gradient_block(const VariableValues& v, const std::string& set, Eigen::Ref<Eigen::VectorXd> g) const override {
    const Eigen::VectorXd x = stacked(v);
    Eigen::VectorXd full = Eigen::VectorXd::Zero(n_total);
    for (Eigen::Index i = 0; i + 1 < n_total; ++i) {
      const double r = x[i + 1] - x[i] * x[i];
      full[i] += -400.0 * r * x[i] - 2.0 * (1.0 - x[i]);
      full[i + 1] += 200.0 * r;
    }
    g = set == "head" ? full.head(n_head) : full.tail(n_total - n_head);
  }
};

class Mean : public gait::opt::ConstraintSet {
 public:
  Mean() : ConstraintSet("mean", Eigen::VectorXd::Constant(1, 0.9), Eigen::VectorXd::Constant(1, 0.9)) {}
  std::vector<std::string> dependencies() const override { return {"head", "tail"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override {
    g[0] = (v("head").sum() + v("tail").sum()) / n_total;
  }
  void jacobian_block(const VariableValues&, const std::string&, Eigen::Ref<Eigen::VectorXd> values) const override {
    values.setConstant(1.0 / n_total);
  }
};

class Discs : public gait::opt::ConstraintSet {
 public:
  static constexpr Eigen::Index count = 5;
  Discs()
      : ConstraintSet("discs", Eigen::VectorXd::Constant(count, -gait::opt::infinity),
                      Eigen::VectorXd::Constant(count, 1.5)) {}
  std::vector<std::string> dependencies() const override { return {"head"}; }
  void evaluate(const VariableValues& v, Eigen::Ref<Eigen::VectorXd> g) const override {
    const auto x = v("head");
    for (Eigen::Index k = 0; k < count; ++k) g[k] = x[2 * k] * x[2 * k] + x[2 * k + 1] * x[2 * k + 1];
  }
  gait::opt::SparsityPattern jacobian_sparsity(const std::string&, Eigen::Index cols) const override {
    std::vector<gait::opt::JacobianEntry> entries;
    for (Eigen::Index k = 0; k < count; ++k) {
      entries.push_back({k, 2 * k});
      entries.push_back({k, 2 * k + 1});
    }
    return {count, cols, std::move(entries)};
  }
  void jacobian_block(const VariableValues& v, const std::string&, Eigen::Ref<Eigen::VectorXd> values) const override {
    const auto x = v("head");
    for (Eigen::Index k = 0; k < count; ++k) {
      values[2 * k] = 2.0 * x[2 * k];
      values[2 * k + 1] = 2.0 * x[2 * k + 1];
    }
  }
};

gait::opt::Problem chained_rosenbrock() {
  Eigen::VectorXd start(n_total);
  for (Eigen::Index i = 0; i < n_total; ++i) start[i] = i % 2 == 0 ? -1.2 : 1.0;
  gait::opt::Problem problem;
  problem.add_variable_set(gait::opt::VariableSet("head", start.head(n_head)));
  problem.add_variable_set(gait::opt::VariableSet("tail", start.tail(n_total - n_head)));
  problem.add_constraint_set(std::make_shared<Mean>());
  problem.add_constraint_set(std::make_shared<Discs>());
  problem.add_cost_term(std::make_shared<ChainedRosenbrock>());
  return problem;
}

void solve(benchmark::State& state, const std::string& solver_name, gait::opt::DerivativeMode mode) {
  gait::opt::Problem problem = chained_rosenbrock();
  const auto model_cost = std::chrono::microseconds(state.range(0));
  if (model_cost.count() > 0)
    problem.set_prepare([model_cost](const VariableValues&) {
      const auto until = std::chrono::steady_clock::now() + model_cost;
      while (std::chrono::steady_clock::now() < until) {
      }
    });
  auto solver = gait::solvers::make_solver(solver_name);
  gait::opt::SolverOptions options;
  options.max_iterations = 3000;
  options.derivatives = mode;
  gait::opt::SolveResult result;
  for (auto _ : state) {
    result = solver->solve(problem, options);
    benchmark::DoNotOptimize(result.final_point);
  }
  state.counters["iterations"] = result.iterations;
  state.counters["f_requests"] = result.evaluations.objective;
  state.counters["grad_requests"] = result.evaluations.gradient;
  state.counters["points"] = result.evaluations.points;
  state.counters["objective"] = result.objective();
  state.counters["violation"] = result.max_violation();
  state.counters["status"] = result.succeeded() ? 0 : static_cast<double>(result.status);
  state.SetLabel(result.solver_status);
}

using Mode = gait::opt::DerivativeMode;
// Argument: emulated model cost per point in microseconds.
BENCHMARK_CAPTURE(solve, ipopt_exact, std::string("ipopt"), Mode::exact)
    ->Arg(0)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(solve, ipopt_forward_fd, std::string("ipopt"), Mode::forward_difference)
    ->Arg(0)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(solve, ipopt_central_fd, std::string("ipopt"), Mode::central_difference)
    ->Arg(0)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(solve, slsqp_exact, std::string("nlopt-slsqp"), Mode::exact)
    ->Arg(0)->Arg(100)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(solve, slsqp_central_fd, std::string("nlopt-slsqp"), Mode::central_difference)
    ->Arg(0)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
