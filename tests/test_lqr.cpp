// Discrete LQR / DARE: the doubling solver against the Riccati difference equation, a scalar
// closed form, the cost of the closed loop and the first-order optimality of the gain.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "gait/errors.hpp"
#include "gait/stability/eigen_report.hpp"
#include "gait/stability/riccati.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using gait::stability::DareSolution;
using gait::stability::solve_dare;
using gait::stability::solve_dare_by_iteration;

struct Lqr {
  MatrixXd A, B, Q, R, N;
};

MatrixXd gaussian(Eigen::Index rows, Eigen::Index cols, std::mt19937& rng) {
  std::normal_distribution<double> g;
  MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = g(rng);
  return m;
}

MatrixXd random_orthogonal(Eigen::Index n, std::mt19937& rng) {
  Eigen::HouseholderQR<MatrixXd> qr(gaussian(n, n, rng));
  return qr.householderQ() * MatrixXd::Identity(n, n);
}

// Symmetric positive definite with eigenvalues log-spaced over [low, high].
MatrixXd log_spaced_spd(Eigen::Index n, double low, double high, std::mt19937& rng) {
  VectorXd d(n);
  for (Eigen::Index i = 0; i < n; ++i)
    d[i] = n == 1 ? high : low * std::pow(high / low, double(i) / double(n - 1));
  const MatrixXd u = random_orthogonal(n, rng);
  return u * d.asDiagonal() * u.transpose();
}

struct Case {
  int n, m;
  double spectral_radius;  // of the open-loop A
  bool ill_conditioned;    // Q over 1e-6..1e2, R over 1e-4..1e3
  bool cross_term;
  bool low_rank_q;         // Q = CᵀC with C of rank < n (detectable generically)
  unsigned seed;
};

Lqr make_system(const Case& c) {
  std::mt19937 rng(c.seed);
  Lqr s;
  s.A = gaussian(c.n, c.n, rng);
  const double rho = gait::stability::eigenvalue_report(s.A).spectral_radius;
  s.A *= c.spectral_radius / rho;
  s.B = gaussian(c.n, c.m, rng);
  if (c.cross_term) {
    // [Q N; Nᵀ R] = L Lᵀ + εI is positive definite by construction.
    const MatrixXd l = gaussian(c.n + c.m, c.n + c.m, rng);
    const MatrixXd w = l * l.transpose() + 0.1 * MatrixXd::Identity(c.n + c.m, c.n + c.m);
    s.Q = w.topLeftCorner(c.n, c.n);
    s.N = w.topRightCorner(c.n, c.m);
    s.R = w.bottomRightCorner(c.m, c.m);
  } else if (c.ill_conditioned) {
    s.Q = log_spaced_spd(c.n, 1e-6, 1e2, rng);
    s.R = log_spaced_spd(c.m, 1e-4, 1e3, rng);
  } else if (c.low_rank_q) {
    const MatrixXd cm = gaussian(std::max(1, c.n / 3), c.n, rng);
    s.Q = cm.transpose() * cm;
    s.R = MatrixXd::Identity(c.m, c.m);
  } else {
    s.Q = log_spaced_spd(c.n, 0.5, 2.0, rng);
    s.R = log_spaced_spd(c.m, 0.5, 2.0, rng);
  }
  return s;
}

double relative_difference(const MatrixXd& a, const MatrixXd& b) { return (a - b).norm() / b.norm(); }

// Positive root of b²p² + (r − a²r − qb² + 2abn)p + (n² − qr) = 0, the scalar DARE
// p = a²p − (abp + n)²/(r + b²p) + q multiplied out.
double scalar_dare(double a, double b, double q, double r, double n) {
  const double qa = b * b, qb = r - a * a * r - q * b * b + 2 * a * b * n, qc = n * n - q * r;
  return (-qb + std::sqrt(qb * qb - 4 * qa * qc)) / (2 * qa);
}

