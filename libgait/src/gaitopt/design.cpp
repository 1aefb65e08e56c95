#include "gait/gaitopt/design.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "gait/gaitopt/description.hpp"
#include "gait/gaitopt/zero_dynamics_nlp.hpp"

namespace gait::gaitopt {

namespace {

using Clock = std::chrono::steady_clock;

// The stages, the main solve and the polish share one wall-time limit.
class TimeBudget {
 public:
  explicit TimeBudget(std::optional<double> limit) : limit_(limit), started_(Clock::now()) {}
  std::optional<double> remaining() const {
    if (!limit_) return std::nullopt;
    const double used = std::chrono::duration<double>(Clock::now() - started_).count();
    return std::max(*limit_ - used, 1e-3);
  }

 private:
  std::optional<double> limit_;
  Clock::time_point started_;
};

struct Designer {
  const OptimisationProblem& problem;
  const DesignOptions& options;
  const SolverFactory& make_solver;
  TimeBudget budget;

  void log(const std::string& line) const {
    if (options.log) options.log(line);
  }
  bool stopped() const { return options.solve.stop_request != nullptr && options.solve.stop_request->load(); }

  // One Levenberg–Marquardt solve (a feasibility stage or the polish) with the main solve's options.
  OptimiseResult solve_with_lm(const GaitNlp& nlp, std::optional<double> max_time, const AcceptanceCriteria& criteria,
                               bool refine) const {
    OptimiseOptions lm_options = options.solve;
    lm_options.solver = "lm";
    lm_options.derivative_test = false;
    lm_options.max_time = max_time;
    lm_options.refine_periodic_start = refine;
    const std::unique_ptr<opt::Solver> lm = make_solver("lm");
    return optimise(nlp, *lm, lm_options, criteria);
  }

  OptimiseResult solve_stage(size_t k, const OptimisationDescription& staged, const std::string& relaxed_names,
                             double target, const GaitPoint& from) const {
    const size_t count = problem.description.solver.feasibility_stages.size();
    const GaitNlp stage_nlp(problem.closed_loop, staged, target, from);
    std::ostringstream head;
    head << "feasibility stage " << k + 1 << " of " << count << " (lm"
         << (relaxed_names.empty() ? ", every constraint" : ", relaxed: " + relaxed_names)
         << (staged.constraints.speed ? ", speed " + std::to_string(target) + " m/s" : std::string())
         << "): " << stage_nlp.problem().num_constraints() << " constraints";
    log(head.str());
    OptimisationDescription judged = staged;
    judged.speed = target;
    OptimiseResult r = solve_with_lm(stage_nlp, budget.remaining(), default_criteria(judged), false);
    const opt::Solution& reached = !r.solve.best_point.empty() ? r.solve.best_point : r.solve.final_point;
    std::ostringstream tail;
    tail << "feasibility stage " << k + 1 << ": " << opt::to_string(r.solve.status) << " (" << r.solve.solver_status
         << "), " << r.solve.iterations << " iterations";
    if (!reached.empty() && reached.max_violation() > 0.0)
      tail << ", largest violation " << reached.max_violation() << " in '" << reached.most_violated_set() << "'";
    if (r.acceptance.metrics.simulated) tail << ", speed " << r.acceptance.metrics.speed << " m/s";
    log(tail.str());
    return r;
  }

