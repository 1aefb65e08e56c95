#include "gait/stability/fixed_point.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "gait/numerics/finite_difference.hpp"

namespace gait::stability {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

std::vector<Index> free_set(const FixedPointOptions& options, Index n) {
  if (options.free_coordinates.empty()) {
    std::vector<Index> all(n);
    for (Index i = 0; i < n; ++i) all[i] = i;
    return all;
  }
  std::vector<Index> free = options.free_coordinates;
  std::vector<Index> sorted = free;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < sorted.size(); ++k) {
    if (sorted[k] < 0 || sorted[k] >= n)
      throw std::invalid_argument("find_fixed_point: free coordinate " + std::to_string(sorted[k]) +
                                  " out of range 0.." + std::to_string(n - 1));
    if (k > 0 && sorted[k] == sorted[k - 1])
      throw std::invalid_argument("find_fixed_point: free coordinate " + std::to_string(sorted[k]) + " repeated");
  }
  return free;
}

class Solver {
 public:
  Solver(const FixedPointMap& map, const FixedPointOptions& options, Index n)
      : map_(map), options_(options), n_(n), free_(free_set(options, n)) {}

  // P(x), checked for size; counts the evaluation.
  VectorXd value(const VectorXd& x, MatrixXd* jacobian = nullptr) {
    VectorXd out(n_);
    map_(x, out, jacobian);
    ++evaluations_;
    if (out.size() != n_)
      throw std::invalid_argument("find_fixed_point: the map returned " + std::to_string(out.size()) +
                                  " values for a point of size " + std::to_string(n_));
    if (jacobian && (jacobian->rows() != n_ || jacobian->cols() != n_))
      throw std::invalid_argument("find_fixed_point: the map returned a " + std::to_string(jacobian->rows()) + " x " +
                                  std::to_string(jacobian->cols()) + " Jacobian, expected " + std::to_string(n_) +
                                  " x " + std::to_string(n_));
    return out;
  }

  MatrixXd jacobian(const VectorXd& x) {
    if (options_.jacobian_source == JacobianSource::provided) {
      MatrixXd j(n_, n_);
      value(x, &j);
      return j;
    }
    auto f = [this](const VectorXd& y, VectorXd& out) { out = value(y); };
    return numerics::central_difference_jacobian(f, x, n_, options_.fd_relative_step);
  }

  VectorXd free_residual(const VectorXd& x, const VectorXd& px) const {
    VectorXd r(free_.size());
    for (std::size_t k = 0; k < free_.size(); ++k) r[k] = px[free_[k]] - x[free_[k]];
    return r;
  }

  MatrixXd free_block(const MatrixXd& j) const {
    const Index m = static_cast<Index>(free_.size());
    MatrixXd b(m, m);
    for (Index a = 0; a < m; ++a)
      for (Index c = 0; c < m; ++c) b(a, c) = j(free_[a], free_[c]);
    return b;
  }

  VectorXd step(const VectorXd& x, const VectorXd& delta, double lambda) const {
    VectorXd y = x;
    for (std::size_t k = 0; k < free_.size(); ++k) y[free_[k]] += lambda * delta[k];
    return y;
  }

  int evaluations() const { return evaluations_; }

 private:
  const FixedPointMap& map_;
  const FixedPointOptions& options_;
  Index n_;
  std::vector<Index> free_;
  int evaluations_ = 0;
};

}  // namespace

std::string to_string(FixedPointStatus status) {
  switch (status) {
    case FixedPointStatus::converged: return "converged";
    case FixedPointStatus::singular_jacobian: return "singular_jacobian";
    case FixedPointStatus::no_decrease: return "no_decrease";
    case FixedPointStatus::iterations_exhausted: return "iterations_exhausted";
    case FixedPointStatus::non_finite_map: return "non_finite_map";
  }
  return "unknown";
}