TEST(Dare, ScalarClosedForm) {
  struct S { double a, b, q, r, n; };
  for (const S& s : {S{1.7, 0.6, 2.0, 0.5, 0.0}, S{0.4, 1.3, 1.0, 3.0, 0.0}, S{-2.5, 0.2, 0.1, 1e-3, 0.0},
                     S{1.2, 1.0, 2.0, 1.0, 0.7}, S{3.0, -0.5, 5.0, 2.0, -1.5}}) {
    const MatrixXd A = MatrixXd::Constant(1, 1, s.a), B = MatrixXd::Constant(1, 1, s.b);
    const MatrixXd Q = MatrixXd::Constant(1, 1, s.q), R = MatrixXd::Constant(1, 1, s.r);
    const MatrixXd N = MatrixXd::Constant(1, 1, s.n);
    const double p = scalar_dare(s.a, s.b, s.q, s.r, s.n);
    const DareSolution sol = solve_dare(A, B, Q, R, N);
    EXPECT_NEAR(sol.P(0, 0), p, 1e-12 * p) << s.a;
    // u = K x with K = −(abp + n)/(r + b²p).
    EXPECT_NEAR(sol.K(0, 0), -(s.a * s.b * p + s.n) / (s.r + s.b * s.b * p), 1e-12 * std::abs(sol.K(0, 0)));
    EXPECT_NEAR(sol.closed_loop_eigenvalues[0].real(), s.a + s.b * sol.K(0, 0), 1e-14);
    EXPECT_LT(sol.closed_loop_spectral_radius, 1.0);
    const DareSolution it = solve_dare_by_iteration(A, B, Q, R, N);
    EXPECT_NEAR(it.P(0, 0), p, 1e-10 * p);
  }
}

class DareRandom : public ::testing::TestWithParam<Case> {};

TEST_P(DareRandom, DoublingAgreesWithIterationAndSolvesTheEquation) {
  const Case c = GetParam();
  const Lqr s = make_system(c);
  const DareSolution sda = solve_dare(s.A, s.B, s.Q, s.R, s.N);
  const DareSolution iter = solve_dare_by_iteration(s.A, s.B, s.Q, s.R, s.N);
  EXPECT_LT(relative_difference(sda.P, iter.P), 1e-9) << "iterations " << iter.iterations;
  EXPECT_LT(relative_difference(sda.K, iter.K), 1e-8);
  EXPECT_LT(sda.relative_residual, 1e-9);
  EXPECT_LT(iter.relative_residual, 1e-9);
  // Recompute the residual here from the textbook formula (no shared code with the solver).
  const MatrixXd N = s.N.size() ? s.N : MatrixXd::Zero(c.n, c.m);
  const MatrixXd& P = sda.P;
  const MatrixXd M = s.B.transpose() * P * s.A + N.transpose();
  const MatrixXd residual =
      s.A.transpose() * P * s.A - M.transpose() * (s.R + s.B.transpose() * P * s.B).inverse() * M + s.Q - P;
  EXPECT_LT(residual.norm() / P.norm(), 1e-9);
  // P is symmetric positive semidefinite and K stabilises.
  EXPECT_LT((P - P.transpose()).norm(), 1e-14 * P.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(P).eigenvalues().minCoeff(), -1e-10 * P.norm());
  EXPECT_LT(gait::stability::eigenvalue_report(s.A + s.B * sda.K).spectral_radius, 1.0);
  EXPECT_NEAR(sda.closed_loop_spectral_radius, gait::stability::eigenvalue_report(s.A + s.B * sda.K).spectral_radius,
              1e-12);
  EXPECT_LE(sda.iterations, 40);  // quadratic convergence
}

INSTANTIATE_TEST_SUITE_P(
    Systems, DareRandom,
    ::testing::Values(Case{1, 1, 1.5, false, false, false, 1}, Case{2, 1, 1.8, false, false, false, 2},
                      Case{3, 2, 2.5, false, false, false, 3}, Case{5, 2, 1.2, true, false, false, 4},
                      Case{6, 6, 3.0, true, false, false, 5}, Case{8, 3, 1.6, false, true, false, 6},
                      Case{12, 6, 2.0, false, false, false, 7}, Case{12, 1, 1.3, false, false, false, 8},
                      Case{12, 6, 1.7, true, false, false, 9}, Case{12, 4, 1.4, false, true, false, 10},
                      Case{10, 3, 1.9, false, false, true, 11}, Case{12, 2, 0.8, false, false, true, 12},
                      Case{7, 3, 1.1, true, false, false, 13}),
    [](const ::testing::TestParamInfo<Case>& info) {
      const Case& c = info.param;
      return "n" + std::to_string(c.n) + "m" + std::to_string(c.m) + (c.ill_conditioned ? "_ill" : "") +
             (c.cross_term ? "_cross" : "") + (c.low_rank_q ? "_lowrankQ" : "") + "_seed" + std::to_string(c.seed);
    });

