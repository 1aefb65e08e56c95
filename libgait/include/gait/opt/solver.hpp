#pragma once
/// The solver-agnostic solve interface: options in, result out. Adapters (gait_ipopt,
/// gait_nlopt) implement `Solver`; `gait/solvers/factory.hpp` makes one by name.
#include "gait/errors.hpp"
#include "gait/opt/evaluator.hpp"
#include "gait/opt/problem.hpp"

#include <atomic>
#include <exception>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace gait::opt {

/// How a solve ended. `converged` and `acceptable` are successes; everything else means the
/// result failed a check (the CLI exits with ExitCode::failure and reports the best point).
enum class SolveStatus {
  converged,           ///< optimality and feasibility tolerances met
  acceptable,          ///< only the solver's looser "acceptable" tolerances met
  max_iterations,      ///< iteration (NLopt: evaluation) limit reached
  max_time,            ///< wall-time limit reached
  infeasible,          ///< the solver ended at a point that violates the constraints
  restoration_failed,  ///< Ipopt's feasibility restoration failed
  user_stop,           ///< the stop request was set (Ctrl-C, or by the progress callback)
  evaluation_error,    ///< a set, the prepare hook or the progress callback threw (or NaN)
  other,               ///< any other solver failure (see SolveResult::solver_status)
};

/// Lower-case name of the status ("converged", "max_iterations", ...).
std::string_view to_string(SolveStatus status);

/// A pass-through solver option value (Ipopt: by its registered type; NLopt: numbers).
using OptionValue = std::variant<int, double, std::string>;

/// What the progress callback receives once per solver iteration.
struct IterationProgress {
  int iteration = 0;
  double objective = 0.0;
  double constraint_violation = 0.0;  ///< largest scaled violation at the iterate
  double elapsed_seconds = 0.0;
};

using ProgressCallback = std::function<void(const IterationProgress&)>;

struct SolverOptions {
  /// Ipopt: iterations (max_iter); NLopt: objective evaluations (maxeval).
  int max_iterations = 3000;
  /// Seconds of wall time; checked once per iteration (Ipopt) or by NLopt itself (maxtime).
  double max_wall_time = infinity;
  /// Ipopt: tol. NLopt: ftol_rel and xtol_rel.
  double tolerance = 1e-8;
  /// Largest scaled constraint violation counted as feasible (Ipopt: constr_viol_tol; NLopt:
  /// the constraint tolerances; both: near-feasibility of the best point).
  double constraint_tolerance = 1e-6;
  /// Ipopt: print_level (0 silent ... 12). NLopt prints nothing; use `progress`.
  int print_level = 0;
  /// Ipopt: derivative_test = first-order at the initial point; the findings are returned in
  /// SolveResult::derivative_test. Solvers without a checker throw ConfigError when it is set.
  bool derivative_test = false;
  /// Exact derivatives from the sets, or finite differences of their values.
  DerivativeMode derivatives = DerivativeMode::exact;
  /// Relative finite-difference step (0: default of the mode), see EvaluatorOptions.
  double finite_difference_step = 0.0;
  /// Called once per iteration; may set *stop_request to end the solve.
  ProgressCallback progress;
  /// When set to true (by a signal handler, another thread or the callback) the solve ends at
  /// the next iteration with SolveStatus::user_stop. Must outlive the solve; may be null.
  std::atomic<bool>* stop_request = nullptr;
  /// Options passed to the solver by name; unknown names or wrong types throw ConfigError.
  std::map<std::string, OptionValue> solver_specific;
};

/// Outcome of the solver's own derivative checker (Ipopt derivative_test).
struct SolverDerivativeTest {
  bool ran = false;
  int errors = 0;                     ///< entries the checker flagged
  std::vector<std::string> findings;  ///< one line per flagged entry, with set names
};

struct SolveResult {
  SolveStatus status = SolveStatus::other;
  std::string solver;         ///< name of the solver, e.g. "ipopt", "nlopt-slsqp"
  std::string solver_status;  ///< the solver's own status name, e.g. "Solve_Succeeded"
  std::string message;        ///< explanation, e.g. what() of the exception of an evaluation error
  /// The exception caught in a callback (evaluation_error), for callers that want to rethrow it.
  std::exception_ptr evaluation_exception;
  int iterations = 0;
  EvaluationCounts evaluations;
  double wall_time = 0.0;  ///< seconds
  Solution final_point;    ///< where the solver ended (empty if it never had a point)
  Solution best_point;     ///< best point seen by the Evaluator's merit (empty if none complete)
  SolverDerivativeTest derivative_test;

  bool succeeded() const { return status == SolveStatus::converged || status == SolveStatus::acceptable; }
  double objective() const { return final_point.objective(); }
  double max_violation() const { return final_point.max_violation(); }
};

/// Exit code the CLI should return for a result: ok for converged/acceptable; for an evaluation
/// error whose exception is a gait::Error, that error's code, for any other exception software;
/// failure (1, "result failed a check") for every other status, and for an evaluation error
/// without an exception (a NaN the solver could not recover from).
ExitCode exit_code(const SolveResult& result);

/// The names gait::solvers::make_solver accepts, primary solver first. The list lives here, beside
/// the Solver interface, so that problem files (libgait) and the CLI check against the same names
/// although libgait does not link the Ipopt and NLopt adapters.
const std::vector<std::string>& solver_names();
bool is_solver_name(const std::string& name);

/// A nonlinear-programming solver. `solve` does not modify the problem; it throws ConfigError for
/// unusable options and otherwise reports every outcome, failures included, in the result.
class Solver {
 public:
  virtual ~Solver() = default;
  virtual std::string name() const = 0;
  virtual SolveResult solve(const Problem& problem, const SolverOptions& options) = 0;
};

}  // namespace gait::opt
