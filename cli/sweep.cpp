// gait sweep: a gait library over a grid of speeds by warm-started optimisations
// (docs/gait-library.md). Parallel solves run as child processes of this executable, never as
// threads: Ipopt 3.11 with MUMPS is not thread-safe.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "interrupt.hpp"
#include "optimise_options.hpp"
#include "gait/errors.hpp"
#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/gaitopt/design.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/io/gait_library.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/solvers/factory.hpp"

extern char** environ;

namespace gait::cli {
namespace {

namespace fs = std::filesystem;


struct SweepOptions {
  std::string problem;
  std::string output;
  std::string speeds;
  std::string shard;
  int jobs = 1;
  std::optional<std::string> solver;
  std::optional<double> max_time;
  std::optional<int> max_iterations;
  std::string derivatives;
  std::string init;  ///< gait table the first solve (of each block) starts from
  bool accept_checked = false;  ///< keep gaits that pass every check although their solve stopped on a limit
  bool quiet = false;
  bool worker = false;  ///< started by another sweep's --jobs: per-speed lines only, no summary
};

// 12 significant digits: grid speeds computed as a + k·step print (and compare) as written.
std::string speed_text(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", v);
  return buffer;
}

std::string exact_text(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

double parse_number(const std::string& text, const std::string& what) {
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(value))
    throw ConfigError("--speeds: " + what + " '" + text + "' is not a number");
  return value;
}

// "FIRST:LAST:STEP" (LAST included when the grid reaches it within 1e-9 steps) or "V1,V2,…".
std::vector<double> parse_speeds(const std::string& spec) {
  std::vector<double> speeds;
  if (spec.find(':') != std::string::npos) {
    std::vector<std::string> parts;
    std::stringstream in(spec);
    for (std::string part; std::getline(in, part, ':');) parts.push_back(part);
    if (parts.size() != 3) throw ConfigError("--speeds '" + spec + "': expected FIRST:LAST:STEP or V1,V2,...");
    const double first = parse_number(parts[0], "FIRST"), last = parse_number(parts[1], "LAST"),
                 step = parse_number(parts[2], "STEP");
    if (!(step > 0.0)) throw ConfigError("--speeds '" + spec + "': STEP must be > 0");
    if (!(last >= first)) throw ConfigError("--speeds '" + spec + "': LAST must be >= FIRST");
    const double count = std::floor((last - first) / step + 1e-9);
    if (count > 10000) throw ConfigError("--speeds '" + spec + "': more than 10000 speeds");
    for (int k = 0; k <= static_cast<int>(count); ++k)
      speeds.push_back(std::stod(speed_text(first + k * step)));
  } else {
    std::stringstream in(spec);
    for (std::string part; std::getline(in, part, ',');) speeds.push_back(parse_number(part, "speed"));
  }
  if (speeds.empty()) throw ConfigError("--speeds '" + spec + "': no speed");
  for (std::size_t i = 0; i < speeds.size(); ++i) {
    if (!(speeds[i] > 0.0)) throw ConfigError("--speeds: speed " + speed_text(speeds[i]) + " m/s is not > 0");
    if (i > 0 && !(speeds[i] > speeds[i - 1]))
      throw ConfigError("--speeds: speeds must be strictly increasing (" + speed_text(speeds[i - 1]) + " then " +
                        speed_text(speeds[i]) + ")");
  }
  return speeds;
}

// Shard I of N (1-based) is the contiguous block [⌊(I−1)K/N⌋, ⌊IK/N⌋) of the K grid speeds, so
// that within a shard every warm start comes from the neighbouring grid speed.
std::vector<double> shard_of(const std::vector<double>& grid, const std::string& spec) {
  if (spec.empty()) return grid;
  const auto slash = spec.find('/');
  int index = 0, count = 0;
  try {
    std::size_t used_i = 0, used_n = 0;
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    index = std::stoi(spec.substr(0, slash), &used_i);
    count = std::stoi(spec.substr(slash + 1), &used_n);
    if (used_i != slash || used_n != spec.size() - slash - 1) throw std::invalid_argument("trailing text");
  } catch (const std::exception&) {
    throw ConfigError("--shard '" + spec + "': expected I/N with integers 1 <= I <= N");
  }
  if (count < 1 || index < 1 || index > count)
    throw ConfigError("--shard '" + spec + "': expected I/N with 1 <= I <= N");
  const std::size_t k = grid.size();
  if (static_cast<std::size_t>(count) > k)
    throw ConfigError("--shard '" + spec + "': " + std::to_string(count) + " shards for a grid of " +
                      std::to_string(k) + " speeds (every shard needs at least one)");
  const std::size_t begin = static_cast<std::size_t>(index - 1) * k / static_cast<std::size_t>(count);
  const std::size_t end = static_cast<std::size_t>(index) * k / static_cast<std::size_t>(count);
  return {grid.begin() + static_cast<std::ptrdiff_t>(begin), grid.begin() + static_cast<std::ptrdiff_t>(end)};
}

std::string join_speeds(const std::vector<double>& speeds, const std::string& separator,
                        std::string (*format)(double)) {
  std::string out;
  for (std::size_t i = 0; i < speeds.size(); ++i) out += (i ? separator : "") + format(speeds[i]);
  return out;
}

// Keeps HDF5 attributes and terminal lines readable when a model exception is long.
std::string shortened(std::string text) {
  constexpr std::size_t kMax = 2000;
  if (text.size() > kMax) text = text.substr(0, kMax) + " ...";
  return text;
}

struct SpeedOutcome {
  bool accepted = false;
  bool converged = false;   ///< the NLP solve converged
  bool warm_start = false;  ///< converged, or accepted: good enough to warm-start a neighbour
  std::string solve_status;  ///< how the solve ended (opt::to_string)
  gaitopt::GaitPoint point;
  std::optional<io::GaitTable> table;
  io::FailedSpeed failure;
};


// One optimisation at `speed` from `warm` (or the problem's initial guess). Bad options
// (ConfigError) are fatal for the whole sweep; any other failure is this speed's outcome.
SpeedOutcome solve_speed(const gaitopt::OptimisationProblem& problem, double speed,
                         const gaitopt::GaitPoint* warm, const SweepOptions& o) {
  SpeedOutcome outcome;
  outcome.failure.speed = speed;
  try {
    gaitopt::GaitPoint start = warm ? *warm : gaitopt::initial_gait(problem, speed);
    gaitopt::DesignOptions design_options;
    design_options.solve = optimise_options(o.solver, o.max_time, o.max_iterations, o.derivatives);
    const gaitopt::SolverFactory factory = [](const std::string& name) { return solvers::make_solver(name); };
    const gaitopt::DesignResult design =
        gaitopt::design_gait(problem, speed, std::move(start), design_options, factory);
    const gaitopt::GaitNlp& nlp = *design.nlp;
    const gaitopt::OptimiseResult& result = design.result;
    const opt::SolveResult& s = result.solve;
    outcome.converged = s.succeeded();
    outcome.accepted = (outcome.converged || o.accept_checked) && result.acceptance.passed;
    outcome.warm_start = outcome.converged || outcome.accepted;
    outcome.solve_status = std::string(opt::to_string(s.status));
    outcome.point = result.best;
    if (outcome.accepted) {
      outcome.table = gaitopt::make_gait_table(problem, nlp, result.best, result.acceptance, &s);
      return outcome;
    }
    std::string failed_checks;
    for (const auto& c : result.acceptance.checks)
      if (!c.passed) failed_checks += (failed_checks.empty() ? " " : "; ") + c.name + " (" + c.detail + ")";
    if (!outcome.converged) {
      outcome.failure.status = outcome.solve_status;
      outcome.failure.reason = "solver " + s.solver + " ended with " + outcome.failure.status + " (" +
                               s.solver_status + ") after " + std::to_string(s.iterations) + " iterations" +
                               (s.message.empty() ? "" : ": " + s.message);
      if (o.accept_checked) outcome.failure.reason += "; acceptance checks failed:" + failed_checks;
    } else {
      outcome.failure.status = "rejected";
      outcome.failure.reason = "converged, but acceptance checks failed:" + failed_checks;
    }
  } catch (const ConfigError&) {
    throw;
  } catch (const std::exception& e) {
    outcome.converged = outcome.accepted = outcome.warm_start = false;
    outcome.failure.status = "error";
    outcome.failure.reason = e.what();
  }
  outcome.failure.reason = shortened(outcome.failure.reason);
  return outcome;
}

io::GaitLibrary empty_library(const gaitopt::OptimisationProblem& problem) {
  io::GaitLibrary library;
  library.robot_name = problem.plant->description().name;
  library.problem_name = fs::path(problem.file).stem().string();
  return library;
}

// Solves `speeds` in this process. The first solve is at the speed closest to the problem's own
// target speed (where its initial guess is meant to work); the sweep then walks up and down the
// grid from there, each solve warm-started from the nearest converged (or accepted) speed on its way back to
// the first one (`init`, or the initial guess when that is null, while there is none).
io::GaitLibrary sweep_here(const gaitopt::OptimisationProblem& problem, const std::vector<double>& speeds,
                           const gaitopt::GaitPoint* init, const SweepOptions& o) {
  std::size_t seed = 0;
  for (std::size_t i = 1; i < speeds.size(); ++i)
    if (std::abs(speeds[i] - problem.description.speed) < std::abs(speeds[seed] - problem.description.speed)) seed = i;
  std::vector<std::optional<SpeedOutcome>> outcomes(speeds.size());

  const auto run = [&](std::size_t i, const std::optional<std::size_t>& from) {
    if (interrupt_flag().load()) return;
    const gaitopt::GaitPoint* warm = from ? &outcomes[*from]->point : init;
    const auto started = std::chrono::steady_clock::now();
    outcomes[i] = solve_speed(problem, speeds[i], warm, o);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    if (o.quiet) return;
    const SpeedOutcome& r = *outcomes[i];
    std::ostringstream line;
    line.precision(3);
    line << "sweep: " << speed_text(speeds[i]) << " m/s: "
         << (!r.accepted   ? "FAILED " + r.failure.status
             : r.converged ? std::string("accepted")
                           : "accepted, not converged (" + r.solve_status + ")")
         << " in " << std::fixed << seconds << " s, "
         << (from   ? "warm start from " + speed_text(speeds[*from]) + " m/s"
             : init ? "start from " + o.init
                    : std::string("initial guess"));
    if (!r.accepted) line << ": " << r.failure.reason;
    std::cout << line.str() << "\n" << std::flush;
  };
  const auto sweep_from_seed = [&](auto next, auto in_range) {
    std::optional<std::size_t> warm;
    if (outcomes[seed] && outcomes[seed]->warm_start) warm = seed;
    for (std::size_t i = next(seed); in_range(i); i = next(i)) {
      run(i, warm);
      if (outcomes[i] && outcomes[i]->warm_start) warm = i;
    }
  };
  run(seed, std::nullopt);
  sweep_from_seed([](std::size_t i) { return i + 1; }, [&](std::size_t i) { return i < speeds.size(); });
  sweep_from_seed([](std::size_t i) { return i - 1; }, [&](std::size_t i) { return i < seed; });  // wraps below 0

  io::GaitLibrary library = empty_library(problem);
  for (std::size_t i = 0; i < speeds.size(); ++i) {
    if (outcomes[i] && outcomes[i]->accepted) {
      library.speeds.push_back(speeds[i]);
      library.gaits.push_back(std::move(*outcomes[i]->table));
    } else if (outcomes[i]) {
      library.failures.push_back(outcomes[i]->failure);
    } else {
      library.failures.push_back({speeds[i], "interrupted", "the sweep was interrupted before this speed was solved"});
    }
  }
  return library;
}

std::string describe_wait_status(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "was killed by signal " + std::to_string(WTERMSIG(status));
  return "ended with wait status " + std::to_string(status);
}

// Runs `blocks` in child processes of this executable (`gait sweep … --speeds <block> --jobs 1`),
// all at once, and merges what they wrote. A worker that dies or writes no readable library has
// its speeds recorded as failures ("worker_failed").
io::GaitLibrary sweep_in_workers(const gaitopt::OptimisationProblem& problem,
                                 const std::vector<std::vector<double>>& blocks, const SweepOptions& o) {
  const fs::path output(o.output);
  const fs::path dir = output.has_parent_path() ? output.parent_path() : fs::path(".");
  std::random_device random;
  const std::string stem = "." + output.filename().string() + ".worker-" + std::to_string(::getpid()) + "-" +
                           std::to_string(random() % 1000000u);
  struct Worker {
    pid_t pid = -1;
    fs::path file;
    std::vector<double> speeds;
    int status = 0;
  };
  std::vector<Worker> workers;
  const auto remove_files = [&workers] {
    std::error_code ignored;
    for (const Worker& w : workers) fs::remove(w.file, ignored);
  };
  for (std::size_t j = 0; j < blocks.size(); ++j) {
    Worker w;
    w.file = dir / (stem + "-" + std::to_string(j + 1) + ".h5");
    w.speeds = blocks[j];
    std::vector<std::string> args = {"gait", "sweep", o.problem, "--speeds", join_speeds(blocks[j], ",", exact_text),
                                      "-o", w.file.string(), "--jobs", "1", "--worker"};
    if (o.solver) args.insert(args.end(), {"--solver", *o.solver});
    if (o.max_time) args.insert(args.end(), {"--max-time", exact_text(*o.max_time)});
    if (o.max_iterations) args.insert(args.end(), {"--max-iterations", std::to_string(*o.max_iterations)});
    if (!o.derivatives.empty()) args.insert(args.end(), {"--derivatives", o.derivatives});
    if (!o.init.empty()) args.insert(args.end(), {"--init", o.init});
    if (o.accept_checked) args.push_back("--accept-checked");
    if (o.quiet) args.push_back("--quiet");
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int error = ::posix_spawn(&w.pid, "/proc/self/exe", nullptr, nullptr, argv.data(), environ);
    if (error != 0) {
      for (const Worker& started : workers) ::waitpid(started.pid, nullptr, 0);
      remove_files();
      throw Error(ExitCode::software, "cannot start a worker process: " + std::string(std::strerror(error)));
    }
    workers.push_back(std::move(w));
  }
  std::vector<io::GaitLibrary> parts;
  std::vector<std::string> names;
  io::GaitLibrary lost = empty_library(problem);
  for (Worker& w : workers) {
    while (::waitpid(w.pid, &w.status, 0) < 0 && errno == EINTR) {
    }
    const bool finished = WIFEXITED(w.status) && (WEXITSTATUS(w.status) == 0 || WEXITSTATUS(w.status) == 1);
    std::string reason;
    if (finished) {
      try {
        parts.push_back(io::read_gait_library(w.file));
        names.push_back("worker for " + join_speeds(w.speeds, ", ", speed_text) + " m/s");
        continue;
      } catch (const Error& e) {
        reason = "its library cannot be read: " + std::string(e.what());
      }
    }
    const std::string what = "the worker process for " + join_speeds(w.speeds, ", ", speed_text) + " m/s " +
                             describe_wait_status(w.status) + (reason.empty() ? "" : "; " + reason);
    std::cerr << "gait sweep: " << what << "\n";
    for (double v : w.speeds) lost.failures.push_back({v, "worker_failed", shortened(what)});
  }
  remove_files();
  if (!lost.failures.empty()) {
    parts.push_back(std::move(lost));
    names.push_back("failed workers");
  }
  io::GaitLibrary merged = io::merge_gait_libraries(parts, names);
  merged.robot_name = empty_library(problem).robot_name;
  merged.problem_name = empty_library(problem).problem_name;
  return merged;
}

int run_sweep(const SweepOptions& o) {
  const auto started = std::chrono::steady_clock::now();
  const std::vector<double> grid = parse_speeds(o.speeds);
  const std::vector<double> speeds = shard_of(grid, o.shard);
  if (o.jobs < 1) throw ConfigError("--jobs must be >= 1");
  // Load before spawning: a bad problem file is reported once, with its own exit code.
  gaitopt::OptimisationProblem problem = gaitopt::load_optimisation_problem(o.problem);
  // One process uses every core for the phases of its step; worker processes share the cores
  // between them, one each.
  problem.description.simulation.threads = o.worker ? 1 : 0;
  // Read here, before any worker starts: a bad table is one error with its own exit code.
  std::optional<gaitopt::GaitPoint> init;
  if (!o.init.empty()) init = gaitopt::gait_from_table(io::read_gait_table(o.init), *problem.closed_loop);
  const fs::path output_dir = fs::path(o.output).has_parent_path() ? fs::path(o.output).parent_path() : fs::path(".");
  if (!fs::is_directory(output_dir))
    throw OutputError(ExitCode::cant_create, "cannot create '" + o.output + "': no directory '" + output_dir.string() + "'");

  const std::size_t jobs = std::min<std::size_t>(static_cast<std::size_t>(o.jobs), speeds.size());
  if (!o.quiet && !o.worker)
    std::cout << "gait sweep: " << speeds.size() << " speeds (" << join_speeds(speeds, ", ", speed_text) << " m/s)"
              << (o.shard.empty() ? "" : ", shard " + o.shard + " of a grid of " + std::to_string(grid.size()))
              << ", " << jobs << (jobs == 1 ? " process" : " worker processes") << "\n"
              << std::flush;
  InterruptGuard guard;
  io::GaitLibrary library;
  if (jobs == 1) {
    library = sweep_here(problem, speeds, init ? &*init : nullptr, o);
  } else {
    std::vector<std::vector<double>> blocks(jobs);
    for (std::size_t j = 0; j < jobs; ++j)
      blocks[j].assign(speeds.begin() + static_cast<std::ptrdiff_t>(j * speeds.size() / jobs),
                       speeds.begin() + static_cast<std::ptrdiff_t>((j + 1) * speeds.size() / jobs));
    library = sweep_in_workers(problem, blocks, o);
  }
  io::write_gait_library(library, o.output);

  const int code = static_cast<int>(library.failures.empty() ? ExitCode::ok : ExitCode::failure);
  if (o.worker) return code;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::ostringstream summary;
  summary.precision(3);
  summary << "gait sweep: " << library.gaits.size() << " of " << speeds.size() << " speeds gave an accepted gait, "
          << library.failures.size() << " failed; wrote " << o.output << " in " << std::fixed << seconds << " s\n";
  summary << "  solved: " << (library.speeds.empty() ? "none" : join_speeds(library.speeds, " ", speed_text)) << "\n";
  summary << "  failed:";
  if (library.failures.empty()) summary << " none";
  for (const auto& f : library.failures) summary << " " << speed_text(f.speed) << " (" << f.status << ")";
  std::cout << summary.str() << "\n";
  return code;
}

}  // namespace

void register_sweep(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<SweepOptions>();
  CLI::App* sub = app.add_subcommand("sweep", "Optimise gaits over a grid of speeds into a gait library (docs/gait-library.md)");
  // No CLI::ExistingFile check: a missing problem file is exit 66 (no input), not a usage error.
  sub->add_option("problem", options->problem, "Problem file (TOML) with an [optimisation] section")->required();
  sub->add_option("--speeds", options->speeds, "Speed grid in m/s: FIRST:LAST:STEP (LAST included) or V1,V2,...")
      ->required();
  sub->add_option("-o,--output", options->output, "Gait library to write (HDF5, atomically)")->required();
  sub->add_option("--shard", options->shard,
                  "I/N: solve only the I-th (1-based) of N contiguous blocks of the grid, e.g. a Slurm array task");
  sub->add_option("-j,--jobs", options->jobs, "Worker processes (default 1); each solves a contiguous block");
  sub->add_option("--solver", options->solver, "ipopt, nlopt-slsqp, nlopt-cobyla, fpsqp (feasible-path SQP), or lm (feasibility only) (overrides optimisation.solver.name)")
      ->check(CLI::IsMember(solvers::solver_names()));
  sub->add_option("--max-time", options->max_time, "Wall-time limit per speed in s");
  sub->add_option("--max-iterations", options->max_iterations, "Iteration limit per speed (NLopt: evaluations)");
  sub->add_option("--derivatives", options->derivatives, "exact (default), forward or central finite differences")
      ->check(CLI::IsMember({"exact", "forward", "central"}));
  sub->add_option("--init", options->init,
                  "Start the first solve (of each block) from this gait table instead of the initial guess");
  sub->add_flag("--accept-checked", options->accept_checked,
                "Also keep a gait that passes every acceptance check when its solve stopped on a limit (time, "
                "iterations) without converging; its solver status stays in the gait table");
  sub->add_flag("-q,--quiet", options->quiet, "Only the final summary");
  sub->add_flag("--worker", options->worker, "Internal: run as a worker of --jobs")->group("");
  sub->footer(
      "Exit codes: 0 every speed gave an accepted gait; 1 some speeds failed (the library is written with the\n"
      "solved gaits and the failures recorded in /library/failures); 65/66/78 bad problem file, missing input,\n"
      "bad options (--speeds, --shard, --jobs); 73 the library cannot be created; 64 usage.");
  sub->callback([options, &commands]() { commands.action = [options]() { return run_sweep(*options); }; });
}

}  // namespace gait::cli
