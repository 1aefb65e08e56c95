#include <gtest/gtest.h>

#include <cmath>

#include "gait/numerics/finite_difference.hpp"

namespace {

// f(x) = (sin x0 * x1, exp(x1) + x0^3): Jacobian known in closed form.
void trig_exp(const Eigen::VectorXd& x, Eigen::VectorXd& out) {
  out.resize(2);
  out << std::sin(x[0]) * x[1], std::exp(x[1]) + x[0] * x[0] * x[0];
}

Eigen::MatrixXd trig_exp_jacobian(const Eigen::VectorXd& x) {
  Eigen::MatrixXd j(2, 2);
  j << std::cos(x[0]) * x[1], std::sin(x[0]), 3 * x[0] * x[0], std::exp(x[1]);
  return j;
}

TEST(FiniteDifference, CentralMatchesClosedFormToSecondOrder) {
  Eigen::VectorXd x(2);
  x << 0.7, -1.3;
  const auto exact = trig_exp_jacobian(x);
  const auto fd = gait::numerics::central_difference_jacobian(trig_exp, x, 2);
  EXPECT_LT(gait::numerics::max_relative_error(fd, exact), 1e-8);
}

TEST(FiniteDifference, ForwardIsFirstOrder) {
  Eigen::VectorXd x(2), fx;
  x << 0.7, -1.3;
  trig_exp(x, fx);
  const auto exact = trig_exp_jacobian(x);
  const double err_coarse = (gait::numerics::forward_difference_jacobian(trig_exp, x, fx, 1e-3) - exact).norm();
  const double err_fine = (gait::numerics::forward_difference_jacobian(trig_exp, x, fx, 1e-4) - exact).norm();
  // Ten times smaller step, about ten times smaller error: first order.
  EXPECT_GT(err_coarse / err_fine, 5.0);
  EXPECT_LT(err_coarse / err_fine, 20.0);
}

TEST(FiniteDifference, RelativeErrorIgnoresNegligibleEntries) {
  Eigen::MatrixXd a(1, 2), r(1, 2);
  r << 1.0, 1e-12;
  a << 1.0 + 1e-7, 2e-12;  // the tiny entry is off by 100 % but is negligible
  EXPECT_NEAR(gait::numerics::max_relative_error(a, r, 1e-3), 1e-7, 1e-9);
  EXPECT_GT(gait::numerics::max_relative_error(a, r, 1e-14), 0.5);
}

}  // namespace
