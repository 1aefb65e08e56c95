// Newton's method for fixed points: quadratic convergence on a map with a known fixed point,
// damping far from it, sections (fixed coordinates), and failures reported rather than thrown.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "gait/stability/fixed_point.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using gait::stability::find_fixed_point;
using gait::stability::FixedPointOptions;
using gait::stability::FixedPointStatus;

// P(x) = x* + M e + ½ q(e), e = x − x*, q quadratic: x* is a fixed point and DP(x*) = M.
// M has an eigenvalue outside the unit circle: Newton does not need a stable fixed point.
struct QuadraticMap {
  VectorXd x_star = (VectorXd(3) << 0.3, -0.7, 1.1).finished();
  MatrixXd M = (MatrixXd(3, 3) << 1.4, 0.2, 0.0, -0.3, 0.5, 0.1, 0.2, 0.0, 0.8).finished();

  void operator()(const VectorXd& x, VectorXd& value, MatrixXd* jacobian) const {
    const VectorXd e = x - x_star;
    VectorXd q(3);
    q << std::sin(e[1]) * e[2], e[0] * e[0], e[0] * e[2] + e[1] * e[1];
    value = x_star + M * e + 0.5 * q;
    if (jacobian) {
      MatrixXd dq(3, 3);
      dq << 0.0, std::cos(e[1]) * e[2], std::sin(e[1]), 2 * e[0], 0.0, 0.0, e[2], 2 * e[1], e[0];
      *jacobian = M + 0.5 * dq;
    }
  }
};

TEST(FixedPoint, ConvergesQuadraticallyToTheKnownFixedPoint) {
  QuadraticMap map;
  const VectorXd x0 = map.x_star + VectorXd::Constant(3, 0.2);
  const auto report = find_fixed_point(map, x0);
  ASSERT_TRUE(report.converged()) << report.message;
  EXPECT_LT((report.x - map.x_star).norm(), 1e-12);
  EXPECT_LE(report.residual_norm, 1e-10);
  // Residual history: strictly decreasing, and r_{k+1} ≤ C r_k² once close (quadratic).
  ASSERT_GE(report.residual_history.size(), 3u);
  int quadratic_pairs = 0;
  for (std::size_t k = 0; k + 1 < report.residual_history.size(); ++k) {
    const double r = report.residual_history[k], r_next = report.residual_history[k + 1];
    EXPECT_LT(r_next, r);
    if (r < 1e-2 && r_next > 1e-14) {
      EXPECT_LT(r_next, 10.0 * r * r) << "step " << k;
      ++quadratic_pairs;
    }
  }
  EXPECT_GE(quadratic_pairs, 1);
  for (double lambda : report.step_lengths) EXPECT_EQ(lambda, 1.0);  // full steps near the root
  // The Jacobian at the solution is DP(x*) = M.
  EXPECT_LT((report.jacobian - map.M).norm(), 1e-10);
  EXPECT_EQ(report.iterations + 1, static_cast<int>(report.residual_history.size()));
}

TEST(FixedPoint, FiniteDifferenceJacobianConvergesToo) {
  QuadraticMap map;
  FixedPointOptions options;
  options.jacobian_source = gait::stability::JacobianSource::central_differences;
  const auto report = find_fixed_point(map, map.x_star + VectorXd::Constant(3, 0.2), options);
  ASSERT_TRUE(report.converged()) << report.message;
  EXPECT_LT((report.x - map.x_star).norm(), 1e-11);
  EXPECT_LT((report.jacobian - map.M).norm(), 1e-8);
  // Each Newton step costs 2n = 6 evaluations for the Jacobian plus at least one trial.
  EXPECT_GE(report.map_evaluations, 7 * report.iterations);
}

TEST(FixedPoint, LineSearchRescuesAFarStart) {
  // F(x) = P(x) − x = −atan(x − 2): undamped Newton diverges from |x − 2| > 1.39.
  auto map = [](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    value = x - (x.array() - 2.0).atan().matrix();
    if (jacobian) *jacobian = MatrixXd::Constant(1, 1, 1.0 - 1.0 / (1.0 + (x[0] - 2.0) * (x[0] - 2.0)));
  };
  const auto report = find_fixed_point(map, VectorXd::Constant(1, 12.0));
  ASSERT_TRUE(report.converged()) << report.message;
  EXPECT_NEAR(report.x[0], 2.0, 1e-10);
  double smallest = 1.0;
  for (double lambda : report.step_lengths) smallest = std::min(smallest, lambda);
  EXPECT_LT(smallest, 1.0);  // damping was needed
}

TEST(FixedPoint, NoFixedPointIsReportedNotThrown) {
  // P(x) = x + 1 + x²: P(x) − x ≥ 1 everywhere.
  auto map = [](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    value = x.array() + 1.0 + x.array().square();
    if (jacobian) *jacobian = MatrixXd::Constant(1, 1, 1.0 + 2.0 * x[0]);
  };
  gait::stability::FixedPointReport report;
  ASSERT_NO_THROW(report = find_fixed_point(map, VectorXd::Constant(1, 3.0)));
  EXPECT_FALSE(report.converged());
  EXPECT_NE(report.status, FixedPointStatus::non_finite_map);
  EXPECT_GE(report.residual_norm, 1.0 - 1e-12);
  EXPECT_TRUE(std::isfinite(report.x[0]));
  EXPECT_FALSE(report.message.empty());
}

