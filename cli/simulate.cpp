// gait simulate: closed-loop simulation of a gait for a number of steps (docs/hzd-controller.md).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>

#include "commands.hpp"
#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/pipeline.hpp"
#include "gait/analysis/settings.hpp"
#include "gait/errors.hpp"
#include "gait/hzd/problem.hpp"
#include "gait/io/atomic_file.hpp"
#include "gait/io/gait_table.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/io/robot_layout.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::cli {
namespace {

struct SimulateOptions {
  std::string input;
  int steps = 1;
  std::vector<std::string> perturb;
  std::string output;
  bool json = false;
  std::string controller;
  bool no_correction = false;
  double rel_tol = 1e-8;
  double abs_tol = 1e-10;
  double sample_dt = 0.002;
  std::string outer_loops = "none";
};

/// Step statistics from the event log: a step ends at each re-origin (touchdown) event.
struct StepSummary {
  std::vector<double> lengths;
  std::vector<double> times;
};

std::string format_number(double v, int digits = 4) {
  std::ostringstream s;
  s << std::setprecision(digits) << v;
  return s.str();
}

/// The VALUE of a --perturb NAME=VALUE item whose '=' is at `eq`.
double perturbation_value(const std::string& item, size_t eq) {
  try {
    size_t used = 0;
    const double value = std::stod(item.substr(eq + 1), &used);
    if (used != item.size() - eq - 1) throw std::invalid_argument("trailing characters");
    return value;
  } catch (const std::exception&) {
    throw Error(ExitCode::usage, "--perturb '" + item + "': '" + item.substr(eq + 1) + "' is not a number");
  }
}

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

/// Applies NAME=VALUE perturbations (added to a parameter or to a state entry q.<c> / dq.<c>).
void apply_perturbations(const std::vector<std::string>& items, const hzd::ClosedLoop& loop, Eigen::VectorXd& p,
                         Eigen::VectorXd& x0) {
  for (const auto& item : items) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0)
      throw Error(ExitCode::usage, "--perturb '" + item + "': expected NAME=VALUE (e.g. dq.q_Tor=0.3 or beta.torso_offset=0.02)");
    const std::string name = item.substr(0, eq);
    const double value = perturbation_value(item, eq);
    if (const auto i = loop.parameter_layout().find_entry(name)) {
      p[*i] += value;
    } else if (const auto j = loop.state_layout().find(name)) {
      x0[*j] += value;
    } else {
      throw Error(ExitCode::usage, "--perturb '" + item + "': '" + name +
                        "' is neither a parameter (alpha.<domain>.<output>.<k>, theta.<domain>.plus, "
                        "vc.<subphase>.<input>.stiffness, beta.<name>, ...) nor a state entry (q.<coordinate>, "
                        "dq.<coordinate>)");
    }
  }
}

bool is_gait_table(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".h5" || ext == ".hdf5";
}

