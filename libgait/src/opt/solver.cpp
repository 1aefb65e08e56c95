#include "gait/opt/solver.hpp"

#include <algorithm>

namespace gait::opt {

std::string_view to_string(SolveStatus status) {
  switch (status) {
    case SolveStatus::converged: return "converged";
    case SolveStatus::acceptable: return "acceptable";
    case SolveStatus::max_iterations: return "max_iterations";
    case SolveStatus::max_time: return "max_time";
    case SolveStatus::infeasible: return "infeasible";
    case SolveStatus::restoration_failed: return "restoration_failed";
    case SolveStatus::user_stop: return "user_stop";
    case SolveStatus::evaluation_error: return "evaluation_error";
    case SolveStatus::other: return "other";
  }
  return "other";
}

const std::vector<std::string>& solver_names() {
  static const std::vector<std::string> names = {"ipopt", "nlopt-slsqp", "nlopt-cobyla", "fpsqp", "lm"};
  return names;
}

bool is_solver_name(const std::string& name) {
  return std::find(solver_names().begin(), solver_names().end(), name) != solver_names().end();
}

ExitCode exit_code(const SolveResult& result) {
  if (result.succeeded()) return ExitCode::ok;
  if (result.status == SolveStatus::evaluation_error) {
    if (!result.evaluation_exception) return ExitCode::failure;  // e.g. NaN from the model, no exception
    try {
      std::rethrow_exception(result.evaluation_exception);
    } catch (const Error& error) {
      return error.code();
    } catch (...) {
      return ExitCode::software;
    }
  }
  return ExitCode::failure;
}

}  // namespace gait::opt
