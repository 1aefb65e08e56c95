#include "gait/opt/levenberg_marquardt.hpp"

#include "gait/errors.hpp"
#include "gait/opt/solve_session.hpp"
#include "restoration.hpp"

namespace gait::opt {

SolveResult LevenbergMarquardtSolver::solve(const Problem& problem, const SolverOptions& options) {
  if (options.derivative_test) throw ConfigError("lm has no derivative checker (derivative_test is an Ipopt option)");
  const detail::LmSettings settings = detail::read_lm_settings(options, "lm");
  SolveSession session(problem, options);
  Eigen::VectorXd z = session.initial_z();
  const detail::Restoration r = detail::restore_feasibility(session, z, settings, options.constraint_tolerance,
                                                            options.max_iterations, /*report=*/true);
  using Outcome = detail::RestorationOutcome;
  SolveStatus status = SolveStatus::other;
  switch (r.outcome) {
    case Outcome::feasible: status = SolveStatus::converged; break;
    case Outcome::stalled: status = SolveStatus::infeasible; break;
    case Outcome::iteration_limit: status = SolveStatus::max_iterations; break;
    case Outcome::stopped:
      status = session.stop_reason() == SolveSession::StopReason::time_limit ? SolveStatus::max_time
                                                                              : SolveStatus::user_stop;
      break;
    case Outcome::evaluation_error: status = SolveStatus::evaluation_error; break;
  }
  SolveResult result = session.finish(status, name(), r.message, r.iterations, z.data());
  if (result.message.empty()) result.message = r.message;
  return result;
}

std::unique_ptr<Solver> make_levenberg_marquardt_solver() { return std::make_unique<LevenbergMarquardtSolver>(); }

}  // namespace gait::opt