// Σ_k x_kᵀQx_k + 2x_kᵀN u_k + u_kᵀR u_k along x_{k+1} = (A + BK) x_k, u_k = K x_k.
double closed_loop_cost(const Lqr& s, const MatrixXd& K, const VectorXd& x0) {
  const MatrixXd N = s.N.size() ? s.N : MatrixXd::Zero(s.A.rows(), s.B.cols());
  VectorXd x = x0;
  double cost = 0.0;
  for (int k = 0; k < 100000 && x.norm() > 1e-18 * x0.norm(); ++k) {
    const VectorXd u = K * x;
    cost += x.dot(s.Q * x) + 2 * x.dot(N * u) + u.dot(s.R * u);
    x = s.A * x + s.B * u;
  }
  return cost;
}

TEST(Dare, CostOfTheClosedLoopIsTheQuadraticFormAndTheGainIsOptimal) {
  for (const Case& c : {Case{4, 2, 1.6, false, false, false, 21}, Case{6, 2, 1.3, false, true, false, 22}}) {
    const Lqr s = make_system(c);
    const DareSolution sol = solve_dare(s.A, s.B, s.Q, s.R, s.N);
    std::mt19937 rng(c.seed + 100);
    const VectorXd x0 = gaussian(c.n, 1, rng);
    const double cost = closed_loop_cost(s, sol.K, x0);
    EXPECT_NEAR(cost, x0.dot(sol.P * x0), 1e-9 * cost);
    // Any other gain costs more; the cost is stationary at K (first-order optimality).
    const MatrixXd direction = gaussian(c.m, c.n, rng);
    const double eps = 1e-4;
    const double plus = closed_loop_cost(s, sol.K + eps * direction, x0);
    const double minus = closed_loop_cost(s, sol.K - eps * direction, x0);
    EXPECT_GT(plus, cost);
    EXPECT_GT(minus, cost);
    EXPECT_LT(std::abs(plus - minus) / (2 * eps), 1e-5 * cost);
  }
}

TEST(Dare, SingularAIsHandled) {
  // A nilpotent shift (a delay line) with the input at the top: A is singular, A⁻¹ does not exist.
  const int n = 5;
  MatrixXd A = MatrixXd::Zero(n, n);
  for (int i = 1; i < n; ++i) A(i, i - 1) = 1.0;
  A(0, n - 1) = 0.0;
  MatrixXd B = MatrixXd::Zero(n, 1);
  B(0, 0) = 1.0;
  const MatrixXd Q = MatrixXd::Identity(n, n), R = MatrixXd::Identity(1, 1);
  const DareSolution sda = solve_dare(A, B, Q, R);
  const DareSolution iter = solve_dare_by_iteration(A, B, Q, R);
  EXPECT_LT(relative_difference(sda.P, iter.P), 1e-12);
  EXPECT_LT(sda.relative_residual, 1e-12);
}

TEST(Dare, MarginalButControllableModesAreStabilised) {
  // A = I (integrators in every state), fully actuated.
  const MatrixXd A = MatrixXd::Identity(3, 3), B = MatrixXd::Identity(3, 3);
  const DareSolution sol = solve_dare(A, B, MatrixXd::Identity(3, 3), MatrixXd::Identity(3, 3));
  // Each decoupled scalar: a = b = q = r = 1 → p = (1 + √5)/2.
  EXPECT_NEAR(sol.P(0, 0), (1 + std::sqrt(5.0)) / 2, 1e-12);
  EXPECT_LT(sol.closed_loop_spectral_radius, 1.0);
}

TEST(Dare, StableUncontrollableModeIsAccepted) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0.5, 0.0, 0.0, 1.5;
  B << 0.0, 1.0;
  const DareSolution sol = solve_dare(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1));
  // The uncontrollable mode stays at 0.5; the other moves to 1.5/(1 + p) (scalar case, K = −1.5p/(1 + p)).
  const double p = scalar_dare(1.5, 1.0, 1.0, 1.0, 0.0);
  EXPECT_NEAR(sol.closed_loop_eigenvalues[0].real(), 0.5, 1e-12);
  EXPECT_NEAR(sol.closed_loop_eigenvalues[1].real(), 1.5 / (1.0 + p), 1e-12);
  EXPECT_NEAR(sol.P(1, 1), p, 1e-12);
}

