// The zero-dynamics transcription of a walking step (gait/gaitopt/zero_dynamics_nlp.hpp): its
// spectral quadrature against exact integrals, the step it computes against the closed loop's own
// simulation of the same step, its exact derivatives against central differences, and the
// formulations it refuses. The cold-start design on it is in test_gaitopt_rabbit_design.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gait/errors.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/gaitopt/zero_dynamics_nlp.hpp"
#include "gait/numerics/chebyshev.hpp"
#include "gait/opt/derivative_check.hpp"
#include "paths.hpp"

namespace {

using namespace gait;

TEST(Chebyshev, CumulativeIntegrationIsExactForPolynomialsUpToTheNodeDegree) {
  const int N = 8;
  const double length = 0.98;
  const Eigen::VectorXd s = numerics::chebyshev_lobatto_nodes(N, length);
  const Eigen::MatrixXd Q = numerics::chebyshev_cumulative_integration(N, length);
  EXPECT_EQ(s[0], 0.0);
  EXPECT_EQ(s[N], length);
  for (int degree = 0; degree <= N; ++degree) {
    const Eigen::VectorXd f = s.array().pow(degree);
    const Eigen::VectorXd exact = s.array().pow(degree + 1) / (degree + 1);
    EXPECT_LT((Q * f - exact).cwiseAbs().maxCoeff(), 1e-14) << "degree " << degree;
  }
  // One degree more is not exact: the matrix integrates the degree-N interpolant.
  const Eigen::VectorXd f = s.array().pow(N + 1);
  const Eigen::VectorXd exact = s.array().pow(N + 2) / (N + 2);
  EXPECT_GT((Q * f - exact).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(Chebyshev, IntegrationAndInterpolationConvergeSpectrallyForSmoothFunctions) {
  const double length = 0.98;
  auto f = [](double s) { return std::exp(s) * std::cos(3.0 * s); };
  // ∫₀^x e^s cos 3s ds = [e^s (cos 3s + 3 sin 3s)/10]₀^x.
  auto F = [](double s) { return std::exp(s) * (std::cos(3.0 * s) + 3.0 * std::sin(3.0 * s)) / 10.0 - 0.1; };
  double previous = 1.0;
  for (int N : {4, 8, 16}) {
    const Eigen::VectorXd s = numerics::chebyshev_lobatto_nodes(N, length);
    const Eigen::MatrixXd Q = numerics::chebyshev_cumulative_integration(N, length);
    Eigen::VectorXd values(N + 1), exact(N + 1);
    for (int j = 0; j <= N; ++j) {
      values[j] = f(s[j]);
      exact[j] = F(s[j]);
    }
    const double error = (Q * values - exact).cwiseAbs().maxCoeff();
    EXPECT_LT(error, 0.05 * previous) << N << " intervals";
    previous = error;
    const double between = 0.3 * length;
    EXPECT_LT(std::abs(numerics::chebyshev_interpolate(values, length, between) - f(between)), 100.0 * error + 1e-13);
    EXPECT_EQ(numerics::chebyshev_interpolate(values, length, s[1]), values[1]);
  }
  EXPECT_LT(previous, 1e-13);
}

struct Rabbit {
  gaitopt::OptimisationProblem problem;
  gaitopt::GaitPoint initial;
  double speed = 0.0;
};

Rabbit rabbit() {
  Rabbit r{gaitopt::load_optimisation_problem(test::shipped_problem_copy("rabbit_walking.toml", "gaitopt_zero_dynamics")),
           {}, 0.0};
  r.speed = r.problem.description.speed;
  r.initial = gaitopt::initial_gait(r.problem, r.speed);
  return r;
}

// From the step's first node (on the zero-dynamics surface by construction), the closed loop's own
// simulation must follow the motion the quadrature computed: ½ θ̇², the time, the inputs and the
// ground force at the same phase.
TEST(ZeroDynamics, StepAgreesWithTheClosedLoopSimulationOfIt) {
  const Rabbit r = rabbit();
  const gaitopt::ZeroDynamicsNlp zd(r.problem.closed_loop, r.problem.description, r.speed, r.initial, 24);
  const Eigen::VectorXd w = zd.encode(r.initial);
  const gaitopt::ZeroDynamicsStep step = zd.step(w);
  ASSERT_TRUE(step.ok) << step.failure;
  const hzd::ClosedLoop& cl = *r.problem.closed_loop;
  const int n = cl.state_layout().num_coordinates;
  const gaitopt::Phase& phase = zd.nlp().phases().front();

  gaitopt::GaitPoint gait = zd.decode(w);
  const Eigen::VectorXd x0 = cl.make_state(phase.domain, step.q.col(0), step.dq.col(0), gait.parameters);
  gait.starts = {x0.head(2 * n)};
  const gaitopt::PhaseOutcome run = zd.nlp().simulate_phase(gait, 0, 2e-3, 1e-3);
  ASSERT_FALSE(run.simulation.segments.empty()) << run.failure;

  const auto& structure = cl.constraint_structure(phase.hybrid_domain);
  const double theta_plus = w[w.size() - 3], span = w[w.size() - 2] - theta_plus;
  const double s_end = r.problem.description.constraints.phase_end;
  int normal = -1;  // the row of λ holding the stance toe in z
  const auto& held = cl.plant().domains()[static_cast<size_t>(phase.hybrid_domain)].constraints;
  for (size_t c = 0; c < held.size(); ++c)
    if (held[c].kind == hzd::PlantConstraint::Kind::point && held[c].axis == 1) normal = static_cast<int>(c);
  ASSERT_GE(normal, 0);
  const Eigen::VectorXd normal_node = step.lambda.row(normal).transpose();
  int compared = 0;
  double worst_zeta = 0.0, worst_time = 0.0, worst_u = 0.0, worst_force = 0.0;
  for (const auto& segment : run.simulation.segments) {
    const auto X = segment.states();
    for (Eigen::Index k = 0; k < segment.size(); ++k) {
      const Eigen::VectorXd x = X.col(k);
      const double s = (structure.phase_gradient.dot(x.head(n)) + structure.phase_offset - theta_plus) / span;
      if (s < 0.0 || s > s_end) continue;
      ++compared;
      const hzd::ClosedLoopEvaluation e = cl.evaluate(phase.domain, x, gait.parameters);
      for (Eigen::Index i = 0; i < step.u.rows(); ++i) {
        const double u = numerics::chebyshev_interpolate(step.u.row(i).transpose(), s_end, s);
        worst_u = std::max(worst_u, std::abs(e.u_domain[i] - u) / 50.0);
      }
      const double rate = structure.phase_gradient.dot(x.segment(n, n));
      const double zeta = numerics::chebyshev_interpolate(step.zeta, s_end, s);
      worst_zeta = std::max(worst_zeta, std::abs(0.5 * rate * rate - zeta) / zeta);
      const double t = numerics::chebyshev_interpolate(step.time, s_end, s);
      worst_time = std::max(worst_time, std::abs(segment.time[static_cast<size_t>(k)] - t));
      const double force = numerics::chebyshev_interpolate(normal_node, s_end, s);
      worst_force = std::max(worst_force, std::abs(e.lambda[normal] - force));
    }
  }
  EXPECT_GT(compared, 50);
  EXPECT_LT(worst_zeta, 1e-6) << "relative error of ½ θ̇²";
  EXPECT_LT(worst_time, 1e-6) << "s";
  EXPECT_LT(worst_u, 1e-6) << "of 50 N·m";
  EXPECT_LT(worst_force, 1e-4) << "N, of a body weight of ~300 N";
}

// With twice the nodes the step's integrals move by less than the tolerance the gait is judged
// with: the quadrature has converged at the shipped node count.
TEST(ZeroDynamics, QuadratureHasConvergedAtTheShippedNodeCount) {
  const Rabbit r = rabbit();
  const gaitopt::ZeroDynamicsNlp coarse(r.problem.closed_loop, r.problem.description, r.speed, r.initial, 12);
  const gaitopt::ZeroDynamicsNlp shipped(r.problem.closed_loop, r.problem.description, r.speed, r.initial,
                                         r.problem.description.zero_dynamics.intervals);
  const gaitopt::ZeroDynamicsNlp fine(r.problem.closed_loop, r.problem.description, r.speed, r.initial,
                                      2 * r.problem.description.zero_dynamics.intervals);
  const Eigen::VectorXd w = shipped.encode(r.initial);
  const auto a = coarse.step(w), b = shipped.step(w), c = fine.step(w);
  ASSERT_TRUE(a.ok && b.ok && c.ok);
  EXPECT_LT(std::abs(b.cost - c.cost), 1e-8 * c.cost);
  EXPECT_LT(std::abs(b.step_time - c.step_time), 1e-10);
  EXPECT_LT((b.x_plus - c.x_plus).cwiseAbs().maxCoeff(), 1e-9);
  // ... and the coarse one has not: the comparison can tell.
  EXPECT_GT(std::abs(a.cost - c.cost), 10.0 * std::abs(b.cost - c.cost));
}

TEST(ZeroDynamics, ExactDerivativesMatchCentralDifferences) {
  const Rabbit r = rabbit();
  const gaitopt::ZeroDynamicsNlp zd(r.problem.closed_loop, r.problem.description, r.speed, r.initial, 16);
  const Eigen::VectorXd w0 = zd.encode(r.initial);
  Eigen::VectorXd w1 = w0;
  for (Eigen::Index k = 0; k < w1.size(); ++k) w1[k] += 1e-3 * std::sin(3.0 * k + 1.0);
  opt::DerivativeCheckOptions options;
  options.tolerance = 1e-5;
  for (const Eigen::VectorXd& w : {w0, w1}) {
    const opt::DerivativeCheckReport report = opt::check_derivatives(zd.problem(), w, options);
    EXPECT_TRUE(report.passed()) << report.to_string();
    EXPECT_GT(report.entries_checked, 1000);
  }
}

TEST(ZeroDynamics, RefusesStepsItCannotTranscribe) {
  const gaitopt::OptimisationProblem mabel = gaitopt::load_optimisation_problem(
      test::shipped_problem_copy("mabel_running.toml", "gaitopt_zero_dynamics_mabel"));
  const gaitopt::GaitPoint start = gaitopt::initial_gait(mabel, mabel.description.speed);
  try {
    gaitopt::ZeroDynamicsNlp zd(mabel.closed_loop, mabel.description, mabel.description.speed, start);
    FAIL() << "MABEL's three-phase running step was accepted";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("one closed-loop domain"), std::string::npos) << error.what();
  }
}

// Bézier coefficients of the same curve at one degree more.
std::vector<double> elevated(const std::vector<double>& c) {
  const auto n = static_cast<double>(c.size() - 1);
  std::vector<double> out(c.size() + 1);
  out.front() = c.front();
  out.back() = c.back();
  for (size_t i = 1; i < c.size(); ++i) {
    const double a = static_cast<double>(i) / (n + 1.0);
    out[i] = a * c[i - 1] + (1.0 - a) * c[i];
  }
  return out;
}

// A copy of RABBIT's walking problem at a higher Bézier degree, with the same initial curves
// (elevated), so that the design has 4 × (degree + 1) + 3 decision variables.
std::string rabbit_at_degree(int degree, const std::string& tag) {
  const std::string copy = test::shipped_problem_copy("rabbit_walking.toml", tag);
  std::ifstream in(copy);
  std::ostringstream text;
  std::string line;
  bool in_alpha = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '[') in_alpha = line == "[initial_gait.domains.single_support.alpha]";
    if (line == "degree = 5") line = "degree = " + std::to_string(degree);
    const auto open = line.find("= [");
    if (in_alpha && open != std::string::npos) {
      std::vector<double> c;
      std::istringstream numbers(line.substr(open + 3));
      for (double v; numbers >> v;) {
        c.push_back(v);
        numbers.ignore(1);  // the comma or the closing bracket
      }
      EXPECT_EQ(c.size(), 6u) << line;
      while (c.size() < static_cast<size_t>(degree + 1)) c = elevated(c);
      std::ostringstream out;
      out << line.substr(0, open) << "= [";
      out.precision(17);
      for (size_t k = 0; k < c.size(); ++k) out << (k ? ", " : "") << c[k];
      line = out.str() + "]";
    }
    text << line << "\n";
  }
  in.close();
  std::ofstream(copy) << text.str();
  return copy;
}

