#include "gait/opt/solve_session.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace gait::opt {

namespace {
EvaluatorOptions evaluator_options(const SolverOptions& options) {
  EvaluatorOptions result;
  result.derivatives = options.derivatives;
  result.relative_step = options.finite_difference_step;
  result.feasibility_tolerance = options.constraint_tolerance;
  return result;
}

bool all_finite(const double* values, Eigen::Index size) {
  for (Eigen::Index i = 0; i < size; ++i)
    if (!std::isfinite(values[i])) return false;
  return true;
}
}  // namespace

SolveSession::SolveSession(const Problem& problem, const SolverOptions& options)
    : problem_(problem),
      options_(options),
      evaluator_(problem, evaluator_options(options)),
      x_scaling_(problem.variable_scaling()),
      g_scaling_(problem.constraint_scaling()),
      x_(problem.num_variables()),
      start_(std::chrono::steady_clock::now()) {
  if (options.max_iterations < 0) throw ConfigError("solver option max_iterations must be >= 0");
  if (!(options.max_wall_time > 0.0)) throw ConfigError("solver option max_wall_time must be > 0 seconds");
  if (!(options.tolerance > 0.0) || !(options.constraint_tolerance > 0.0))
    throw ConfigError("solver options tolerance and constraint_tolerance must be > 0");
  z_initial_ = problem.initial_point().cwiseQuotient(x_scaling_);
  z_lower_ = problem.variable_lower().cwiseQuotient(x_scaling_);
  z_upper_ = problem.variable_upper().cwiseQuotient(x_scaling_);
  g_lower_ = problem.constraint_lower().cwiseQuotient(g_scaling_);
  g_upper_ = problem.constraint_upper().cwiseQuotient(g_scaling_);
  const auto& structure = problem.jacobian_structure();
  jacobian_factor_.reserve(structure.size());
  for (const auto& entry : structure) jacobian_factor_.push_back(x_scaling_[entry.col] / g_scaling_[entry.row]);
}

const Eigen::VectorXd& SolveSession::to_x(const double* z) {
  x_ = Eigen::Map<const Eigen::VectorXd>(z, num_variables()).cwiseProduct(x_scaling_);
  return x_;
}

template <class Body>
bool SolveSession::guarded(const char* what, Body&& body) {
  if (stop_reason_ == StopReason::evaluation_error) return false;
  try {
    return body();
  } catch (const std::exception& error) {
    exception_ = std::current_exception();
    error_message_ = std::string(what) + ": " + error.what();
  } catch (...) {
    exception_ = std::current_exception();
    error_message_ = std::string(what) + ": unknown exception";
  }
  stop_reason_ = StopReason::evaluation_error;
  return false;
}

bool SolveSession::objective(const double* z, double& f) {
  return guarded("objective", [&] {
    f = evaluator_.objective(to_x(z));
    return std::isfinite(f);
  });
}

bool SolveSession::gradient(const double* z, double* gradient) {
  return guarded("objective gradient", [&] {
    const Eigen::VectorXd& dfdx = evaluator_.gradient(to_x(z));
    Eigen::Map<Eigen::VectorXd>(gradient, num_variables()) = dfdx.cwiseProduct(x_scaling_);
    return all_finite(gradient, num_variables());
  });
}

bool SolveSession::constraints(const double* z, double* g) {
  return guarded("constraints", [&] {
    const Eigen::VectorXd& values = evaluator_.constraints(to_x(z));
    Eigen::Map<Eigen::VectorXd>(g, num_constraints()) = values.cwiseQuotient(g_scaling_);
    return all_finite(g, num_constraints());
  });
}

bool SolveSession::jacobian_values(const double* z, double* values) {
  return guarded("constraint Jacobian", [&] {
    const Eigen::VectorXd& dgdx = evaluator_.jacobian_values(to_x(z));
    for (std::size_t k = 0; k < jacobian_factor_.size(); ++k)
      values[k] = dgdx[static_cast<Eigen::Index>(k)] * jacobian_factor_[k];
    return all_finite(values, jacobian_nonzeros());
  });
}

