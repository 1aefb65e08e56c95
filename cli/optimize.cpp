// gait optimize: gait design by optimisation (docs/optimisation-problems.md).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include "commands.hpp"
#include "interrupt.hpp"
#include "optimise_options.hpp"
#include "gait/errors.hpp"
#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/solvers/factory.hpp"

namespace gait::cli {
namespace {

struct OptimizeOptions {
  std::string problem;
  std::string output;
  std::optional<double> speed;
  std::optional<std::string> solver;
  std::string init;
  std::optional<double> max_time;
  std::optional<int> max_iterations;
  std::string derivatives;
  bool derivative_test = false;
  bool json = false;
  bool quiet = false;
};

int run(const OptimizeOptions& o) {
  gaitopt::OptimisationProblem problem = gaitopt::load_optimisation_problem(o.problem);
  const double speed = o.speed.value_or(problem.description.speed);
  if (!(speed > 0.0)) throw ConfigError("--speed must be > 0 m/s");
  gaitopt::OptimiseOptions options = optimise_options(o.solver, o.max_time, o.max_iterations, o.derivatives);
  options.derivative_test = o.derivative_test;
  const std::string solver_name = o.solver.value_or(problem.description.solver.name);
  std::unique_ptr<opt::Solver> solver = solvers::make_solver(solver_name);

  std::ostream& log = o.json ? std::cerr : std::cout;
  gaitopt::GaitPoint start;
  if (!o.init.empty()) {
    start = gaitopt::gait_from_table(io::read_gait_table(o.init), *problem.closed_loop);
    if (!o.quiet) log << "starting gait: " << o.init << "\n";
  } else {
    gaitopt::GuessReport guess;
    start = gaitopt::initial_gait(problem, speed, &guess);
    if (!o.quiet)
      for (const auto& note : guess.notes) log << "initial guess (" << guess.method << "): " << note << "\n";
  }
  InterruptGuard guard;
  if (!o.quiet)
    options.progress = [&log](const opt::IterationProgress& p) {
      char line[160];
      std::snprintf(line, sizeof line, "iter %4d  objective %.8e  violation %.3e  %8.1f s\n", p.iteration, p.objective,
                    p.constraint_violation, p.elapsed_seconds);
      log << line << std::flush;
    };

  // Feasibility stages ([optimisation.solver] feasibility_stages): Levenberg–Marquardt solves, each
  // from the previous one's best point, the time limit shared with the main solve.
  const auto started = std::chrono::steady_clock::now();
  const double file_limit = problem.description.solver.max_time;
  const std::optional<double> limit =
      o.max_time ? o.max_time : (std::isfinite(file_limit) ? std::optional<double>(file_limit) : std::nullopt);
  const auto remaining = [&]() -> std::optional<double> {
    if (!limit) return std::nullopt;
    const double used = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    return std::max(*limit - used, 1e-3);
  };
  // One Levenberg–Marquardt solve (a feasibility stage or the polish) with the command's options.
  const auto solve_with_lm = [&](const gaitopt::GaitNlp& lm_nlp, std::optional<double> max_time,
                                 const gaitopt::AcceptanceCriteria& lm_criteria, bool refine) {
    gaitopt::OptimiseOptions lm_options = options;
    lm_options.solver = "lm";
    lm_options.derivative_test = false;
    lm_options.max_time = max_time;
    lm_options.refine_periodic_start = refine;
    const std::unique_ptr<opt::Solver> lm = solvers::make_solver("lm");
    return gaitopt::optimise(lm_nlp, *lm, lm_options, lm_criteria);
  };
  const auto& stages = problem.description.solver.feasibility_stages;
  const double speed_step = problem.description.solver.feasibility_speed_step;
  double start_speed = std::nan("");  // of the latest stage's gait, when it simulated
  for (size_t k = 0; k < stages.size(); ++k) {
    gaitopt::OptimisationDescription staged = problem.description;
    staged.constraints = gaitopt::relaxed(staged.constraints, stages[k]);
    std::string relaxed_names;
    for (const auto& g : stages[k]) relaxed_names += (relaxed_names.empty() ? "" : ", ") + g;
    const auto solve_stage = [&](double target, const gaitopt::GaitPoint& from) {
      const gaitopt::GaitNlp stage_nlp(problem.closed_loop, staged, target, from);
      if (!o.quiet)
        log << "feasibility stage " << k + 1 << " of " << stages.size() << " (lm"
            << (relaxed_names.empty() ? ", every constraint" : ", relaxed: " + relaxed_names)
            << (staged.constraints.speed ? ", speed " + std::to_string(target) + " m/s" : std::string()) << "): "
            << stage_nlp.problem().num_constraints() << " constraints\n";
      gaitopt::OptimisationDescription judged = staged;
      judged.speed = target;
      gaitopt::OptimiseResult r = solve_with_lm(stage_nlp, remaining(), gaitopt::default_criteria(judged), false);
      const opt::Solution& reached = !r.solve.best_point.empty() ? r.solve.best_point : r.solve.final_point;
      if (!o.quiet) {
        log << "feasibility stage " << k + 1 << ": " << opt::to_string(r.solve.status) << " (" << r.solve.solver_status
            << "), " << r.solve.iterations << " iterations";
        if (!reached.empty() && reached.max_violation() > 0.0)
          log << ", largest violation " << reached.max_violation() << " in '" << reached.most_violated_set() << "'";
        if (r.acceptance.metrics.simulated) log << ", speed " << r.acceptance.metrics.speed << " m/s";
        log << "\n";
      }
      return r;
    };
    // Speed continuation from the last feasible gait: the target moves towards the goal by at
    // most speed_step; a target that stalls is retried at half the distance, down to an eighth.
    if (staged.constraints.speed && std::isfinite(start_speed) && std::abs(start_speed - speed) > speed_step) {
      gaitopt::GaitPoint feasible = start;
      double feasible_speed = start_speed, step = speed_step;
      while (std::abs(speed - feasible_speed) > speed_step && step >= speed_step / 8 && !interrupt_flag() &&
             remaining().value_or(1e9) > 1.0) {
        const double target = feasible_speed + std::copysign(step, speed - feasible_speed);
        const gaitopt::OptimiseResult r = solve_stage(target, feasible);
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
    // The goal speed (or no speed constraint). A stage that fails still hands on its best point;
    // the main solve reports what remains.
    const gaitopt::OptimiseResult r = solve_stage(speed, start);
    start = r.best;
    start_speed = r.acceptance.metrics.simulated ? r.acceptance.metrics.speed : std::nan("");
  }
  options.max_time = remaining();
  // The polish gets a share of the time limit: min(120 s, 20 %) of what is left.
  const bool polish = problem.description.solver.polish && solver->name() != "lm";
  std::optional<double> polish_reserve;
  if (polish && options.max_time) {
    polish_reserve = std::min(120.0, 0.2 * *options.max_time);
    options.max_time = *options.max_time - *polish_reserve;
  }

  const gaitopt::GaitNlp nlp(problem.closed_loop, problem.description, speed, start);
  if (!o.quiet)
    log << "NLP: " << nlp.problem().num_variables() << " variables, " << nlp.problem().num_constraints()
        << " constraints, " << nlp.phases().size() << " phases; solver " << solver->name() << ", target speed "
        << speed << " m/s\n";
  const gaitopt::AcceptanceCriteria criteria = gaitopt::default_criteria(problem.description);
  gaitopt::OptimiseResult result = gaitopt::optimise(nlp, *solver, options, criteria);
  const opt::SolveResult& s = result.solve;
  // Polish ([optimisation.solver] polish): when the main solver did not converge, an lm solve
  // with every constraint from its best point. A feasible polished point replaces the best point
  // in the output; the cost is not minimised further, so the exit code still says "not converged".
  std::optional<double> polished_violation;  // of the point written, when the polish replaced it
  if (polish && !s.succeeded() && !interrupt_flag()) {
    const gaitopt::GaitNlp polish_nlp(problem.closed_loop, problem.description, speed, result.best);
    if (!o.quiet) log << "polish (lm, every constraint) from the best point of " << solver->name() << "\n";
    const gaitopt::OptimiseResult polished = solve_with_lm(polish_nlp, polish_reserve, criteria, true);
    if (!o.quiet)
      log << "polish: " << opt::to_string(polished.solve.status) << " (" << polished.solve.solver_status << ")\n";
    if (polished.solve.succeeded()) {
      result.best = polished.best;
      result.best_cost = polished.best_cost;
      result.acceptance = polished.acceptance;
      result.refinement = polished.refinement;
      polished_violation = polished.solve.final_point.max_violation();
    }
  }

  const io::GaitTable table = gaitopt::make_gait_table(problem, nlp, result.best, result.acceptance, &s);
  io::write_gait_table(table, o.output);

  const opt::Solution& best = !s.best_point.empty() ? s.best_point : s.final_point;
  const bool converged = s.succeeded();
  if (s.derivative_test.ran && !o.quiet) {
    log << "derivative test (Ipopt, first order, at the initial point): " << s.derivative_test.errors
        << " entries flagged\n";
    for (size_t i = 0; i < s.derivative_test.findings.size() && i < 20; ++i)
      log << "  " << s.derivative_test.findings[i] << "\n";
  }
  const bool accepted = result.acceptance.passed;
  if (o.json) {
    nlohmann::json j;
    j["status"] = std::string(opt::to_string(s.status));
    j["solver"] = s.solver;
    j["solver_status"] = s.solver_status;
    j["message"] = s.message;
    j["iterations"] = s.iterations;
    j["evaluations"] = {{"objective", s.evaluations.objective}, {"gradient", s.evaluations.gradient},
                        {"constraints", s.evaluations.constraints}, {"jacobian", s.evaluations.jacobian},
                        {"points", s.evaluations.points}};
    j["wall_time"] = s.wall_time;
    j["cost"] = result.best_cost;
    j["cost_kind"] = gaitopt::to_string(problem.description.cost.kind);
    j["max_violation"] = best.empty() ? nullptr : nlohmann::json(best.max_violation());
    j["most_violated_set"] = best.empty() ? "" : best.most_violated_set();
    j["polished_violation"] = polished_violation ? nlohmann::json(*polished_violation) : nullptr;
    j["converged"] = converged;
    j["accepted"] = accepted;
    nlohmann::json checks = nlohmann::json::array();
    for (const auto& c : result.acceptance.checks)
      checks.push_back({{"name", c.name}, {"passed", c.passed}, {"value", c.value}, {"detail", c.detail}});
    j["checks"] = checks;
    if (s.derivative_test.ran)
      j["derivative_test"] = {{"errors", s.derivative_test.errors}, {"findings", s.derivative_test.findings}};
    nlohmann::json metrics;
    for (Eigen::Index i = 0; i < table.metrics.size(); ++i) metrics[table.metrics.names[static_cast<size_t>(i)]] = table.metrics.values[i];
    j["metrics"] = metrics;
    j["output"] = o.output;
    std::cout << j.dump(2) << "\n";
  } else {
    log << "status: " << opt::to_string(s.status) << " (" << s.solver_status << ")"
        << (s.message.empty() ? "" : ": " + s.message) << "\n";
    log << "iterations " << s.iterations << ", model points " << s.evaluations.points << ", wall time " << s.wall_time
        << " s\n";
    if (!best.empty())
      log << "best point: cost " << result.best_cost << ", largest violation " << best.max_violation()
          << (best.most_violated_set().empty() ? "" : " in '" + best.most_violated_set() + "'") << "\n";
    if (polished_violation)
      log << "polished to a feasible point: largest violation " << *polished_violation
          << " (the point written; its cost is not minimised)\n";
    const gaitopt::PeriodicRefinement& refined = result.refinement;
    if (refined.newton_steps > 0 || !refined.message.empty())
      log << "periodic start (single shooting, parameters held): max |P(x) - x| " << refined.initial_error << " -> "
          << refined.final_error << " in " << refined.newton_steps << " Newton steps"
          << (refined.converged ? "" : "; not used: " + refined.message) << "\n";
    for (const auto& c : result.acceptance.checks) log << (c.passed ? "  ok    " : "  FAIL  ") << c.name << ": " << c.detail << "\n";
    log << "wrote " << o.output << (converged && accepted ? "" : " (best point; not an accepted gait)") << "\n";
  }
  if (converged && accepted) return static_cast<int>(ExitCode::ok);
  if (s.status == opt::SolveStatus::evaluation_error && s.evaluation_exception) return static_cast<int>(opt::exit_code(s));
  return static_cast<int>(ExitCode::failure);
}

}  // namespace

void register_optimize(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<OptimizeOptions>();
  CLI::App* sub = app.add_subcommand("optimize", "Design a periodic gait by optimisation (docs/optimisation-problems.md)");
  // No CLI::ExistingFile checks: a missing input file is exit 66 (no input), not a usage error.
  sub->add_option("problem", options->problem, "Problem file (TOML) with an [optimisation] section")->required();
  sub->add_option("-o,--output", options->output, "Gait table to write (HDF5), also when the solve fails")->required();
  sub->add_option("--speed", options->speed, "Target average speed in m/s (overrides optimisation.speed)");
  sub->add_option("--solver", options->solver, "ipopt, nlopt-slsqp, nlopt-cobyla, or lm (feasibility only) (overrides optimisation.solver.name)")
      ->check(CLI::IsMember({"ipopt", "nlopt-slsqp", "nlopt-cobyla", "lm"}));
  sub->add_option("--init", options->init, "Start from an earlier gait table written by gait optimize");
  sub->add_option("--max-time", options->max_time, "Wall-time limit in s; the best point is written when it is hit");
  sub->add_option("--max-iterations", options->max_iterations, "Iteration limit (NLopt: evaluations)");
  sub->add_option("--derivatives", options->derivatives, "exact (default), forward or central finite differences")
      ->check(CLI::IsMember({"exact", "forward", "central"}));
  sub->add_flag("--derivative-test", options->derivative_test, "Run Ipopt's derivative checker at the initial point");
  sub->add_flag("--json", options->json, "Print a JSON summary on stdout (progress goes to stderr)");
  sub->add_flag("-q,--quiet", options->quiet, "No progress output");
  sub->footer(
      "Exit codes: 0 converged and the gait passed its acceptance checks; 1 not converged or a check failed (the best "
      "point is written anyway); 65/66/78 bad problem file, missing input, bad options.");
  sub->callback([options, &commands]() { commands.action = [options]() { return run(*options); }; });
}

}  // namespace gait::cli