template <typename Exception>
std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Exception& e) {
    return e.what();
  }
  return "";
}

TEST(Dare, NonStabilisableIsAConfigError) {
  MatrixXd A(2, 2), B(2, 1);
  A << 1.5, 0.0, 0.0, 0.5;
  B << 0.0, 1.0;
  const MatrixXd Q = MatrixXd::Identity(2, 2), R = MatrixXd::Identity(1, 1);
  EXPECT_FALSE(gait::stability::is_stabilizable(A, B));
  const std::string msg = message_of<gait::ConfigError>([&] { solve_dare(A, B, Q, R); });
  EXPECT_NE(msg.find("not stabilisable"), std::string::npos) << msg;
  EXPECT_NE(msg.find("1.5"), std::string::npos) << msg;
  EXPECT_THROW(solve_dare_by_iteration(A, B, Q, R), gait::ConfigError);
}

TEST(Dare, NonDetectableIsAConfigError) {
  MatrixXd A(2, 2);
  A << 1.5, 0.0, 0.0, 0.5;
  const MatrixXd B = MatrixXd::Identity(2, 2), R = MatrixXd::Identity(2, 2);
  MatrixXd Q = MatrixXd::Zero(2, 2);
  Q(1, 1) = 1.0;  // the unstable mode costs nothing
  EXPECT_FALSE(gait::stability::is_detectable(A, Q));
  const std::string msg = message_of<gait::ConfigError>([&] { solve_dare(A, B, Q, R); });
  EXPECT_NE(msg.find("does not detect"), std::string::npos) << msg;
  EXPECT_THROW(solve_dare_by_iteration(A, B, Q, R), gait::ConfigError);
  Q(0, 0) = 1e-3;  // weighted, even lightly: fine
  EXPECT_TRUE(gait::stability::is_detectable(A, Q));
  EXPECT_NO_THROW(solve_dare(A, B, Q, R));
}

TEST(Dare, BadWeightsAndShapesAreRejected) {
  const MatrixXd A = MatrixXd::Identity(2, 2) * 1.2, B = MatrixXd::Identity(2, 1);
  const MatrixXd Q = MatrixXd::Identity(2, 2);
  EXPECT_THROW(solve_dare(A, B, Q, MatrixXd::Constant(1, 1, 0.0)), gait::ConfigError);   // R not > 0
  EXPECT_THROW(solve_dare(A, B, Q, MatrixXd::Constant(1, 1, -1.0)), gait::ConfigError);  // R not > 0
  MatrixXd Q_asym = Q;
  Q_asym(0, 1) = 0.5;
  EXPECT_THROW(solve_dare(A, B, Q_asym, MatrixXd::Identity(1, 1)), gait::ConfigError);
  // Cross term too large: [Q N; Nᵀ R] indefinite.
  EXPECT_THROW(solve_dare(A, B, Q, MatrixXd::Identity(1, 1), MatrixXd::Constant(2, 1, 2.0)), gait::ConfigError);
  EXPECT_THROW(solve_dare(A, MatrixXd::Identity(3, 1), Q, MatrixXd::Identity(1, 1)), std::invalid_argument);
  EXPECT_THROW(solve_dare(A, B, MatrixXd::Identity(3, 3), MatrixXd::Identity(1, 1)), std::invalid_argument);
}

TEST(Dare, GainConventionDrivesTheStateToZero) {
  // u = K x (β[k] = K δx[k], seed 001 eq. 85) with the closed loop A + B K.
  const Lqr s = make_system(Case{4, 2, 2.2, false, false, false, 31});
  const DareSolution sol = solve_dare(s.A, s.B, s.Q, s.R);
  const MatrixXd K_textbook = (s.R + s.B.transpose() * sol.P * s.B).inverse() * s.B.transpose() * sol.P * s.A;
  EXPECT_LT(relative_difference(sol.K, -K_textbook), 1e-12);
  VectorXd x = VectorXd::Ones(4);
  for (int k = 0; k < 200; ++k) x = s.A * x + s.B * (sol.K * x);
  EXPECT_LT(x.norm(), 1e-6);
}

}  // namespace