bool SolveSession::lagrangian_hessian(const double* z, double objective_factor, const double* multipliers,
                                      double relative_step, Eigen::MatrixXd& hessian) {
  const Eigen::Index n = num_variables(), m = num_constraints();
  const auto& structure = problem_.jacobian_structure();
  const Eigen::Map<const Eigen::VectorXd> lambda(multipliers, m);
  Eigen::VectorXd gradient_f(n), values(jacobian_nonzeros());
  auto lagrangian_gradient = [&]() {
    Eigen::VectorXd out = objective_factor * gradient_f;
    for (std::size_t k = 0; k < structure.size(); ++k)
      out[structure[k].col] += values[static_cast<Eigen::Index>(k)] * lambda[structure[k].row];
    return out;
  };
  if (!gradient(z, gradient_f.data()) || !jacobian_values(z, values.data())) return false;
  const Eigen::VectorXd at_z = lagrangian_gradient();
  hessian.setZero(n, n);
  Eigen::VectorXd shifted = Eigen::Map<const Eigen::VectorXd>(z, n);
  for (Eigen::Index j = 0; j < n && !should_stop(); ++j) {
    const double h = relative_step * std::max(1.0, std::abs(shifted[j]));
    for (const double signed_h : {h, -h}) {
      const double zj = shifted[j];
      shifted[j] = zj + signed_h;
      const bool inside = shifted[j] <= z_upper_[j] && shifted[j] >= z_lower_[j];
      const bool evaluated =
          inside && gradient(shifted.data(), gradient_f.data()) && jacobian_values(shifted.data(), values.data());
      shifted[j] = zj;
      if (stop_reason_ == StopReason::evaluation_error) return false;
      if (evaluated) {
        hessian.col(j) = (lagrangian_gradient() - at_z) / signed_h;
        break;
      }
    }
  }
  hessian = 0.5 * (hessian + hessian.transpose()).eval();
  return true;
}

bool SolveSession::max_violation(const double* z, double& violation) {
  return guarded("constraints", [&] {
    violation = evaluator_.max_violation_at(to_x(z));
    return !std::isnan(violation);
  });
}

void SolveSession::record_failure(const std::string& message) {
  if (stop_reason_ == StopReason::evaluation_error) return;
  stop_reason_ = StopReason::evaluation_error;
  error_message_ = message;
}

void SolveSession::report_iteration(int iteration, double objective, double constraint_violation) {
  if (!options_.progress) return;
  guarded("progress callback", [&] {
    options_.progress({iteration, objective, constraint_violation, elapsed_seconds()});
    return true;
  });
}

bool SolveSession::should_stop() {
  if (stop_reason_ != StopReason::none) return true;
  if (options_.stop_request != nullptr && options_.stop_request->load()) {
    stop_reason_ = StopReason::user_request;
  } else if (elapsed_seconds() > options_.max_wall_time) {
    stop_reason_ = StopReason::time_limit;
  }
  return stop_reason_ != StopReason::none;
}

double SolveSession::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

SolveResult SolveSession::finish(SolveStatus status, std::string solver, std::string solver_status, int iterations,
                                 const double* z_final) {
  SolveResult result;
  result.status = status;
  result.solver = std::move(solver);
  result.solver_status = std::move(solver_status);
  result.iterations = iterations;
  if (z_final != nullptr) {
    const Eigen::VectorXd x = to_x(z_final);
    try {
      result.final_point = evaluator_.solution(x);
    } catch (const std::exception& error) {
      if (stop_reason_ != StopReason::evaluation_error) {
        exception_ = std::current_exception();
        error_message_ = std::string("final point: ") + error.what();
        stop_reason_ = StopReason::evaluation_error;
      }
      result.final_point = problem_.make_solution(
          x, std::numeric_limits<double>::quiet_NaN(),
          Eigen::VectorXd::Constant(num_constraints(), std::numeric_limits<double>::quiet_NaN()));
    }
  }
  if (stop_reason_ == StopReason::evaluation_error) {
    result.status = SolveStatus::evaluation_error;
    result.message = error_message_;
    result.evaluation_exception = exception_;
  }
  if (evaluator_.has_best()) result.best_point = evaluator_.best();
  result.evaluations = evaluator_.counts();
  result.wall_time = elapsed_seconds();
  return result;
}

}  // namespace gait::opt