/// `-o` takes a .csv trajectory or a gait table (.h5, .hdf5); anything else is a usage error.
void require_trajectory_output(const std::string& output) {
  if (output.empty() || is_gait_table(output) || std::filesystem::path(output).extension() == ".csv") return;
  throw Error(ExitCode::usage, "-o " + output + ": the extension must be .csv, .h5 or .hdf5");
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw NoInputError(path + ": cannot be opened for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// The closed-loop domain a step starts in: the one entered through the re-origin guard.
int step_start_domain(const hzd::ClosedLoop& loop) {
  for (int d = 0; d < loop.num_domains(); ++d) {
    const int g = loop.guard_index(d, loop.description().re_origin_guard);
    if (g >= 0) return loop.transition(d, g).next_domain;
  }
  throw ConfigError("no domain has the re-origin guard '" + loop.description().re_origin_guard + "'");
}

/// The gait of a gait table (as written by gait optimize, or by gait simulate -o *.h5): every
/// parameter as "p.<entry>" and the state at the start of the step as
/// "start.<domain>.q.<coordinate>" / ".dq.<coordinate>" in the domain entered at re-origin.
std::pair<int, Eigen::VectorXd> gait_from_table(const io::GaitTable& table, const std::string& path,
                                                const hzd::ClosedLoop& loop, Eigen::VectorXd& p) {
  auto missing_entry = [&](const std::string& name) {
    return DataError(path + ": the gait table has no parameter '" + name +
                     "' (simulate a table written by gait optimize or gait simulate -o for this problem)");
  };
  auto value = [&](const std::string& name) {
    const Eigen::Index i = table.parameters.find(name);
    if (i < 0) throw missing_entry(name);
    return table.parameters.values[i];
  };
  const auto& layout = loop.parameter_layout();
  p.resize(layout.size());
  for (int i = 0; i < layout.size(); ++i) p[i] = value("p." + layout.entry_name(i));
  const int domain = step_start_domain(loop);
  const int n = loop.plant().num_coordinates();
  std::string missing;
  const auto z = io::start_state(table, loop.plant().description(), loop.domain_name(domain), &missing);
  if (!z) throw missing_entry(missing);
  return {domain, loop.make_state(domain, z->head(n), z->tail(n), p)};
}

/// `with_accumulators`: also the acc.* state entries (not integrated when the outer loops run).
void write_csv(const std::string& path, const hzd::ClosedLoop& loop, const std::vector<sim::TrajectorySegment>& segments,
               bool with_accumulators = true) {
  std::vector<std::string> channels;
  std::set<std::string> seen;
  for (const auto& segment : segments)
    for (const auto& name : segment.output_names)
      if (seen.insert(name).second) channels.push_back(name);
  const auto& layout = loop.state_layout();
  const Eigen::Index state_columns =
      with_accumulators ? static_cast<Eigen::Index>(layout.names.size()) : static_cast<Eigen::Index>(layout.accumulator_offset);
  std::ostringstream out;
  out << std::setprecision(10);
  out << "t,domain";
  for (Eigen::Index i = 0; i < state_columns; ++i) out << "," << layout.names[static_cast<size_t>(i)];
  for (const auto& name : channels) out << "," << name;
  out << "\n";
  for (const auto& segment : segments) {
    std::map<std::string, Eigen::Index> column;
    for (size_t k = 0; k < segment.output_names.size(); ++k) column[segment.output_names[k]] = static_cast<Eigen::Index>(k);
    const auto states = segment.states();
    const auto outputs = segment.outputs();
    for (Eigen::Index s = 0; s < segment.size(); ++s) {
      out << segment.time[static_cast<size_t>(s)] << "," << segment.domain_name;
      for (Eigen::Index i = 0; i < state_columns; ++i) out << "," << states(i, s);
      for (const auto& name : channels) {
        out << ",";
        const auto it = column.find(name);
        if (it != column.end()) out << outputs(it->second, s);
      }
      out << "\n";
    }
  }
  io::write_text_atomically(path, out.str());
}

/// The closed-loop state x of a phase start in `domain` (its (q, q̇) part) as the table's start state.
void add_start_state(io::GaitTable& table, const hzd::ClosedLoop& loop, int domain, const Eigen::VectorXd& x) {
  const int n = loop.plant().num_coordinates();
  const auto& st = loop.state_layout();
  Eigen::VectorXd z(2 * n);
  z << x.segment(st.q_offset, n), x.segment(st.dq_offset, n);
  io::add_start_state(table, loop.plant().description(), loop.domain_name(domain), z);
}

/// The stick points' (x, z) from the simulation's "point.<name>.x|z" channels; none when one of
/// them is missing (the figure would be drawn with a point at the origin).
void add_stick_points(io::TrajectorySegment& s, const std::vector<std::string>& points,
                      const sim::TrajectorySegment& segment) {
  for (const auto& point : points)
    if (segment.output_index("point." + point + ".x") < 0 || segment.output_index("point." + point + ".z") < 0) return;
  s.stick_x.resize(segment.size(), static_cast<Eigen::Index>(points.size()));
  s.stick_z.resize(segment.size(), static_cast<Eigen::Index>(points.size()));
  for (size_t p = 0; p < points.size(); ++p) {
    s.stick_x.col(static_cast<Eigen::Index>(p)) = segment.output("point." + points[p] + ".x").transpose();
    s.stick_z.col(static_cast<Eigen::Index>(p)) = segment.output("point." + points[p] + ".z").transpose();
  }
}

/// Appends the simulated segments to the table's trajectories ("<index>_<domain>": t, q, q̇, u).
void add_trajectories(io::GaitTable& table, const hzd::ClosedLoop& loop, const std::vector<sim::TrajectorySegment>& segments) {
  const auto& robot = loop.plant().description();
  const int n = robot.num_coordinates();
  int index = static_cast<int>(table.trajectories.size());
  for (const auto& segment : segments) {
    if (segment.size() == 0) continue;
    io::TrajectorySegment s;
    const int h = loop.hybrid_domain(segment.domain);
    s.name = std::to_string(index++) + "_" + segment.domain_name;
    s.domain = loop.description().domains[static_cast<size_t>(h)].domain;
    const auto states = segment.states();
    s.t = Eigen::Map<const Eigen::VectorXd>(segment.time.data(), segment.size());
    s.q = states.topRows(n).transpose();
    s.dq = states.middleRows(n, n).transpose();
    const auto outputs = segment.outputs();
    s.u = outputs.topRows(static_cast<Eigen::Index>(robot.actuators.size())).transpose();
    add_stick_points(s, table.layout.stick_point_names, segment);
    table.trajectories.push_back(std::move(s));
  }
}

/// A gait table holding the gait and the simulated trajectory segments (docs/gait-table.md).
/// Besides the trajectories it embeds the problem and robot texts, every parameter ("p.<entry>")
/// and the state at the start of each phase of the first step ("start.<domain>.q.<c>", ...), so
/// that gait simulate (and gait optimize --init) can read the gait back.
void write_hdf5(const std::string& path, const hzd::Problem& problem, const std::string& problem_text,
                const std::string& robot_text, const Eigen::VectorXd& p, int initial_domain, const Eigen::VectorXd& x0,
                const sim::SimulationResult& result, const std::map<std::string, double>& metrics) {
  const hzd::ClosedLoop& loop = *problem.closed_loop;
  io::GaitTable table = analysis::make_gait_table(problem, p, problem_text, robot_text, problem.file);
  {
    std::set<int> written;
    auto add_start = [&](int domain, const Eigen::VectorXd& x) {
      if (written.insert(domain).second) add_start_state(table, loop, domain, x);
    };
    add_start(initial_domain, x0);
    for (const auto& e : result.events) {
      if (e.domain_after < 0) break;
      add_start(e.domain_after, e.x_plus);
      if (loop.guard_name(e.domain_before, e.guard) == loop.description().re_origin_guard) break;
    }
  }
  for (const auto& [name, value] : metrics) table.metrics.add(name, value, "");
  add_trajectories(table, loop, result.segments);
  io::write_gait_table(table, path);
}

/// What the outer loops did in each step k = 1 .. steps completed: the β entries Γ^β applied from
/// the section crossing that began the step, and the γ of each Γ^γ term set at its touchdown.
struct StepHistory {
  std::vector<std::string> beta_names, gamma_names;
  std::vector<Eigen::VectorXd> betas, gammas;  ///< per step, in the order of the names
};

StepHistory step_history(const analysis::PeriodicOrbit& orbit, const analysis::EventLqr* beta,
                         const analysis::GammaController* gamma, const analysis::RunResult& run) {
  StepHistory h;
  if (beta != nullptr) {
    for (int pos : beta->parameter_positions) h.beta_names.push_back(orbit.parameter_names[static_cast<size_t>(pos)]);
    for (const Eigen::VectorXd& applied : run.betas) {
      Eigen::VectorXd b(static_cast<Eigen::Index>(beta->parameter_positions.size()));
      for (size_t i = 0; i < beta->parameter_positions.size(); ++i)
        b[static_cast<Eigen::Index>(i)] = applied[beta->parameter_positions[i]];
      h.betas.push_back(std::move(b));
    }
  }
  if (gamma != nullptr) {
    for (const auto& term : gamma->law.terms) h.gamma_names.push_back(term.name);
    h.gammas = run.gammas;
  }
  return h;
}

/// One JSON object per step, {entry name: value}.
nlohmann::json history_json(const std::vector<std::string>& names, const std::vector<Eigen::VectorXd>& values) {
  nlohmann::json steps = nlohmann::json::array();
  for (const Eigen::VectorXd& v : values) {
    nlohmann::json step = nlohmann::json::object();
    for (size_t i = 0; i < names.size(); ++i) step[names[i]] = v[static_cast<Eigen::Index>(i)];
    steps.push_back(step);
  }
  return steps;
}

/// The gait table of an outer-loop run: the source's gait (its table, or the one built from the
/// TOML gait, with the step's start state so that gait simulate can read it back), the orbit, Γ^β
/// when it ran, the run's summary and per-step record as metrics ("run.*") and its trajectory.
void write_run_table(const std::string& path, const analysis::GaitSource& source, const analysis::PeriodicOrbit& orbit,
                     const analysis::EventLqr* beta, const analysis::RunResult& run, const StepHistory& history,
                     double simulated_time) {
  const hzd::ClosedLoop& loop = *source.problem.closed_loop;
  io::GaitTable table = source.table;
  if (!io::start_state(table, loop.plant().description(), loop.domain_name(source.start_domain)))
    add_start_state(table, loop, source.start_domain, source.start_state);
  analysis::store_orbit(table, orbit);
  if (beta != nullptr) analysis::store_lqr(table, *beta);
  // A table read back keeps earlier metrics; this run's replace any of the same name.
  io::NamedVector metrics;
  for (Eigen::Index i = 0; i < table.metrics.size(); ++i)
    if (table.metrics.names[static_cast<size_t>(i)].rfind("run.", 0) != 0)
      metrics.add(table.metrics.names[static_cast<size_t>(i)], table.metrics.values[i], table.metrics.units[static_cast<size_t>(i)]);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  metrics.add("run.steps_completed", run.steps_run, "");
  metrics.add("run.converged", run.outcome == analysis::RunResult::Outcome::converged ? 1.0 : 0.0, "");
  metrics.add("run.fell", run.outcome == analysis::RunResult::Outcome::fell ? 1.0 : 0.0, "");
  metrics.add("run.steps_to_converge", run.steps_to_converge >= 0 ? run.steps_to_converge : nan, "");
  metrics.add("run.final_deviation", run.final_deviation, "");
  metrics.add("run.average_speed", run.steps_run > 0 ? run.average_speed : nan, "m/s");
  metrics.add("run.simulated_time", simulated_time, "s");
  // The per-step record: deviation d_k from the fixed point after step k (k = 0: the start), and
  // what the outer loops applied in step k.
  for (size_t k = 0; k < run.deviations.size(); ++k)
    metrics.add("run.step_" + std::to_string(k) + ".deviation", run.deviations[k], "");
  auto add_history = [&](const std::vector<std::string>& names, const std::vector<Eigen::VectorXd>& values,
                         const std::string& prefix) {
    for (size_t k = 0; k < values.size(); ++k)
      for (size_t i = 0; i < names.size(); ++i)
        metrics.add("run.step_" + std::to_string(k + 1) + "." + prefix + names[i], values[k][static_cast<Eigen::Index>(i)], "");
  };
  add_history(history.beta_names, history.betas, "");
  add_history(history.gamma_names, history.gammas, "gamma.");
  table.metrics = std::move(metrics);
  table.trajectories.clear();
  add_trajectories(table, loop, run.trajectory);
  io::write_gait_table(table, path);
}

/// The closed loop with its outer loops (Γ^β at every crossing of the gait's Poincaré section,
/// Γ^γ at every touchdown), from the periodic orbit of the gait: analysis::ClosedLoopRunner, as
/// gait validate runs it.
int run_with_outer_loops(const SimulateOptions& o) {
  const analysis::LoopConfiguration loops = analysis::parse_loop_configuration(o.outer_loops);
  if (!o.controller.empty() || o.no_correction)
    throw Error(ExitCode::usage, "--outer-loop " + o.outer_loops +
                                     " runs the gait's own closed loop: --controller and --no-correction do not apply");
  require_trajectory_output(o.output);
  const analysis::GaitSource source = analysis::load_gait_source(o.input);
  const std::string section = analysis::gait_section(source);
  const analysis::PeriodicOrbit orbit = analysis::find_run_orbit(source, section);
  if (!orbit.converged) {
    std::cerr << "gait simulate: no periodic orbit on section " << section << ": " << orbit.newton.message << "\n";
    return static_cast<int>(ExitCode::failure);
  }
  std::optional<analysis::EventLqr> beta;
  bool stored_gain = false;
  if (loops.beta) beta = analysis::gait_beta_loop(source, orbit, &stored_gain);
  std::optional<analysis::GammaController> gamma;
  if (loops.gamma) {
    gamma = analysis::gait_gamma_loop(source, orbit);
    if (!gamma) throw ConfigError(o.input + ": --outer-loop " + o.outer_loops + " needs [[outer_loop.gamma]] in the problem file");
  }

  // The runner starts on the section at the fixed point; a perturbation moves one local coordinate.
  analysis::Perturbation perturbation;
  if (o.perturb.size() > 1)
    throw Error(ExitCode::usage, "--outer-loop takes at most one --perturb (a local coordinate of section " + section + ")");
  for (const auto& item : o.perturb) {
    const auto eq = item.find('=');
    const std::string name = eq == std::string::npos ? item : item.substr(0, eq);
    const auto& names = orbit.coordinate_names;
    if (eq == std::string::npos || std::find(names.begin(), names.end(), name) == names.end()) {
      std::string known;
      for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
      throw Error(ExitCode::usage, "--perturb '" + item + "': with --outer-loop, NAME=VALUE where NAME is a local coordinate of section " +
                                       section + " (" + known + ")");
    }
    perturbation.delta = perturbation_value(item, eq);
    perturbation.kind = analysis::Perturbation::Kind::coordinate;
    perturbation.coordinate = name;
  }

  analysis::RunSettings settings;
  settings.steps = o.steps;
  settings.record_trajectory = !o.output.empty();
  settings.sample_dt = o.sample_dt;
  settings.simulation.rel_tol = o.rel_tol;
  settings.simulation.abs_tol = o.abs_tol;
  analysis::ClosedLoopRunner runner(orbit, beta ? &*beta : nullptr, gamma ? &*gamma : nullptr, {}, source.robot,
                                    settings);
  const analysis::RunResult run = runner.run(perturbation);
  const hzd::ClosedLoop& loop = *source.problem.closed_loop;
  const bool fell = run.outcome == analysis::RunResult::Outcome::fell;
  double time = 0.0;
  for (double t : run.step_times) time += t;
  const StepHistory history = step_history(orbit, beta ? &*beta : nullptr, gamma ? &*gamma : nullptr, run);
  if (!o.output.empty()) {
    if (is_gait_table(o.output))
      write_run_table(o.output, source, orbit, beta ? &*beta : nullptr, run, history, time);
    else
      write_csv(o.output, loop, run.trajectory, false);
  }
  if (o.json) {
    nlohmann::json j;
    j["input"] = o.input;
    j["outer_loops"] = loops.name;
    j["section"] = section;
    j["beta_gain"] = loops.beta ? (stored_gain ? "stored" : "designed") : "";
    j["steps_requested"] = o.steps;
    j["steps_completed"] = run.steps_run;
    j["completed"] = !fell;
    j["outcome"] = analysis::to_string(run.outcome);
    j["reason"] = run.reason;
    j["steps_to_converge"] = run.steps_to_converge >= 0 ? nlohmann::json(run.steps_to_converge) : nlohmann::json(nullptr);
    j["deviations"] = run.deviations;
    j["average_speed"] = number_or_null(run.average_speed);
    j["step_lengths"] = run.step_lengths;
    j["step_times"] = run.step_times;
    j["betas"] = history_json(history.beta_names, history.betas);
    j["gammas"] = history_json(history.gamma_names, history.gammas);
    j["cost_of_transport"] = number_or_null(run.cost_of_transport);
    j["simulated_time"] = time;
    j["output"] = o.output;
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "gait simulate " << o.input << " (" << loop.controller().name() << ", outer loops: " << loops.name;
    if (loops.beta) std::cout << ", Gamma^beta gain " << (stored_gain ? "from the gait table" : "designed from the problem file");
    std::cout << ")\n";
    std::cout << "  section           " << section << " (each step starts and ends there)\n";
    std::cout << "  steps completed   " << run.steps_run << " of " << o.steps << "\n";
    std::cout << "  outcome           " << analysis::to_string(run.outcome);
    if (fell) std::cout << ": " << run.reason;
    if (run.steps_to_converge >= 0) std::cout << " (deviation below tolerance from step " << run.steps_to_converge << ")";
    std::cout << "\n  deviation         ";
    for (size_t k = 0; k < run.deviations.size(); ++k) std::cout << (k ? " " : "") << format_number(run.deviations[k], 3);
    std::cout << "\n";
    if (run.steps_run > 0) {
      std::cout << "  average speed     " << format_number(run.average_speed) << " m/s\n";
      std::cout << "  simulated time    " << format_number(time) << " s\n";
    }
    if (!o.output.empty()) std::cout << "  trajectory        " << o.output << "\n";
  }
  return fell ? static_cast<int>(ExitCode::failure) : static_cast<int>(ExitCode::ok);
}

int run_simulate(const SimulateOptions& o) {
  if (o.outer_loops != "none") return run_with_outer_loops(o);
  require_trajectory_output(o.output);
  hzd::ClosedLoopOptions loop_options;
  if (o.no_correction) loop_options.correction_polynomials = false;
  const bool from_table = is_gait_table(o.input);
  std::optional<io::GaitTable> table;
  if (from_table) {
    if (!std::filesystem::exists(o.input)) throw NoInputError(o.input + ": no such file");
    table = io::read_gait_table(o.input);
  }
  hzd::Problem problem = from_table ? hzd::load_problem_from_text(table->identity.problem_file_text,
                                                                  table->identity.robot_file_text, o.input, loop_options)
                                    : hzd::load_problem(o.input, loop_options);
  const std::string problem_text = from_table ? table->identity.problem_file_text : read_text(problem.file);
  const std::string robot_text = from_table ? table->identity.robot_file_text : read_text(problem.robot_file);
  if (!o.controller.empty()) {
    const auto& d = problem.closed_loop->description();
    auto controller = std::shared_ptr<const hzd::Controller>(hzd::make_controller(o.controller, {d.epsilon, d.kp, d.kd}));
    problem.closed_loop = std::make_shared<const hzd::ClosedLoop>(problem.plant, d, controller, loop_options);
  }
  const hzd::ClosedLoop& loop = *problem.closed_loop;
  Eigen::VectorXd p = problem.gait.parameters;
  auto [domain, x0] = from_table ? gait_from_table(*table, o.input, loop, p) : hzd::initial_state(loop, problem.gait);
  apply_perturbations(o.perturb, loop, p, x0);
  // A velocity perturbation is an impulse: keep the contacts of the initial domain.
  x0 = loop.with_consistent_velocity(domain, x0);
  const Eigen::VectorXd x0_simulated = x0;

  // The step ends at the re-origin guard (touchdown).
  int stop_domain = -1, stop_guard = -1;
  for (int d = 0; d < loop.num_domains() && stop_domain < 0; ++d) {
    const int g = loop.guard_index(d, loop.description().re_origin_guard);
    if (g >= 0) {
      stop_domain = d;
      stop_guard = g;
    }
  }
  if (stop_domain < 0) throw ConfigError("no domain has the re-origin guard '" + loop.description().re_origin_guard + "'");

  sim::SimulationOptions options;
  options.rel_tol = o.rel_tol;
  options.abs_tol = o.abs_tol;
  options.sample_dt = o.sample_dt;
  options.record_trajectory = !o.output.empty();
  options.max_events = 20 * o.steps + 100;
  options.t_max = 10.0 * o.steps + 10.0;
  const sim::SimulationResult result = sim::simulate(
      loop, domain, 0.0, x0, p,
      sim::StopCondition::at_event(stop_domain, stop_guard, sim::StopCondition::Side::after_reset, o.steps), options);

  const auto& layout = loop.state_layout();
  StepSummary steps;
  double last_touchdown = 0.0;
  for (const auto& e : result.events) {
    if (e.domain_before != stop_domain || e.guard != stop_guard || e.domain_after < 0) continue;
    steps.lengths.push_back(e.x_plus[layout.memory_step_length]);
    steps.times.push_back(e.time - last_touchdown);
    last_touchdown = e.time;
  }
  const int completed = static_cast<int>(steps.lengths.size());
  double distance = 0.0;
  for (double l : steps.lengths) distance += l;
  const double mean_length = completed ? distance / completed : std::nan("");
  const double mean_time = completed ? last_touchdown / completed : std::nan("");
  const double speed = completed ? distance / last_touchdown : std::nan("");
  std::map<std::string, double> fractions;
  double total_time = 0.0;
  for (const auto& pd : loop.plant().domains()) total_time += result.final_state[layout.index("acc.time." + pd.name)];
  for (const auto& pd : loop.plant().domains())
    fractions[pd.name] = total_time > 0.0 ? result.final_state[layout.index("acc.time." + pd.name)] / total_time : 0.0;
  const bool ok = result.stop_reason == sim::StopReason::reached_stop_event;
  std::string why = sim::to_string(result.stop_reason);
  if (!result.terminal_reason.empty()) why += ": " + result.terminal_reason;
  else if (!result.message.empty()) why += ": " + result.message;

  std::map<std::string, double> metrics{{"steps_completed", completed},
                                        {"average_speed", speed},
                                        {"mean_step_length", mean_length},
                                        {"mean_step_time", mean_time},
                                        {"simulated_time", result.final_time}};
  if (!o.output.empty()) {
    if (is_gait_table(o.output))
      write_hdf5(o.output, problem, problem_text, robot_text, p, domain, x0_simulated, result, metrics);
    else
      write_csv(o.output, loop, result.segments);
  }

  if (o.json) {
    nlohmann::json j;
    j["input"] = o.input;
    j["controller"] = loop.controller().name();
    j["correction_polynomials"] = loop.correction_polynomials();
    j["steps_requested"] = o.steps;
    j["steps_completed"] = completed;
    j["completed"] = ok;
    j["stop_reason"] = sim::to_string(result.stop_reason);
    j["terminal_reason"] = result.terminal_reason;
    j["message"] = result.message;
    j["final_time"] = result.final_time;
    j["final_domain"] = result.final_domain >= 0 ? loop.domain_name(result.final_domain) : "";
    j["events"] = result.num_events;
    j["average_speed"] = number_or_null(speed);
    j["mean_step_length"] = number_or_null(mean_length);
    j["mean_step_time"] = number_or_null(mean_time);
    j["step_lengths"] = steps.lengths;
    j["step_times"] = steps.times;
    j["time_fractions"] = fractions;
    j["effort"] = result.final_state[layout.acc_effort];
    j["output"] = o.output;
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "gait simulate " << o.input << " (" << loop.controller().name()
              << (loop.correction_polynomials() ? ", correction polynomials" : ", no correction polynomials") << ")\n";
    std::cout << "  steps completed   " << completed << " of " << o.steps << "\n";
    if (completed) {
      std::cout << "  average speed     " << format_number(speed) << " m/s\n";
      std::cout << "  step length       " << format_number(mean_length) << " m (mean)\n";
      std::cout << "  step time         " << format_number(mean_time) << " s (mean)\n";
    }
    // Domain names come from the robot file and can be longer than the column ("single_support").
    for (const auto& [name, f] : fractions) {
      const std::string label = name + " fraction";
      std::cout << "  " << std::left << std::setw(static_cast<int>(std::max<size_t>(18, label.size() + 1))) << label
                << format_number(100.0 * f, 3) << " %\n";
    }
    std::cout << "  simulated time    " << format_number(result.final_time) << " s, " << result.num_events << " events\n";
    std::cout << "  stopped           " << why << "\n";
    if (!o.output.empty()) std::cout << "  trajectory        " << o.output << "\n";
  }
  return ok ? static_cast<int>(ExitCode::ok) : static_cast<int>(ExitCode::failure);
}

}  // namespace

void register_simulate(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<SimulateOptions>();
  CLI::App* sub = app.add_subcommand("simulate", "Simulate a gait in closed loop for a number of steps");
  sub->add_option("GAIT_OR_PROBLEM", options->input,
                  "Problem file or gait file (TOML), or a gait table (.h5) written by gait optimize or gait simulate -o")
      ->required();
  sub->add_option("-n,--steps", options->steps, "Steps (touchdowns) to simulate")->check(CLI::PositiveNumber);
  sub->add_option("-p,--perturb", options->perturb,
                  "NAME=VALUE added to a parameter (e.g. beta.torso_offset) or a state entry (e.g. dq.q_Tor)");
  sub->add_option("-o,--output", options->output, "Trajectory file: .csv, or .h5 (a gait table with the segments)");
  sub->add_flag("--json", options->json, "Print the summary as JSON");
  sub->add_option("-c,--controller", options->controller, "Controller overriding [controller].kind")
      ->check(CLI::IsMember(hzd::controller_kinds()));
  sub->add_flag("--no-correction", options->no_correction, "Switch the correction polynomials off");
  sub->add_option("--rtol", options->rel_tol, "CVODES relative tolerance")->check(CLI::PositiveNumber);
  sub->add_option("--atol", options->abs_tol, "CVODES absolute tolerance")->check(CLI::PositiveNumber);
  sub->add_option("--sample-dt", options->sample_dt, "Trajectory sampling period (s); 0 = every internal step")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--outer-loop", options->outer_loops,
                  "Outer loops around the inner loop: none, beta (Gamma^beta at the gait's Poincare section: the gain "
                  "stored by gait lqr, else designed), gamma, beta+gamma. With outer loops the run starts at the "
                  "gait's periodic orbit on that section; --perturb moves one of its local coordinates")
      ->check(CLI::IsMember({"none", "beta", "gamma", "beta+gamma", "gamma+beta"}));
  sub->callback([options, &commands] { commands.action = [options] { return run_simulate(*options); }; });
}

}  // namespace gait::cli