FixedPointReport find_fixed_point(const FixedPointMap& map, const VectorXd& x0, const FixedPointOptions& options) {
  const Index n = x0.size();
  if (n < 1) throw std::invalid_argument("find_fixed_point: empty initial point");
  if (!x0.allFinite()) throw std::invalid_argument("find_fixed_point: the initial point is not finite");
  if (!(options.tolerance > 0.0) || options.max_iterations < 0 || !(options.min_step > 0.0) ||
      !(options.min_step <= 1.0) || !(options.armijo >= 0.0 && options.armijo < 1.0) ||
      !(options.fd_relative_step > 0.0) || !(options.singular_tolerance >= 0.0))
    throw std::invalid_argument("find_fixed_point: options out of range");
  if (!map) throw std::invalid_argument("find_fixed_point: no map given");

  Solver solver(map, options, n);
  FixedPointReport report;
  report.x = x0;
  report.map_value = solver.value(report.x);
  auto finalise = [&](FixedPointStatus status, const std::string& why) {
    report.status = status;
    report.full_residual_norm = (report.map_value - report.x).norm();
    report.map_evaluations = solver.evaluations();
    std::ostringstream msg;
    msg << to_string(status) << " after " << report.iterations << " Newton steps, residual " << report.residual_norm;
    if (!why.empty()) msg << ": " << why;
    report.message = msg.str();
    return report;
  };
  if (!report.map_value.allFinite()) {
    report.residual_norm = std::numeric_limits<double>::quiet_NaN();
    return finalise(FixedPointStatus::non_finite_map, "P(x0) is not finite");
  }
  VectorXd residual = solver.free_residual(report.x, report.map_value);
  report.residual_norm = residual.norm();
  report.residual_history.push_back(report.residual_norm);

  while (true) {
    if (report.residual_norm <= options.tolerance) {
      if (options.jacobian_at_solution) report.jacobian = solver.jacobian(report.x);
      return finalise(FixedPointStatus::converged, "");
    }
    if (report.iterations >= options.max_iterations)
      return finalise(FixedPointStatus::iterations_exhausted, "");

    report.jacobian = solver.jacobian(report.x);
    const Index m = residual.size();
    const MatrixXd newton_matrix = MatrixXd::Identity(m, m) - solver.free_block(report.jacobian);
    if (!newton_matrix.allFinite()) return finalise(FixedPointStatus::singular_jacobian, "the Jacobian is not finite");
    Eigen::JacobiSVD<MatrixXd> svd(newton_matrix, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const auto& sigma = svd.singularValues();
    report.reciprocal_condition = sigma[0] > 0.0 ? sigma[m - 1] / sigma[0] : 0.0;
    if (report.reciprocal_condition <= options.singular_tolerance) {
      std::ostringstream why;
      why << "I - DP is singular (reciprocal condition " << report.reciprocal_condition << ")";
      return finalise(FixedPointStatus::singular_jacobian, why.str());
    }
    const VectorXd delta = svd.solve(residual);

    double lambda = 1.0;
    bool accepted = false;
    while (lambda >= options.min_step) {
      const VectorXd trial = solver.step(report.x, delta, lambda);
      const VectorXd trial_value = solver.value(trial);
      if (trial_value.allFinite()) {
        const VectorXd trial_residual = solver.free_residual(trial, trial_value);
        const double trial_norm = trial_residual.norm();
        if (trial_norm <= (1.0 - options.armijo * lambda) * report.residual_norm) {
          report.x = trial;
          report.map_value = trial_value;
          residual = trial_residual;
          report.residual_norm = trial_norm;
          accepted = true;
          break;
        }
      }
      lambda *= 0.5;
    }
    if (!accepted) {
      std::ostringstream why;
      why << "no step length down to " << options.min_step << " decreases the residual";
      return finalise(FixedPointStatus::no_decrease, why.str());
    }
    ++report.iterations;
    report.step_lengths.push_back(lambda);
    report.residual_history.push_back(report.residual_norm);
  }
}

}  // namespace gait::stability