TEST(FixedPoint, SingularJacobianIsReported) {
  // P(x) = x + 1 − x² has fixed points ±1, but I − DP = 2x vanishes at the start x = 0.
  auto map = [](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    value = x.array() + 1.0 - x.array().square();
    if (jacobian) *jacobian = MatrixXd::Constant(1, 1, 1.0 - 2.0 * x[0]);
  };
  const auto report = find_fixed_point(map, VectorXd::Zero(1));
  EXPECT_EQ(report.status, FixedPointStatus::singular_jacobian);
  EXPECT_EQ(report.iterations, 0);
  EXPECT_EQ(report.reciprocal_condition, 0.0);
  // Started off the degenerate point it finds a root.
  EXPECT_TRUE(find_fixed_point(map, VectorXd::Constant(1, 0.3)).converged());
}

TEST(FixedPoint, AffineMapWithUnitEigenvalueIsSingular) {
  // P(x) = A x + b with A having eigenvalue 1 and b outside range(I − A): no fixed point.
  auto map = [](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    MatrixXd A(2, 2);
    A << 1.0, 0.0, 0.3, 0.5;
    value = A * x + VectorXd::Unit(2, 0);
    if (jacobian) *jacobian = A;
  };
  const auto report = find_fixed_point(map, VectorXd::Zero(2));
  EXPECT_EQ(report.status, FixedPointStatus::singular_jacobian);
}

TEST(FixedPoint, SectionCoordinatesStayFixed) {
  // A map onto the section {x₂ = c}: P(x)₂ = c; the free coordinates (0, 1) have the fixed point
  // (0.5, −0.25) for every x₂ (the map depends on x₂ only through a factor that vanishes there).
  const double c = 0.7;
  auto map = [c](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    const double e0 = x[0] - 0.5, e1 = x[1] + 0.25;
    value.resize(3);
    value << 0.5 + 1.3 * e0 + 0.4 * e1 + e0 * e1 * (1 + x[2]), -0.25 - 0.2 * e0 + 0.6 * e1 + e0 * e0, c;
    if (jacobian) {
      jacobian->resize(3, 3);
      *jacobian << 1.3 + e1 * (1 + x[2]), 0.4 + e0 * (1 + x[2]), e0 * e1, -0.2 + 2 * e0, 0.6, 0.0, 0.0, 0.0, 0.0;
    }
  };
  FixedPointOptions options;
  options.free_coordinates = {0, 1};
  VectorXd x0(3);
  x0 << 0.8, 0.1, c;
  const auto on = find_fixed_point(map, x0, options);
  ASSERT_TRUE(on.converged()) << on.message;
  EXPECT_NEAR(on.x[0], 0.5, 1e-11);
  EXPECT_NEAR(on.x[1], -0.25, 1e-11);
  EXPECT_EQ(on.x[2], c);
  EXPECT_LT(on.full_residual_norm, 1e-10);
  // Started off the section, the fixed coordinate is not moved; the full residual shows the gap.
  x0[2] = 0.2;
  const auto off = find_fixed_point(map, x0, options);
  ASSERT_TRUE(off.converged()) << off.message;
  EXPECT_EQ(off.x[2], 0.2);
  EXPECT_NEAR(off.full_residual_norm, c - 0.2, 1e-10);
  // All coordinates free: the section coordinate's row of I − DP is (0, 0, 1), still solvable.
  options.free_coordinates.clear();
  const auto all = find_fixed_point(map, x0, options);
  ASSERT_TRUE(all.converged()) << all.message;
  EXPECT_NEAR(all.x[2], c, 1e-12);
}

TEST(FixedPoint, NonFiniteStartAndTrialPoints) {
  auto nan_map = [](const VectorXd& x, VectorXd& value, MatrixXd*) { value = VectorXd::Constant(x.size(), NAN); };
  EXPECT_EQ(find_fixed_point(nan_map, VectorXd::Zero(2)).status, FixedPointStatus::non_finite_map);
  // P(x) = x − log x is undefined (NaN) for x < 0; from x = 10 the full Newton step lands at
  // x ≈ −13, so the line search must back off to finite trial points on its way to x* = 1.
  auto log_map = [](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    value = x.array() - x.array().log();
    if (jacobian) *jacobian = MatrixXd::Constant(1, 1, 1.0 - 1.0 / x[0]);
  };
  const auto report = find_fixed_point(log_map, VectorXd::Constant(1, 10.0));
  ASSERT_TRUE(report.converged()) << report.message;
  EXPECT_LT(report.step_lengths.front(), 1.0);
  EXPECT_NEAR(report.x[0], 1.0, 1e-9);
}

TEST(FixedPoint, BadArgumentsThrowAndMapErrorsPropagate) {
  QuadraticMap map;
  FixedPointOptions options;
  options.free_coordinates = {0, 5};
  EXPECT_THROW(find_fixed_point(map, VectorXd::Zero(3), options), std::invalid_argument);
  options.free_coordinates = {1, 1};
  EXPECT_THROW(find_fixed_point(map, VectorXd::Zero(3), options), std::invalid_argument);
  auto wrong_size = [](const VectorXd&, VectorXd& value, MatrixXd*) { value = VectorXd::Zero(2); };
  EXPECT_THROW(find_fixed_point(wrong_size, VectorXd::Zero(3)), std::invalid_argument);
  auto failing = [](const VectorXd&, VectorXd&, MatrixXd*) { throw std::runtime_error("robot fell"); };
  EXPECT_THROW(find_fixed_point(failing, VectorXd::Zero(3)), std::runtime_error);
}

}  // namespace
