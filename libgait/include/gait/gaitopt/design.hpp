#pragma once
/// The whole gait design of a problem file, as `gait optimize` and `gait sweep` run it
/// (docs/optimisation.md, "Feasibility first"): the feasibility stages of [optimisation.solver]
/// (Levenberg–Marquardt solves with constraint groups relaxed, with speed continuation), the main
/// solve, the polish (an lm solve with every constraint when the main solver did not converge) and
/// the finishing solve (`finish_with`, from the polished point).
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/opt/solver.hpp"

namespace gait::gaitopt {

/// Makes a solver by name ("ipopt", "nlopt-slsqp", "nlopt-cobyla", "lm"); the adapters live
/// outside libgait (gait::solvers::make_solver), hence the callback.
using SolverFactory = std::function<std::unique_ptr<opt::Solver>(const std::string& name)>;

struct DesignOptions {
  /// The main solve's overrides, its progress callback and stop request; the stages and the
  /// polish share the stop request, the progress callback and the time limit.
  OptimiseOptions solve;
  /// One line per stage event (what a stage relaxes, how it ended); may be empty.
  std::function<void(const std::string&)> log;
};

struct DesignResult {
  /// The design's outcome: the main solve's, or the finishing solve's when `finish_with` ran.
  /// When the polish reached a feasible point (and no finishing solve ran), `best`, `best_cost`,
  /// `acceptance` and `refinement` are the polished point's while `solve` stays the main solver's.
  OptimiseResult result;
  /// The NLP of the solve behind `result` (its layout is the gait table's).
  std::unique_ptr<GaitNlp> nlp;
  /// Largest violation of the polished point, when the polish reached a feasible point.
  std::optional<double> polished_violation;
  /// The main solver's name, and its result when a finishing solve followed it.
  std::string solver;
  std::optional<opt::SolveResult> main_solve;
};

/// Designs the gait of `problem` at `speed` from `start`. Throws ConfigError for unusable
/// options; every solver outcome, failures included, is in the result.
DesignResult design_gait(const OptimisationProblem& problem, double speed, GaitPoint start,
                         const DesignOptions& options, const SolverFactory& make_solver);

}  // namespace gait::gaitopt
