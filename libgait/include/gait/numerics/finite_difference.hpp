#pragma once
/// Finite-difference twins of analytic derivatives: every differentiable piece of gait (flows,
/// resets, guards, step maps, NLP functions) is checked against these in the tests and they are
/// offered to users as a fallback derivative mode.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <functional>

namespace gait::numerics {

/// Step used for component k: relative to |x_k| with an absolute floor, so that large and small
/// coordinates are perturbed comparably.
inline double fd_step(double x_k, double relative_step) {
  return relative_step * std::max(1.0, std::abs(x_k));
}

/// Central-difference Jacobian of f: R^n -> R^m at x, J(i,k) = (f(x + h e_k) - f(x - h e_k))_i / 2h.
/// f writes its value into the second argument (pre-sized to m). Truncation error O(h^2).
/// Costs 2n evaluations of f.
inline Eigen::MatrixXd central_difference_jacobian(
    const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
    Eigen::Index m, double relative_step = 1e-6) {
  Eigen::MatrixXd jacobian(m, x.size());
  Eigen::VectorXd x_shifted = x, f_plus(m), f_minus(m);
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    const double h = fd_step(x[k], relative_step);
    x_shifted[k] = x[k] + h;
    f(x_shifted, f_plus);
    x_shifted[k] = x[k] - h;
    f(x_shifted, f_minus);
    x_shifted[k] = x[k];
    jacobian.col(k) = (f_plus - f_minus) / (2.0 * h);
  }
  return jacobian;
}

/// Forward-difference Jacobian, J(:,k) = (f(x + h e_k) - f(x)) / h, given f(x) already evaluated.
/// Costs n evaluations of f; truncation error O(h).
inline Eigen::MatrixXd forward_difference_jacobian(
    const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
    const Eigen::VectorXd& f_at_x, double relative_step = 1e-7) {
  const Eigen::Index m = f_at_x.size();
  Eigen::MatrixXd jacobian(m, x.size());
  Eigen::VectorXd x_shifted = x, f_plus(m);
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    const double h = fd_step(x[k], relative_step);
    x_shifted[k] = x[k] + h;
    f(x_shifted, f_plus);
    x_shifted[k] = x[k];
    jacobian.col(k) = (f_plus - f_at_x) / h;
  }
  return jacobian;
}

/// Largest entry-wise relative error between an analytic and a reference matrix, counting only
/// entries whose magnitude exceeds `negligible` (relative to the largest reference entry):
/// max |A_ij - R_ij| / max(|R_ij|, negligible * max|R|).
inline double max_relative_error(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& reference,
                                 double negligible = 1e-8) {
  const double scale = std::max(reference.cwiseAbs().maxCoeff(), 1e-300);
  double worst = 0.0;
  for (Eigen::Index i = 0; i < reference.rows(); ++i)
    for (Eigen::Index j = 0; j < reference.cols(); ++j) {
      const double denom = std::max(std::abs(reference(i, j)), negligible * scale);
      worst = std::max(worst, std::abs(analytic(i, j) - reference(i, j)) / denom);
    }
  return worst;
}

}  // namespace gait::numerics
