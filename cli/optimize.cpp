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
#include "gait/gaitopt/design.hpp"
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
  std::optional<std::string> formulation;
  std::string init;
  std::optional<double> max_time;
  std::optional<int> max_iterations;
  std::string derivatives;
  bool derivative_test = false;
  std::optional<double> derivative_test_step;
  std::optional<double> rel_tol, abs_tol;
  int jobs = 0;  // 0: one thread per core
  bool json = false;
  bool quiet = false;
};

int run(const OptimizeOptions& o) {
  gaitopt::OptimisationProblem problem = gaitopt::load_optimisation_problem(o.problem);
  if (o.rel_tol) problem.description.simulation.rel_tol = *o.rel_tol;
  if (o.abs_tol) problem.description.simulation.abs_tol = *o.abs_tol;
  problem.description.simulation.threads = o.jobs;
  if (o.formulation) problem.description.formulation = *gaitopt::formulation_from_string(*o.formulation);
  if (o.derivative_test_step) {
    if (!o.derivative_test) throw ConfigError("--derivative-test-step needs --derivative-test");
    gaitopt::SolverSettings& settings = problem.description.solver;
    const std::string solver = o.solver.value_or(settings.name);
    (solver == settings.name ? settings.options : settings.options_by_solver[solver])["derivative_test_perturbation"] =
        *o.derivative_test_step;
  }
  const double speed = o.speed.value_or(problem.description.speed);
  if (!(speed > 0.0)) throw ConfigError("--speed must be > 0 m/s");
  gaitopt::OptimiseOptions options = optimise_options(o.solver, o.max_time, o.max_iterations, o.derivatives);
  options.derivative_test = o.derivative_test;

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

  gaitopt::DesignOptions design_options;
  design_options.solve = options;
  if (!o.quiet) design_options.log = [&log](const std::string& line) { log << line << "\n" << std::flush; };
  const gaitopt::SolverFactory factory = [](const std::string& name) { return solvers::make_solver(name); };
  gaitopt::DesignResult design = gaitopt::design_gait(problem, speed, std::move(start), design_options, factory);
  const gaitopt::GaitNlp& nlp = *design.nlp;
  const gaitopt::OptimiseResult& result = design.result;
  const opt::SolveResult& s = result.solve;
  const std::optional<double>& polished_violation = design.polished_violation;

  const io::GaitTable table = gaitopt::make_gait_table(problem, nlp, result.best, result.acceptance, &s);
  io::write_gait_table(table, o.output);

  const opt::Solution& best = !s.best_point.empty() ? s.best_point : s.final_point;
  const bool converged = s.succeeded();
  // The checker runs in the main (Ipopt) solve; a finishing solve's result would not hold it.
  const opt::SolverDerivativeTest& derivative_test =
      design.main_solve ? design.main_solve->derivative_test : s.derivative_test;
  if (derivative_test.ran && !o.quiet) {
    log << "derivative test (Ipopt, first order, at the initial point): " << derivative_test.errors
        << " entries flagged\n";
    for (size_t i = 0; i < derivative_test.findings.size() && i < 20; ++i)
      log << "  " << derivative_test.findings[i] << "\n";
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
    j["formulation"] = gaitopt::to_string(problem.description.formulation);
    j["max_violation"] = best.empty() ? nullptr : nlohmann::json(best.max_violation());
    j["most_violated_set"] = best.empty() ? "" : best.most_violated_set();
    j["polished_violation"] = polished_violation ? nlohmann::json(*polished_violation) : nullptr;
    if (design.main_solve)
      j["main_solve"] = {{"solver", design.main_solve->solver},
                         {"status", std::string(opt::to_string(design.main_solve->status))},
                         {"solver_status", design.main_solve->solver_status},
                         {"iterations", design.main_solve->iterations},
                         {"wall_time", design.main_solve->wall_time}};
    j["converged"] = converged;
    j["accepted"] = accepted;
    nlohmann::json checks = nlohmann::json::array();
    for (const auto& c : result.acceptance.checks)
      checks.push_back({{"name", c.name}, {"passed", c.passed}, {"value", c.value}, {"detail", c.detail}});
    j["checks"] = checks;
    if (derivative_test.ran)
      j["derivative_test"] = {{"errors", derivative_test.errors}, {"findings", derivative_test.findings}};
    nlohmann::json metrics;
    for (Eigen::Index i = 0; i < table.metrics.size(); ++i) metrics[table.metrics.names[static_cast<size_t>(i)]] = table.metrics.values[i];
    j["metrics"] = metrics;
    j["output"] = o.output;
    std::cout << j.dump(2) << "\n";
  } else {
    if (design.main_solve)
      log << "main solve (" << design.main_solve->solver << "): " << opt::to_string(design.main_solve->status) << " ("
          << design.main_solve->solver_status << "), " << design.main_solve->iterations << " iterations, "
          << design.main_solve->wall_time << " s; then " << s.solver << "\n";
    log << "status: " << opt::to_string(s.status) << " (" << s.solver_status << ")"
        << (s.message.empty() || s.message == s.solver_status ? "" : ": " + s.message) << "\n";
    log << "iterations " << s.iterations << ", model points " << s.evaluations.points << ", wall time " << s.wall_time
        << " s\n";
    if (!best.empty())
      log << "best point: cost " << result.best_cost << ", largest violation " << best.max_violation()
          << (best.most_violated_set().empty() ? "" : " in '" + best.most_violated_set() + "'") << "\n";
    if (polished_violation && !design.main_solve)
      log << "polished to a feasible point: largest violation " << *polished_violation
          << " (the point written; its cost is not minimised)\n";
    const gaitopt::PeriodicRefinement& refined = result.refinement;
    if (refined.newton_steps > 0 || !refined.message.empty())
      log << "periodic start (single shooting, parameters held): max |P(x) - x| " << refined.initial_error << " -> "
          << refined.final_error << " in " << refined.newton_steps << " Newton steps"
          << (refined.converged ? "" : "; not used: " + refined.message) << "\n";
    for (const auto& c : result.acceptance.checks) log << (c.passed ? "  ok    " : "  FAIL  ") << c.name << ": " << c.detail << "\n";
    const char* what = converged && accepted ? ""
                       : accepted            ? " (best point: it passes every check, but the solver did not converge)"
                                             : " (best point; not an accepted gait)";
    log << "wrote " << o.output << what << "\n";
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
  sub->add_option("--solver", options->solver, "ipopt, nlopt-slsqp, nlopt-cobyla, fpsqp (feasible-path SQP), or lm (feasibility only) (overrides optimisation.solver.name)")
      ->check(CLI::IsMember(solvers::solver_names()));
  sub->add_option("--formulation", options->formulation,
                  "multiple_shooting (simulated phases) or zero_dynamics (one-domain walking by quadrature on the zero "
                  "dynamics) (overrides optimisation.formulation)")
      ->check(CLI::IsMember({"multiple_shooting", "zero_dynamics"}));
  sub->add_option("--init", options->init, "Start from an earlier gait table written by gait optimize");
  sub->add_option("--max-time", options->max_time, "Wall-time limit in s; the best point is written when it is hit");
  sub->add_option("--max-iterations", options->max_iterations, "Iteration limit (NLopt: evaluations)");
  sub->add_option("--derivatives", options->derivatives, "exact (default), forward or central finite differences")
      ->check(CLI::IsMember({"exact", "forward", "central"}));
  sub->add_flag("--derivative-test", options->derivative_test, "Run Ipopt's derivative checker at the initial point");
  sub->add_option("--derivative-test-step", options->derivative_test_step,
                  "Relative step of the checker's forward differences (Ipopt derivative_test_perturbation)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--rtol", options->rel_tol, "CVODES relative tolerance of the step simulations (overrides optimisation.simulation.rel_tol)")
      ->check(CLI::PositiveNumber);
  sub->add_option("-J,--jobs", options->jobs,
                  "Threads simulating the phases of a step concurrently (default: the machine's cores; the result does not depend on it)")
      ->check(CLI::Range(1, 256));
  sub->add_option("--atol", options->abs_tol, "CVODES absolute tolerance (overrides optimisation.simulation.abs_tol)")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--json", options->json, "Print a JSON summary on stdout (progress goes to stderr)");
  sub->add_flag("-q,--quiet", options->quiet, "No progress output");
  sub->footer(
      "Exit codes: 0 converged and the gait passed its acceptance checks; 1 not converged or a check failed (the best "
      "point is written anyway); 65/66/78 bad problem file, missing input, bad options.");
  sub->callback([options, &commands]() { commands.action = [options]() { return run(*options); }; });
}

}  // namespace gait::cli
