// Bézier virtual-constraint polynomials: checked against an independent de Casteljau evaluation,
// finite differences in s, α and q, the Bernstein identities and the hybrid-invariance algebra.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <random>

#include "gait/control/bezier.hpp"
#include "gait/numerics/finite_difference.hpp"

namespace {

using gait::control::Bezier;
using gait::control::CorrectionOptions;
using gait::control::CorrectionPolynomial;
using gait::control::LinearPhase;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
using ADVector = Eigen::Matrix<AD, Eigen::Dynamic, 1>;
using ADMatrix = Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic>;

MatrixXd random_coefficients(Eigen::Index outputs, int degree, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatrixXd a(outputs, degree + 1);
  for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = u(rng);
  return a;
}

// de Casteljau's algorithm: repeated linear interpolation, no Bernstein basis involved.
VectorXd de_casteljau(const MatrixXd& alpha, double s) {
  MatrixXd work = alpha;
  for (Eigen::Index level = alpha.cols() - 1; level > 0; --level)
    for (Eigen::Index k = 0; k < level; ++k) work.col(k) = (1 - s) * work.col(k) + s * work.col(k + 1);
  return work.col(0);
}

const double kSamples[] = {-0.2, 0.0, 0.13, 0.5, 0.77, 1.0, 1.1};

TEST(Bernstein, PartitionOfUnityAndDerivativesSumToZero) {
  for (int degree = 0; degree <= 12; ++degree)
    for (double s : kSamples) {
      EXPECT_NEAR(gait::control::bernstein_basis(degree, s).sum(), 1.0, 1e-13) << degree << " " << s;
      for (int order = 1; order <= 3; ++order)
        EXPECT_NEAR(gait::control::bernstein_basis_derivative(degree, s, order).sum(), 0.0, 1e-9)
            << degree << " " << s << " " << order;
    }
}

TEST(Bernstein, NonNegativeOnUnitInterval) {
  for (int degree = 0; degree <= 8; ++degree)
    for (double s = 0; s <= 1.0; s += 0.05)
      EXPECT_GE(gait::control::bernstein_basis(degree, s).minCoeff(), 0.0);
}

TEST(Bernstein, DerivativesMatchFiniteDifferences) {
  for (int degree = 1; degree <= 9; ++degree)
    for (double s : kSamples)
      for (int order = 1; order <= 3; ++order) {
        const double h = 1e-5;
        const VectorXd fd = (gait::control::bernstein_basis_derivative(degree, s + h, order - 1) -
                             gait::control::bernstein_basis_derivative(degree, s - h, order - 1)) /
                            (2 * h);
        const VectorXd exact = gait::control::bernstein_basis_derivative(degree, s, order);
        EXPECT_LT((fd - exact).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, exact.cwiseAbs().maxCoeff()))
            << "degree " << degree << " s " << s << " order " << order;
      }
}

