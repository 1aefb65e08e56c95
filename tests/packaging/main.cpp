// Uses the installed headers and library; prints the version it was built against.
#include <gait/numerics/finite_difference.hpp>
#include <gait/version.hpp>

#include <cmath>
#include <cstdio>

int main() {
  Eigen::VectorXd x(1);
  x << 0.5;
  auto square = [](const Eigen::VectorXd& v, Eigen::VectorXd& out) { out.resize(1); out[0] = v[0] * v[0]; };
  const auto jacobian = gait::numerics::central_difference_jacobian(square, x, 1);
  std::printf("gait %s d(x^2)/dx at 0.5 = %.6f\n", gait::kVersion, jacobian(0, 0));
  return std::abs(jacobian(0, 0) - 1.0) < 1e-6 ? 0 : 1;
}