  // Runs the feasibility stages from `start`; returns the point the main solve starts from.
  GaitPoint run_stages(double speed, GaitPoint start) const {
    const auto& stages = problem.description.solver.feasibility_stages;
    const double speed_step = problem.description.solver.feasibility_speed_step;
    double start_speed = std::nan("");  // of the latest stage's gait, when it simulated
    for (size_t k = 0; k < stages.size() && !stopped(); ++k) {
      OptimisationDescription staged = problem.description;
      staged.constraints = relaxed(staged.constraints, stages[k]);
      std::string relaxed_names;
      for (const auto& g : stages[k]) relaxed_names += (relaxed_names.empty() ? "" : ", ") + g;
      // Speed continuation from the last feasible gait: the target moves towards the goal by at
      // most speed_step; a target that stalls is retried at half the distance, down to an eighth.
      if (staged.constraints.speed && std::isfinite(start_speed) && std::abs(start_speed - speed) > speed_step) {
        GaitPoint feasible = start;
        double feasible_speed = start_speed, step = speed_step;
        while (std::abs(speed - feasible_speed) > speed_step && step >= speed_step / 8 && !stopped() &&
               budget.remaining().value_or(1e9) > 1.0) {
          const double target = feasible_speed + std::copysign(step, speed - feasible_speed);
          const OptimiseResult r = solve_stage(k, staged, relaxed_names, target, feasible);
          if (r.solve.succeeded()) {
            feasible = r.best;
            feasible_speed = target;
            step = std::min(1.5 * step, speed_step);
          } else {
            step /= 2;
          }
        }
        start = feasible;
      }
      // The goal speed (or no speed constraint). A stage that fails still hands on its best
      // point; the main solve reports what remains.
      const OptimiseResult r = solve_stage(k, staged, relaxed_names, speed, start);
      start = r.best;
      start_speed = r.acceptance.metrics.simulated ? r.acceptance.metrics.speed : std::nan("");
    }
    return start;
  }
};

}  // namespace

DesignResult design_gait(const OptimisationProblem& problem, double speed, GaitPoint start,
                         const DesignOptions& options, const SolverFactory& make_solver) {
  const double file_limit = problem.description.solver.max_time;
  const std::optional<double> limit =
      options.solve.max_time ? options.solve.max_time
                             : (std::isfinite(file_limit) ? std::optional<double>(file_limit) : std::nullopt);
  const Designer designer{problem, options, make_solver, TimeBudget(limit)};

  DesignResult design;
  const AcceptanceCriteria criteria = default_criteria(problem.description);
  if (problem.description.formulation == Formulation::zero_dynamics) {
    // One solve on the zero dynamics, judged by simulating its gait with the closed loop. The
    // stages, the polish and the finishing solve belong to the multiple-shooting formulation.
    const auto& settings = problem.description.zero_dynamics;
    OptimiseOptions zd_options = options.solve;
    zd_options.solver = options.solve.solver.value_or(settings.solver);
    zd_options.max_time = designer.budget.remaining();
    const std::unique_ptr<opt::Solver> solver = make_solver(*zd_options.solver);
    design.solver = solver->name();
    const ZeroDynamicsNlp zd(problem.closed_loop, with_zero_dynamics_options(problem.description, design.solver), speed,
                             start, settings.intervals);
    std::ostringstream head;
    head << "NLP on the zero dynamics: " << zd.problem().num_variables() << " variables, "
         << zd.problem().num_constraints() << " constraints, " << settings.intervals + 1 << " nodes; solver "
         << design.solver << ", target speed " << speed << " m/s";
    designer.log(head.str());
    const auto& ms = problem.description.solver;
    if (!ms.feasibility_stages.empty() || ms.polish || !ms.finish_with.empty())
      designer.log("(the feasibility stages, polish and finish_with of [optimisation.solver] are for "
                   "formulation = \"multiple_shooting\" and are not run)");
    design.result = optimise(zd, *solver, zd_options, criteria);
    design.nlp = std::make_unique<GaitNlp>(problem.closed_loop, problem.description, speed, design.result.best);
    return design;
  }
  const std::unique_ptr<opt::Solver> solver = make_solver(options.solve.solver.value_or(problem.description.solver.name));
  design.solver = solver->name();
  start = designer.run_stages(speed, std::move(start));

  OptimiseOptions main_options = options.solve;
  main_options.max_time = designer.budget.remaining();
  // The polish gets a share of the time limit: min(120 s, 20 %) of what is left.
  const bool polish = problem.description.solver.polish && design.solver != "lm";
  const std::string& finisher = problem.description.solver.finish_with;
  std::optional<double> polish_reserve;
  if (polish && main_options.max_time) {
    polish_reserve = std::min(120.0, 0.2 * *main_options.max_time);
    main_options.max_time = *main_options.max_time - *polish_reserve;
  }
  // The finishing solve gets half of what the main solve would have.
  if (!finisher.empty() && main_options.max_time) main_options.max_time = 0.5 * *main_options.max_time;
  design.nlp = std::make_unique<GaitNlp>(problem.closed_loop, problem.description, speed, start);
  std::ostringstream head;
  head << "NLP: " << design.nlp->problem().num_variables() << " variables, " << design.nlp->problem().num_constraints()
       << " constraints, " << design.nlp->phases().size() << " phases; solver " << design.solver << ", target speed "
       << speed << " m/s";
  designer.log(head.str());
  design.result = optimise(*design.nlp, *solver, main_options, criteria);

  // The polish: a feasible polished point replaces the best point; its cost is not minimised
  // further, so the main solve's status still says "not converged".
  if (polish && !design.result.solve.succeeded() && !designer.stopped()) {
    const GaitNlp polish_nlp(problem.closed_loop, problem.description, speed, design.result.best);
    designer.log("polish (lm, every constraint) from the best point of " + design.solver);
    const OptimiseResult polished = designer.solve_with_lm(polish_nlp, polish_reserve, criteria, true);
    designer.log("polish: " + std::string(opt::to_string(polished.solve.status)) + " (" +
                 polished.solve.solver_status + ")");
    if (polished.solve.succeeded()) {
      design.result.best = polished.best;
      design.result.best_cost = polished.best_cost;
      design.result.acceptance = polished.acceptance;
      design.result.refinement = polished.refinement;
      design.polished_violation = polished.solve.final_point.max_violation();
    }
  }

  // The finishing solve, from the best (polished) point, with the rest of the time.
  if (!finisher.empty() && !design.result.solve.succeeded() && !designer.stopped()) {
    auto finish_nlp = std::make_unique<GaitNlp>(problem.closed_loop, problem.description, speed, design.result.best);
    designer.log("finishing solve (" + finisher + ") from the " +
                 std::string(design.polished_violation ? "polished " : "") + "best point of " + design.solver);
    const std::unique_ptr<opt::Solver> finishing = make_solver(finisher);
    OptimiseOptions finish_options = options.solve;
    finish_options.solver = finisher;
    finish_options.derivative_test = false;
    finish_options.max_time = designer.budget.remaining();
    design.main_solve = design.result.solve;
    design.result = optimise(*finish_nlp, *finishing, finish_options, criteria);
    design.nlp = std::move(finish_nlp);
  }
  return design;
}

}  // namespace gait::gaitopt