TEST(Bernstein, DerivativeBeyondDegreeIsZero) {
  EXPECT_EQ(gait::control::bernstein_basis_derivative(3, 0.4, 4).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_THROW(gait::control::bernstein_basis(-1, 0.3), std::invalid_argument);
}

TEST(Bezier, AgreesWithDeCasteljau) {
  for (int degree : {0, 1, 3, 5, 6, 10}) {
    const MatrixXd alpha = random_coefficients(4, degree, 11 + degree);
    const Bezier<double> curve(alpha);
    for (double s : kSamples) EXPECT_LT((curve.value(s) - de_casteljau(alpha, s)).norm(), 1e-13);
  }
}

TEST(Bezier, EndpointInterpolation) {
  const int m = 5;
  const MatrixXd a = random_coefficients(3, m, 3);
  const Bezier<double> curve(a);
  EXPECT_LT((curve.value(0.0) - a.col(0)).norm(), 1e-15);
  EXPECT_LT((curve.value(1.0) - a.col(m)).norm(), 1e-15);
  EXPECT_LT((curve.d_ds(0.0) - m * (a.col(1) - a.col(0))).norm(), 1e-13);
  EXPECT_LT((curve.d_ds(1.0) - m * (a.col(m) - a.col(m - 1))).norm(), 1e-13);
  EXPECT_LT((curve.d2_ds2(0.0) - m * (m - 1) * (a.col(2) - 2 * a.col(1) + a.col(0))).norm(), 1e-12);
}

TEST(Bezier, DerivativesMatchFiniteDifferencesInS) {
  const Bezier<double> curve(random_coefficients(3, 6, 5));
  for (double s : kSamples) {
    const double h = 1e-6;
    const VectorXd d1 = (curve.value(s + h) - curve.value(s - h)) / (2 * h);
    const VectorXd d2 = (curve.d_ds(s + h) - curve.d_ds(s - h)) / (2 * h);
    EXPECT_LT(gait::numerics::max_relative_error(curve.d_ds(s), d1), 1e-7) << s;
    EXPECT_LT(gait::numerics::max_relative_error(curve.d2_ds2(s), d2), 1e-7) << s;
  }
}

TEST(Bezier, DerivativeCurveIsTheDerivative) {
  const Bezier<double> curve(random_coefficients(2, 7, 8));
  const Bezier<double> derivative = curve.derivative_curve();
  EXPECT_EQ(derivative.degree(), 6);
  for (double s : kSamples) EXPECT_LT((derivative.value(s) - curve.d_ds(s)).norm(), 1e-12);
}

TEST(Bezier, CoefficientJacobianMatchesFiniteDifferences) {
  const int m = 5;
  const Eigen::Index p = 3;
  const MatrixXd alpha = random_coefficients(p, m, 21);
  for (double s : {0.0, 0.31, 0.9})
    for (int order = 0; order <= 2; ++order) {
      auto f = [&](const VectorXd& flat, VectorXd& out) {
        out = Bezier<double>(Eigen::Map<const MatrixXd>(flat.data(), p, m + 1)).derivative(s, order);
      };
      const VectorXd flat = Eigen::Map<const VectorXd>(alpha.data(), alpha.size());
      const MatrixXd fd = gait::numerics::central_difference_jacobian(f, flat, p);
      EXPECT_LT(gait::numerics::max_relative_error(Bezier<double>(alpha).coefficient_jacobian(s, order), fd), 1e-7)
          << "s " << s << " order " << order;
    }
}

TEST(Bezier, DegreeElevationPreservesTheCurve) {
  const Bezier<double> curve(random_coefficients(3, 5, 2));
  for (int times : {1, 2, 4}) {
    const Bezier<double> elevated = curve.elevated(times);
    EXPECT_EQ(elevated.degree(), 5 + times);
    for (double s : kSamples) {
      EXPECT_LT((elevated.value(s) - curve.value(s)).norm(), 1e-13) << times << " " << s;
      EXPECT_LT((elevated.d_ds(s) - curve.d_ds(s)).norm(), 1e-11) << times << " " << s;
    }
  }
}

// A three-output constraint on a five-coordinate configuration with θ = cᵀq + θ₀.
struct PhaseFixture {
  LinearPhase<double> phase;
  Bezier<double> curve{random_coefficients(3, 5, 17)};
  PhaseFixture() {
    phase.c = VectorXd(5);
    phase.c << -1.0, 0.0, 0.0, 0.0, -1.0;  // θ = π − q0 − q4, the seed's stance phase form
    phase.offset = M_PI;
    phase.theta_plus = 1.2;
    phase.theta_minus = 2.0;
  }
};

TEST(PhaseChainRule, JacobianInQMatchesFiniteDifferences) {
  PhaseFixture fx;
  VectorXd q(5), qdot = VectorXd::Zero(5);
  q << 1.5, 0.2, -0.3, 0.1, 0.25;
  const auto e = gait::control::evaluate_on_phase(fx.curve, fx.phase, q, qdot);
  auto f = [&](const VectorXd& x, VectorXd& out) { out = fx.curve.value(fx.phase.s(x)); };
  const MatrixXd fd = gait::numerics::central_difference_jacobian(f, q, 3);
  EXPECT_LT(gait::numerics::max_relative_error(e.jacobian_q, fd), 1e-7);
}

TEST(PhaseChainRule, TimeDerivativesMatchFiniteDifferencesAlongATrajectory) {
  PhaseFixture fx;
  VectorXd q0(5), v(5), a(5);
  q0 << 1.5, 0.2, -0.3, 0.1, 0.25;
  v << -0.8, 0.4, 1.1, -0.3, 0.6;
  a << 2.0, -1.0, 0.3, 0.7, -1.5;
  auto q_at = [&](double t) { return VectorXd(q0 + v * t + 0.5 * a * t * t); };
  auto h_at = [&](double t) { return fx.curve.value(fx.phase.s(q_at(t))); };
  const auto e = gait::control::evaluate_on_phase(fx.curve, fx.phase, q0, v);
  const double dt = 1e-4;
  const VectorXd rate_fd = (h_at(dt / 10) - h_at(-dt / 10)) / (2 * dt / 10);
  const VectorXd accel_fd = (h_at(dt) - 2 * h_at(0) + h_at(-dt)) / (dt * dt);
  EXPECT_LT(gait::numerics::max_relative_error(e.rate, rate_fd), 1e-7);
  EXPECT_LT(gait::numerics::max_relative_error(e.second_time_derivative(a), accel_fd), 1e-5);
  // The velocity term alone: zero acceleration.
  const VectorXd accel_fd_free = (fx.curve.value(fx.phase.s(q0 + v * dt)) - 2 * h_at(0) +
                                  fx.curve.value(fx.phase.s(q0 - v * dt))) / (dt * dt);
  EXPECT_LT(gait::numerics::max_relative_error(e.velocity_term, accel_fd_free), 1e-5);
}

TEST(PhaseChainRule, EmptyPhaseRangeThrows) {
  PhaseFixture fx;
  fx.phase.theta_minus = fx.phase.theta_plus;
  EXPECT_THROW(fx.phase.s(VectorXd::Zero(5)), std::invalid_argument);
  EXPECT_THROW(fx.phase.s(VectorXd::Zero(4)), std::invalid_argument);
}

TEST(HybridInvariance, LeadingCoefficientsZeroTheOutputAndItsRate) {
  PhaseFixture fx;
  // Controlled variables H q = (q1, q2, q3); a post-transition state with θ(q⁺) = θ⁺.
  MatrixXd H = MatrixXd::Zero(3, 5);
  H(0, 1) = H(1, 2) = H(2, 3) = 1.0;
  VectorXd q_plus(5), qdot_plus(5);
  q_plus << 0.0, 0.4, -0.2, 0.3, 0.0;
  q_plus[0] = M_PI - fx.phase.theta_plus - q_plus[4];  // puts θ(q⁺) at θ⁺ exactly
  qdot_plus << -1.3, 0.5, 0.9, -0.4, 0.2;
  const double theta_dot_plus = fx.phase.c.dot(qdot_plus);
  const int m = fx.curve.degree();
  const auto lead = gait::control::leading_coefficients_from_transition<double>(
      H * q_plus, H * qdot_plus, fx.phase.theta_plus, fx.phase.theta_minus, theta_dot_plus, m);
  MatrixXd alpha = fx.curve.coefficients();
  alpha.col(0) = lead.alpha0;
  alpha.col(1) = lead.alpha1;
  const auto e = gait::control::evaluate_on_phase(Bezier<double>(alpha), fx.phase, q_plus, qdot_plus);
  EXPECT_NEAR(e.s, 0.0, 1e-14);
  EXPECT_LT((H * q_plus - e.value).norm(), 1e-14);
  EXPECT_LT((H * qdot_plus - e.rate).norm(), 1e-13);

  const auto back = gait::control::transition_state_from_leading_coefficients<double>(
      lead.alpha0, lead.alpha1, fx.phase.theta_plus, fx.phase.theta_minus, theta_dot_plus, m);
  EXPECT_LT((back.value - H * q_plus).norm(), 1e-14);
  EXPECT_LT((back.velocity - H * qdot_plus).norm(), 1e-13);
  EXPECT_THROW(gait::control::leading_coefficients_from_transition<double>(
                   H * q_plus, H * qdot_plus, 1.0, 2.0, 0.0, m),
               std::invalid_argument);
}

TEST(CorrectionPolynomial, CancelsErrorAndSlopeAtStartAndVanishesFromBlend) {
  VectorXd e0(3), de0(3);
  e0 << 0.05, -0.02, 0.1;
  de0 << -0.4, 0.3, 0.8;
  for (int degree : {3, 4, 6}) {
    CorrectionOptions options;
    options.degree = degree;
    const CorrectionPolynomial<double> hc(e0, de0, options);
    EXPECT_LT((hc.value(0.0) - e0).norm(), 1e-15);
    EXPECT_LT((hc.d_ds(0.0) - de0).norm(), 1e-13);
    for (double s : {0.5, 0.6, 0.99, 1.0}) EXPECT_EQ(hc.value(s).norm(), 0.0);
    // Left limits at s_blend: value and the first D-2 derivatives vanish like ε^(D-1-r), so ten
    // times closer to s_blend they are 10^(D-1-r) times smaller (C^(D-2) joint with zero).
    for (int order = 0; order <= hc.smoothness_order(); ++order) {
      const double eps = 1e-3;
      const double ratio = hc.derivative(0.5 - eps, order).norm() / hc.derivative(0.5 - eps / 10, order).norm();
      const double expected = std::pow(10.0, degree - 1 - order);
      EXPECT_GT(ratio, 0.8 * expected) << "degree " << degree << " order " << order;
      EXPECT_LT(ratio, 1.25 * expected) << "degree " << degree << " order " << order;
    }
    // Derivatives vs finite differences inside the blending interval.
    for (double s : {0.05, 0.2, 0.41}) {
      const double h = 1e-6;
      EXPECT_LT(gait::numerics::max_relative_error(hc.d_ds(s), (hc.value(s + h) - hc.value(s - h)) / (2 * h)), 1e-6);
      EXPECT_LT(gait::numerics::max_relative_error(hc.d2_ds2(s), (hc.d_ds(s + h) - hc.d_ds(s - h)) / (2 * h)), 1e-6);
    }
  }
  CorrectionOptions bad;
  bad.degree = 2;
  EXPECT_THROW(CorrectionPolynomial<double>(e0, de0, bad), std::invalid_argument);
}

TEST(CorrectionPolynomial, CorrectedOutputStartsAtZeroWithZeroRate) {
  PhaseFixture fx;
  MatrixXd H = MatrixXd::Zero(3, 5);
  H(0, 1) = H(1, 2) = H(2, 3) = 1.0;
  VectorXd q_plus(5), qdot_plus(5);
  q_plus << 0.0, 0.4, -0.2, 0.3, 0.0;
  q_plus[0] = M_PI - fx.phase.theta_plus - q_plus[4];
  qdot_plus << -1.3, 0.5, 0.9, -0.4, 0.2;
  const auto nominal = gait::control::evaluate_on_phase(fx.curve, fx.phase, q_plus, qdot_plus);
  const VectorXd error = H * q_plus - nominal.value, error_rate = H * qdot_plus - nominal.rate;
  const auto hc = CorrectionPolynomial<double>::from_rate(error, error_rate, nominal.s_dot);
  // Corrected output y_c(t) = H q(t) − h_d(s) − h_c(s) along q(t) = q⁺ + q̇⁺ t.
  auto y_c = [&](double t) {
    const VectorXd q = q_plus + qdot_plus * t;
    const double s = fx.phase.s(q);
    return VectorXd(H * q - fx.curve.value(s) - hc.value(s));
  };
  const double dt = 1e-6;
  EXPECT_LT(y_c(0).norm(), 1e-14);
  EXPECT_LT(((y_c(dt) - y_c(-dt)) / (2 * dt)).norm(), 1e-8);
  EXPECT_GT(error.norm(), 0.1);  // the correction had real work to do
}

// ---- Automatic differentiation: the same templates with AutoDiffScalar agree with the
// analytic derivatives computed in double.

ADMatrix seed_coefficients(const MatrixXd& alpha) {
  ADMatrix a(alpha.rows(), alpha.cols());
  for (Eigen::Index i = 0; i < alpha.size(); ++i)
    a.data()[i] = AD(alpha.data()[i], alpha.size(), i);  // derivative index = column-major position
  return a;
}

TEST(BezierAutoDiff, DerivativeInSAgreesWithAnalytic) {
  const MatrixXd alpha = random_coefficients(3, 5, 4);
  const Bezier<AD> curve(alpha.cast<AD>());
  const Bezier<double> reference(alpha);
  for (double s : kSamples) {
    const AD s_ad(s, 1, 0);
    const ADVector h = curve.value(s_ad);
    const ADVector hp = curve.d_ds(s_ad);
    for (Eigen::Index i = 0; i < 3; ++i) {
      EXPECT_NEAR(h[i].value(), reference.value(s)[i], 1e-14);
      EXPECT_NEAR(h[i].derivatives()[0], reference.d_ds(s)[i], 1e-12);
      EXPECT_NEAR(hp[i].derivatives()[0], reference.d2_ds2(s)[i], 1e-11);
    }
  }
}

TEST(BezierAutoDiff, DerivativeInCoefficientsAgreesWithBasis) {
  const MatrixXd alpha = random_coefficients(2, 6, 9);
  const Bezier<AD> curve(seed_coefficients(alpha));
  const double s = 0.37;
  const ADVector h = curve.d_ds(AD(s));
  const MatrixXd expected = Bezier<double>(alpha).coefficient_jacobian(s, 1);
  for (Eigen::Index i = 0; i < 2; ++i) {
    ASSERT_EQ(h[i].derivatives().size(), alpha.size());
    EXPECT_LT((h[i].derivatives().transpose() - expected.row(i)).norm(), 1e-12);
  }
}

TEST(BezierAutoDiff, ChainRuleThroughPhaseAgrees) {
  PhaseFixture fx;
  VectorXd q(5), qdot(5);
  q << 1.5, 0.2, -0.3, 0.1, 0.25;
  qdot << -0.8, 0.4, 1.1, -0.3, 0.6;
  const auto reference = gait::control::evaluate_on_phase(fx.curve, fx.phase, q, qdot);
  LinearPhase<AD> phase;
  phase.c = fx.phase.c.cast<AD>();
  phase.offset = AD(fx.phase.offset);
  phase.theta_plus = AD(fx.phase.theta_plus);
  phase.theta_minus = AD(fx.phase.theta_minus);
  ADVector q_ad(5);
  for (int k = 0; k < 5; ++k) q_ad[k] = AD(q[k], 5, k);
  const Bezier<AD> curve(fx.curve.coefficients().cast<AD>());
  const auto e = gait::control::evaluate_on_phase(curve, phase, q_ad, ADVector(qdot.cast<AD>()));
  for (Eigen::Index i = 0; i < 3; ++i) {
    EXPECT_NEAR(e.value[i].value(), reference.value[i], 1e-14);
    EXPECT_LT((e.value[i].derivatives().transpose() - reference.jacobian_q.row(i)).norm(), 1e-12);
  }
}

TEST(BezierAutoDiff, LeadingCoefficientsDifferentiateInPhaseRate) {
  VectorXd y(2), yd(2);
  y << 0.3, -0.1;
  yd << 1.2, 0.4;
  const double theta_dot = 0.9;
  auto alpha1 = [&](double td) {
    return gait::control::leading_coefficients_from_transition<double>(y, yd, 0.1, 0.8, td, 5).alpha1;
  };
  const auto lead = gait::control::leading_coefficients_from_transition<AD>(
      y.cast<AD>(), yd.cast<AD>(), AD(0.1), AD(0.8), AD(theta_dot, 1, 0), 5);
  const double h = 1e-6;
  const VectorXd fd = (alpha1(theta_dot + h) - alpha1(theta_dot - h)) / (2 * h);
  for (Eigen::Index i = 0; i < 2; ++i) EXPECT_NEAR(lead.alpha1[i].derivatives()[0], fd[i], 1e-7);
}

TEST(BezierAutoDiff, CorrectionPolynomialDifferentiatesInTheError) {
  VectorXd e0(2), de0(2);
  e0 << 0.05, -0.02;
  de0 << -0.4, 0.3;
  ADVector e_ad(2), de_ad(2);
  for (int k = 0; k < 2; ++k) {
    e_ad[k] = AD(e0[k], 4, k);
    de_ad[k] = AD(de0[k], 4, 2 + k);
  }
  const CorrectionPolynomial<AD> hc(e_ad, de_ad);
  const double s = 0.2;
  const ADVector v = hc.value(AD(s));
  auto f = [&](const VectorXd& x, VectorXd& out) {
    out = CorrectionPolynomial<double>(x.head(2), x.tail(2)).value(s);
  };
  VectorXd x(4);
  x << e0, de0;
  const MatrixXd fd = gait::numerics::central_difference_jacobian(f, x, 2);
  for (Eigen::Index i = 0; i < 2; ++i) EXPECT_LT((v[i].derivatives().transpose() - fd.row(i)).norm(), 1e-8);
}

}  // namespace