// At degree 15: 67 decision variables, more than the stack derivative vectors hold.
TEST(ZeroDynamics, RefusesDesignsWithMoreDecisionVariablesThanItsDerivativesHold) {
  const gaitopt::OptimisationProblem rabbit =
      gaitopt::load_optimisation_problem(rabbit_at_degree(15, "gaitopt_zero_dynamics_degree"));
  const gaitopt::GaitPoint start = gaitopt::initial_gait(rabbit, rabbit.description.speed);
  try {
    gaitopt::ZeroDynamicsNlp zd(rabbit.closed_loop, rabbit.description, rabbit.description.speed, start);
    FAIL() << "a design with 67 decision variables was accepted";
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find("this design has 67"), std::string::npos) << error.what();
  }
}

// At degree 7 (35 decision variables) the derivatives run on the larger stack vectors, RABBIT's
// 27 on the smaller ones: both must pass the derivative check, and the elevated curves must give
// the same step as the shipped ones.
TEST(ZeroDynamics, DerivativesHoldOnTheLargerStackVectorsToo) {
  const Rabbit shipped = rabbit();
  const gaitopt::OptimisationProblem rabbit7 =
      gaitopt::load_optimisation_problem(rabbit_at_degree(7, "gaitopt_zero_dynamics_degree7"));
  const gaitopt::GaitPoint start = gaitopt::initial_gait(rabbit7, rabbit7.description.speed);
  const gaitopt::ZeroDynamicsNlp zd7(rabbit7.closed_loop, rabbit7.description, rabbit7.description.speed, start, 16);
  const gaitopt::ZeroDynamicsNlp zd5(shipped.problem.closed_loop, shipped.problem.description, shipped.speed,
                                     shipped.initial, 16);
  const Eigen::VectorXd w7 = zd7.encode(start), w5 = zd5.encode(shipped.initial);
  ASSERT_EQ(w7.size(), 35);
  ASSERT_EQ(w5.size(), 27);
  const double cost7 = zd7.cost(w7), cost5 = zd5.cost(w5);
  EXPECT_NEAR(cost7, cost5, 1e-9 * std::abs(cost5));
  opt::DerivativeCheckOptions options;
  options.tolerance = 1e-5;
  const opt::DerivativeCheckReport report = opt::check_derivatives(zd7.problem(), w7, options);
  EXPECT_TRUE(report.passed()) << report.to_string();
  EXPECT_GT(report.entries_checked, 1000);
}

}  // namespace
