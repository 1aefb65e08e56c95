#include "gait/solvers/nlopt_solver.hpp"

#include "gait/errors.hpp"
#include "gait/opt/solve_session.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

namespace gait::solvers {

namespace {

constexpr double not_a_number = std::numeric_limits<double>::quiet_NaN();

// Row k of one NLopt vector constraint: value sign * (g_s[row] - bound).
struct ConstraintRow {
  Eigen::Index row;
  double sign;
  double bound;
};

// One NLopt vector constraint (all equalities, or all inequalities) and, per row of g, the rows
// of this constraint built from it, so that the sparse Jacobian scatters straight into NLopt's
// dense row-major gradient.
struct VectorConstraint {
  std::vector<ConstraintRow> rows;
  std::vector<std::vector<std::pair<std::size_t, double>>> uses_of_g_row;  // g row -> (k, sign)
};

// Trial points in a row that SLSQP may step back from before the solve is called failed.
constexpr int kMaxRejectedTrialPoints = 20;

struct Context {
  opt::SolveSession& session;
  nlopt::opt& optimizer;
  VectorConstraint equalities, inequalities;
  std::vector<double> g, jacobian;
  int objective_evaluations = 0;
  // SLSQP's line search halves its step when the objective is not finite (NLopt >= 2.4), which
  // is how a trial gait that falls or never reaches its guard is stepped back from.
  bool steps_back_from_infinite_objective = false;
  int rejected_in_a_row = 0;
  int rejected_total = 0;
};

// Where the algorithm cannot step around a NaN (COBYLA anywhere; SLSQP at its start, in a
// gradient or after too many rejected trial points), failing cleanly beats a meaningless result.
void stop_on_failure(Context& context, const char* what) {
  if (!context.session.should_stop())
    context.session.record_failure(std::string(what) + " evaluated to NaN or infinity");
  context.optimizer.force_stop();
}

double objective(unsigned n, const double* z, double* gradient, void* data) {
  auto& context = *static_cast<Context*>(data);
  double f = not_a_number;
  if (!context.session.objective(z, f)) {
    // The starting point has to evaluate: SLSQP's first quadratic model is built there.
    if (context.steps_back_from_infinite_objective && context.objective_evaluations > 0 &&
        context.rejected_in_a_row < kMaxRejectedTrialPoints && !context.session.should_stop()) {
      ++context.rejected_in_a_row;
      ++context.rejected_total;
      if (gradient != nullptr) std::fill(gradient, gradient + n, 0.0);
      return std::numeric_limits<double>::infinity();
    }
    stop_on_failure(context, "the objective");
    return not_a_number;
  }
  context.rejected_in_a_row = 0;
  if (gradient != nullptr && !context.session.gradient(z, gradient)) {
    std::fill(gradient, gradient + n, not_a_number);
    stop_on_failure(context, "the objective gradient");
    return not_a_number;
  }
  double violation = 0.0;
  if (context.session.max_violation(z, violation))
    context.session.report_iteration(context.objective_evaluations, f, violation);
  ++context.objective_evaluations;
  if (context.session.should_stop()) context.optimizer.force_stop();
  return f;
}

void fill_constraint(Context& context, const VectorConstraint& constraint, double* result, unsigned n,
                     const double* z, double* gradient) {
  const std::size_t rows = constraint.rows.size();
  if (!context.session.constraints(z, context.g.data())) {
    std::fill(result, result + rows, not_a_number);
    stop_on_failure(context, "the constraints");
    return;
  }
  for (std::size_t k = 0; k < rows; ++k) {
    const ConstraintRow& row = constraint.rows[k];
    result[k] = row.sign * (context.g[static_cast<std::size_t>(row.row)] - row.bound);
  }
  if (gradient == nullptr) return;
  std::fill(gradient, gradient + rows * n, 0.0);
  if (!context.session.jacobian_values(z, context.jacobian.data())) {
    std::fill(gradient, gradient + rows * n, not_a_number);
    stop_on_failure(context, "the constraint Jacobian");
    return;
  }
  const auto& structure = context.session.jacobian_structure();
  for (std::size_t e = 0; e < structure.size(); ++e)
    for (const auto& [k, sign] : constraint.uses_of_g_row[static_cast<std::size_t>(structure[e].row)])
      gradient[k * n + static_cast<std::size_t>(structure[e].col)] = sign * context.jacobian[e];
}

void equality_constraints(unsigned, double* result, unsigned n, const double* z, double* gradient, void* data) {
  auto& context = *static_cast<Context*>(data);
  fill_constraint(context, context.equalities, result, n, z, gradient);
}

void inequality_constraints(unsigned, double* result, unsigned n, const double* z, double* gradient, void* data) {
  auto& context = *static_cast<Context*>(data);
  fill_constraint(context, context.inequalities, result, n, z, gradient);
}

void add_row(VectorConstraint& constraint, Eigen::Index row, double sign, double bound) {
  constraint.uses_of_g_row[static_cast<std::size_t>(row)].emplace_back(constraint.rows.size(), sign);
  constraint.rows.push_back({row, sign, bound});
}

void split_constraints(const opt::SolveSession& session, Context& context) {
  const auto m = static_cast<std::size_t>(session.num_constraints());
  context.equalities.uses_of_g_row.assign(m, {});
  context.inequalities.uses_of_g_row.assign(m, {});
  for (Eigen::Index i = 0; i < session.num_constraints(); ++i) {
    const double lower = session.g_lower()[i], upper = session.g_upper()[i];
    if (lower == upper) {
      add_row(context.equalities, i, 1.0, lower);
      continue;
    }
    if (std::isfinite(lower)) add_row(context.inequalities, i, -1.0, lower);
    if (std::isfinite(upper)) add_row(context.inequalities, i, 1.0, upper);
  }
}

double number(const std::string& name, const opt::OptionValue& value) {
  if (const double* d = std::get_if<double>(&value)) return *d;
  if (const int* i = std::get_if<int>(&value)) return *i;
  throw ConfigError("NLopt option '" + name + "' takes a number");
}

void set_option(nlopt::opt& optimizer, const std::string& name, const opt::OptionValue& value) {
  if (name == "xtol_rel") optimizer.set_xtol_rel(number(name, value));
  else if (name == "xtol_abs") optimizer.set_xtol_abs(number(name, value));
  else if (name == "ftol_rel") optimizer.set_ftol_rel(number(name, value));
  else if (name == "ftol_abs") optimizer.set_ftol_abs(number(name, value));
  else if (name == "stopval") optimizer.set_stopval(number(name, value));
  else if (name == "initial_step") optimizer.set_initial_step(number(name, value));
  else if (name == "maxeval") {
    const int* i = std::get_if<int>(&value);
    if (i == nullptr) throw ConfigError("NLopt option 'maxeval' takes an integer");
    optimizer.set_maxeval(*i);
  } else {
    throw ConfigError("unknown NLopt option '" + name +
                      "'; known: xtol_rel, xtol_abs, ftol_rel, ftol_abs, stopval, initial_step, maxeval");
  }
}

std::string result_name(nlopt::result code) {
  return std::string("NLOPT_") + nlopt_result_to_string(static_cast<nlopt_result>(code));
}

opt::SolveStatus map_result(nlopt::result code, opt::SolveSession::StopReason stop, bool feasible) {
  using opt::SolveStatus;
  using Stop = opt::SolveSession::StopReason;
  switch (code) {
    case nlopt::SUCCESS:
    case nlopt::STOPVAL_REACHED:
    case nlopt::FTOL_REACHED:
    case nlopt::XTOL_REACHED: return feasible ? SolveStatus::converged : SolveStatus::infeasible;
    case nlopt::ROUNDOFF_LIMITED: return feasible ? SolveStatus::acceptable : SolveStatus::other;
    case nlopt::MAXEVAL_REACHED: return SolveStatus::max_iterations;
    case nlopt::MAXTIME_REACHED: return SolveStatus::max_time;
    case nlopt::FORCED_STOP:
      if (stop == Stop::user_request) return SolveStatus::user_stop;
      if (stop == Stop::time_limit) return SolveStatus::max_time;
      if (stop == Stop::evaluation_error) return SolveStatus::evaluation_error;
      return SolveStatus::other;
    case nlopt::FAILURE: return feasible ? SolveStatus::other : SolveStatus::infeasible;
    default: return SolveStatus::other;
  }
}

}  // namespace

std::string NloptSolver::name() const { return algorithm_ == NloptAlgorithm::slsqp ? "nlopt-slsqp" : "nlopt-cobyla"; }

opt::SolveResult NloptSolver::solve(const opt::Problem& problem, const opt::SolverOptions& options) {
  if (problem.num_variables() == 0) throw ConfigError(name() + ": the problem has no variables");
  if (options.derivative_test)
    throw ConfigError(name() + " has no derivative checker; use gait::opt::check_derivatives or Ipopt");
  opt::SolveSession session(problem, options);
  const auto n = static_cast<unsigned>(problem.num_variables());

  nlopt::opt optimizer(algorithm_ == NloptAlgorithm::slsqp ? nlopt::LD_SLSQP : nlopt::LN_COBYLA, n);
  Context context{session, optimizer, {}, {}, std::vector<double>(static_cast<std::size_t>(problem.num_constraints())),
                  std::vector<double>(static_cast<std::size_t>(problem.jacobian_nonzeros())), 0};
  split_constraints(session, context);
  context.steps_back_from_infinite_objective = algorithm_ == NloptAlgorithm::slsqp;

  const auto& z_lower = session.z_lower();
  const auto& z_upper = session.z_upper();
  std::vector<double> z(session.initial_z().data(), session.initial_z().data() + n);
  for (unsigned j = 0; j < n; ++j) z[j] = std::clamp(z[j], z_lower[j], z_upper[j]);  // NLopt rejects x0 outside

  try {
    optimizer.set_lower_bounds(std::vector<double>(z_lower.data(), z_lower.data() + n));
    optimizer.set_upper_bounds(std::vector<double>(z_upper.data(), z_upper.data() + n));
    optimizer.set_min_objective(objective, &context);
    if (!context.equalities.rows.empty())
      optimizer.add_equality_mconstraint(equality_constraints, &context,
                                         std::vector<double>(context.equalities.rows.size(), options.constraint_tolerance));
    if (!context.inequalities.rows.empty())
      optimizer.add_inequality_mconstraint(
          inequality_constraints, &context,
          std::vector<double>(context.inequalities.rows.size(), options.constraint_tolerance));
    optimizer.set_maxeval(std::max(options.max_iterations, 1));  // NLopt reads 0 as "no limit"
    if (std::isfinite(options.max_wall_time)) optimizer.set_maxtime(options.max_wall_time);
    optimizer.set_ftol_rel(options.tolerance);
    optimizer.set_xtol_rel(options.tolerance);
    for (const auto& [option, value] : options.solver_specific) set_option(optimizer, option, value);
  } catch (const std::invalid_argument& error) {
    throw ConfigError(name() + ": NLopt rejected the options: " + error.what());
  }

  // NLopt's C++ interface reports every failure by throwing; the result code stays available.
  double f = not_a_number;
  nlopt::result code = nlopt::FAILURE;
  std::string detail;
  try {
    code = optimizer.optimize(z, f);
  } catch (const nlopt::roundoff_limited&) {
    code = nlopt::ROUNDOFF_LIMITED;
  } catch (const nlopt::forced_stop&) {
    code = nlopt::FORCED_STOP;
  } catch (const std::bad_alloc&) {
    code = nlopt::OUT_OF_MEMORY;
  } catch (const std::invalid_argument& error) {
    code = nlopt::INVALID_ARGS;
    detail = error.what();
  } catch (const std::runtime_error& error) {
    code = nlopt::FAILURE;
    detail = error.what();
  }

  double violation = opt::infinity;
  const bool evaluated = session.stop_reason() != opt::SolveSession::StopReason::evaluation_error &&
                         session.max_violation(z.data(), violation);
  const bool feasible = evaluated && violation <= options.constraint_tolerance;
  opt::SolveResult result = session.finish(map_result(code, session.stop_reason(), feasible), name(),
                                           result_name(code), context.objective_evaluations, z.data());
  if (result.message.empty() && !detail.empty()) result.message = detail;
  if (context.rejected_total > 0) {
    if (!result.message.empty()) result.message += "; ";
    result.message += "stepped back from " + std::to_string(context.rejected_total) +
                      " trial point(s) whose objective did not evaluate";
  }
  return result;
}

std::unique_ptr<opt::Solver> make_nlopt_solver(NloptAlgorithm algorithm) {
  return std::make_unique<NloptSolver>(algorithm);
}

}  // namespace gait::solvers
