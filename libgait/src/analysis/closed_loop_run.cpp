#include "gait/analysis/closed_loop_run.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "gait/errors.hpp"
#include "gait/numerics/finite_difference.hpp"

namespace gait::analysis {

std::string to_string(RunResult::Outcome outcome) {
  switch (outcome) {
    case RunResult::Outcome::converged: return "converged";
    case RunResult::Outcome::not_converged: return "not_converged";
    case RunResult::Outcome::fell: return "fell";
  }
  return "unknown";
}

sim::SimulationOptions RunSettings::default_run_options() {
  sim::SimulationOptions o;
  o.rel_tol = 1e-8;
  o.abs_tol = 1e-9;
  o.method = sim::SimulationOptions::Method::cvodes_adams;
  o.record_events = false;
  o.max_events = 50;
  o.t_max = 10.0;
  return o;
}

namespace {

double deviation(const Eigen::VectorXd& z, const Eigen::VectorXd& z_star) {
  return ((z - z_star).cwiseAbs().array() / z_star.cwiseAbs().cwiseMax(1.0).array()).maxCoeff();
}

}  // namespace

struct ClosedLoopRunner::Impl {
  const PeriodicOrbit* orbit = nullptr;
  const PoincareMap* map = nullptr;
  const hzd::ClosedLoop* loop = nullptr;
  const EventLqr* beta = nullptr;
  const GammaController* gamma = nullptr;
  ModelChange model;
  std::shared_ptr<const robot::Robot> robot;
  RunSettings settings;
  std::unique_ptr<AnalysisSystem> system;
  std::unique_ptr<sim::Simulator> simulator;
  Eigen::VectorXd p0;
  std::vector<int> beta_full;  ///< full parameter index of each Γ^β parameter
  int P_map = 0;
  int section_domain = -1, section_guard = -1, td_domain = -1, td_guard = -1;
  bool section_is_touchdown = false;
  int n = 0;
  int nx = 0;  ///< state size of `system`
  /// Cable compliance: per virtual-compliance stiffness entry, the β entries added to it.
  std::vector<std::pair<int, std::vector<int>>> stiffness_entries;
  double weight = 0.0;  ///< m g (N)
  double elapsed = 0.0;  ///< time since the start of the run (s)
  std::vector<sim::TrajectorySegment>* trajectory = nullptr;  ///< where run_until appends, if recording
  std::vector<Eigen::VectorXd> drive;  ///< per actuator: ω = drive · q̇

  struct StepRecord {
    double time = 0.0;
    double length = 0.0;
    double work = 0.0;  ///< ∫ Σ|u ω| dt
    Eigen::VectorXd beta_map;
    Eigen::VectorXd gamma;
    std::string failure;
  };

  Eigen::VectorXd true_parameters(const Eigen::VectorXd& p) const {
    if (!(model.cable_stiffness > 0.0)) return p;
    Eigen::VectorXd out = p;
    const double kc = model.cable_stiffness;
    for (const auto& [entry, offsets] : stiffness_entries) {
      double offset = 0.0;
      for (int b : offsets) offset += p[b];
      double commanded = p[entry] + offset;
      if (model.cable_corrected) {
        // Eq. 91: the designed k* = p0-based stiffness plus the outer-loop offset; command k'.
        const double k_star = commanded;
        if (!(k_star < kc))
          throw ConfigError("cable correction (eq. 91): the virtual compliance k* = " + std::to_string(k_star) +
                            " is not below the cable stiffness " + std::to_string(kc) +
                            ", so no commanded stiffness gives k*");
        commanded = 1.0 / (1.0 / k_star - 1.0 / kc);
      }
      const double effective = 1.0 / (1.0 / commanded + 1.0 / kc);
      out[entry] = effective - offset;
    }
    return out;
  }

  double work_of(const sim::SimulationResult& r) const {
    double work = 0.0;
    for (const auto& seg : r.segments) {
      if (seg.size() < 2) continue;
      std::vector<Eigen::Index> channel;
      const auto& robot_desc = loop->plant().description();
      for (const auto& a : robot_desc.actuators) channel.push_back(seg.output_index("u." + a.name));
      const auto states = seg.states();
      const auto outputs = seg.outputs();
      auto power = [&](Eigen::Index s) {
        double sum = 0.0;
        for (size_t a = 0; a < channel.size(); ++a) {
          if (channel[a] < 0) continue;
          const double omega = drive[a].dot(states.col(s).segment(n, n));
          sum += std::abs(outputs(channel[a], s) * omega);
        }
        return sum;
      };
      double previous = power(0);
      for (Eigen::Index s = 1; s < seg.size(); ++s) {
        const double current = power(s);
        work += 0.5 * (previous + current) * (seg.time[static_cast<size_t>(s)] - seg.time[static_cast<size_t>(s - 1)]);
        previous = current;
      }
    }
    return work;
  }

  /// Changes the pre-impact state at the first touchdown (Perturbation::impact).
  void apply_impact(const Perturbation& pert, Eigen::VectorXd& x) const {
    const auto& robot_desc = loop->plant().description();
    robot::LinearCombination c{Eigen::VectorXd::Zero(n), 0.0};
    const int ci = robot_desc.coordinate_index(pert.coordinate);
    if (ci >= 0) {
      c.coefficients[ci] = 1.0;
    } else {
      const auto it = robot_desc.defined_coordinates.find(pert.coordinate);
      if (it == robot_desc.defined_coordinates.end())
        throw ConfigError("impact perturbation: unknown coordinate '" + pert.coordinate + "'");
      c = it->second;
    }
    const int move = robot_desc.coordinate_index(pert.move.empty() ? pert.coordinate : pert.move);
    if (move < 0) throw ConfigError("impact perturbation: unknown coordinate to move '" + pert.move + "'");
    if (c.coefficients[move] == 0.0)
      throw ConfigError("impact perturbation: moving '" + pert.move + "' does not change '" + pert.coordinate + "'");
    x[move] += pert.delta / c.coefficients[move];
    // Put the landing point back on the ground: lower the whole robot.
    const auto& pd = loop->plant().domains()[static_cast<size_t>(loop->hybrid_domain(td_domain))];
    const auto& guard = *std::find_if(pd.guards.begin(), pd.guards.end(),
                                      [&](const hzd::PlantGuard& g) { return g.name == loop->description().re_origin_guard; });
    if (guard.kind == hzd::PlantGuard::Kind::point_position) {
      const int v = vertical_coordinate(loop->plant(), x.head(n));
      if (v >= 0) {
        const int point = robot_desc.point_index(guard.point);
        const double height = loop->plant().point_position(point, Eigen::VectorXd(x.head(n)))[1];
        x[v] -= height - guard.threshold - model.ground_height;
      }
    }
  }

  /// Constrained impulse response of a push at the start state (in the section's domain).
  void apply_push(const Perturbation& pert, Eigen::VectorXd& x) const {
    if (!robot) throw ConfigError("push perturbation: the runner was built without the robot model");
    const auto& robot_desc = loop->plant().description();
    const int point = robot_desc.point_index(pert.point);
    if (point < 0) throw ConfigError("push perturbation: unknown point '" + pert.point + "'");
    const Eigen::VectorXd q = x.head(n);
    robot::RobotData<double> data(*robot);
    const Eigen::MatrixXd D = robot::mass_matrix(*robot, data, q);
    const Eigen::MatrixXd Jc = loop->plant().constraint_jacobian(loop->hybrid_domain(section_domain), q);
    const Eigen::MatrixXd Jp = loop->plant().point_jacobian(point, q);
    const Eigen::LDLT<Eigen::MatrixXd> Dl(D);
    const Eigen::VectorXd free = Dl.solve(Jp.transpose() * pert.impulse);
    Eigen::VectorXd dq = free;
    if (Jc.rows() > 0) {
      const Eigen::MatrixXd DiJt = Dl.solve(Jc.transpose());
      const Eigen::MatrixXd G = Jc * DiJt;
      dq -= DiJt * G.ldlt().solve(Jc * free);
    }
    x.segment(n, n) += dq;
  }

  /// The segments of r with times from the start of the run and states in the closed loop's layout.
  void append(const sim::SimulationResult& r, std::vector<sim::TrajectorySegment>& out) const {
    for (const auto& segment : r.segments) {
      sim::TrajectorySegment s = segment;
      for (double& t : s.time) t += elapsed;
      const auto states = segment.states();
      Eigen::MatrixXd expanded(loop->state_dim(), segment.size());
      for (Eigen::Index k = 0; k < segment.size(); ++k) expanded.col(k) = system->expand(states.col(k));
      s.state_dim = static_cast<int>(expanded.rows());
      s.state_data.assign(expanded.data(), expanded.data() + expanded.size());
      out.push_back(std::move(s));
    }
  }

  /// Runs from x (pre-reset on the section, domain section_domain) with p until (domain, guard)
  /// fires, returning x⁻ there. Adds the time and work to the record.
  bool run_until(int start_domain, const Eigen::VectorXd& x_plus, const Eigen::VectorXd& p, int domain, int guard,
                 Eigen::VectorXd& x_minus, StepRecord& rec) {
    const sim::SimulationResult r =
        simulator->run(start_domain, 0.0, x_plus, p,
                       sim::StopCondition::at_event(domain, guard, sim::StopCondition::Side::before_reset, 1));
    rec.time += r.final_time;
    if (settings.cost_of_transport) rec.work += work_of(r);
    if (trajectory) append(r, *trajectory);
    elapsed += r.final_time;
    if (r.stop_reason != sim::StopReason::reached_stop_event) {
      rec.failure = r.terminal_reason.empty() ? r.message : r.terminal_reason;
      if (rec.failure.empty()) rec.failure = sim::to_string(r.stop_reason);
      return false;
    }
    x_minus = r.final_state;
    return true;
  }

  /// At a touchdown (x⁻ pre-impact): the Γ^γ update and the reset. p gets γ; returns x⁺.
  Eigen::VectorXd touchdown(const Eigen::VectorXd& x_minus, Eigen::VectorXd& p, const Eigen::VectorXd& gamma_old,
                            Eigen::VectorXd& gamma_new, StepRecord& rec) {
    Eigen::VectorXd x_plus(nx);
    if (gamma) {
      Eigen::VectorXd trial = p;
      system->reset(td_domain, td_guard, x_minus, true_parameters(trial), x_plus);
      gamma_new = gamma->update(system->expand(x_plus));
      gamma->apply(gamma_new - gamma_old, p);  // replace the γ in effect by the new one
    }
    system->reset(td_domain, td_guard, x_minus, true_parameters(p), x_plus);
    rec.length += x_plus[loop->state_layout().memory_step_length];
    rec.gamma = gamma_new;
    return x_plus;
  }

  /// One outer-loop step from x (closed-loop state on the section, pre-reset).
  bool step(Eigen::VectorXd& x, Eigen::VectorXd& beta_prev, Eigen::VectorXd& gamma_state, const Perturbation* impact,
            StepRecord& rec) {
    const Eigen::VectorXd z = map->local(x);
    Eigen::VectorXd beta_map = Eigen::VectorXd::Zero(P_map);
    if (beta) {
      const int N = map->dimension();
      Eigen::VectorXd xi(static_cast<Eigen::Index>(beta->state_names.size()));
      xi.head(N) = z - orbit->fixed_point;
      for (size_t m = 0; m < beta->remembered.size(); ++m)
        xi[N + static_cast<Eigen::Index>(m)] =
            beta_prev[beta->parameter_positions[static_cast<size_t>(beta->remembered[m])]];
      const Eigen::VectorXd b = beta->feedback(xi);
      for (size_t k = 0; k < beta->parameter_positions.size(); ++k)
        beta_map[beta->parameter_positions[k]] = b[static_cast<Eigen::Index>(k)];
    }
    rec.beta_map = beta_map;
    Eigen::VectorXd p = p0;
    for (int k = 0; k < P_map; ++k) p[map->parameter_indices()[static_cast<size_t>(k)]] += beta_map[k];
    if (gamma) gamma->apply(gamma_state, p);
    Eigen::VectorXd gamma_new = gamma_state;
    Eigen::VectorXd xr = system->reduce(x);
    Eigen::VectorXd x_plus(nx);
    int start = system->transition(section_domain, section_guard).next_domain;
    if (section_is_touchdown) {
      if (impact) apply_impact(*impact, xr);
      x_plus = touchdown(xr, p, gamma_state, gamma_new, rec);
    } else {
      system->reset(section_domain, section_guard, xr, true_parameters(p), x_plus);
      Eigen::VectorXd x_td;
      if (!run_until(start, x_plus, true_parameters(p), td_domain, td_guard, x_td, rec)) return false;
      if (impact) apply_impact(*impact, x_td);
      x_plus = touchdown(x_td, p, gamma_state, gamma_new, rec);
      start = system->transition(td_domain, td_guard).next_domain;
    }
    Eigen::VectorXd x_next;
    if (!run_until(start, x_plus, true_parameters(p), section_domain, section_guard, x_next, rec)) return false;
    x = system->expand(x_next);
    beta_prev = beta_map;
    gamma_state = gamma_new;
    return true;
  }
};

ClosedLoopRunner::ClosedLoopRunner(const PeriodicOrbit& orbit, const EventLqr* beta, const GammaController* gamma,
                                   const ModelChange& model, std::shared_ptr<const robot::Robot> robot,
                                   const RunSettings& settings)
    : impl_(std::make_unique<Impl>()) {
  if (!orbit.converged || !orbit.map) throw ConfigError("closed-loop run: the periodic orbit did not converge");
  Impl& I = *impl_;
  I.orbit = &orbit;
  I.map = orbit.map.get();
  I.loop = &I.map->closed_loop();
  I.beta = beta;
  I.gamma = gamma;
  I.model = model;
  I.robot = std::move(robot);
  I.settings = settings;
  I.p0 = I.map->nominal_parameters();
  I.P_map = I.map->num_parameters();
  I.n = I.loop->state_layout().num_coordinates;
  if (model.cable_stiffness < 0.0) throw ConfigError("closed-loop run: cable stiffness must be ≥ 0");
  if (settings.steps < 1) throw ConfigError("closed-loop run: steps must be ≥ 1");

  AnalysisSystemOptions so;
  so.parameters.resize(static_cast<size_t>(I.p0.size()));
  std::iota(so.parameters.begin(), so.parameters.end(), 0);
  so.phase_section = I.map->system().options().phase_section;
  so.ground_height = model.ground_height;
  so.true_plant = model.true_plant;
  so.accumulators = false;
  I.system = std::make_unique<AnalysisSystem>(I.map->system().closed_loop_ptr(), I.p0, so);
  I.nx = I.system->state_dim();
  sim::SimulationOptions o = settings.simulation;
  o.sensitivities = false;
  o.record_trajectory = settings.cost_of_transport || settings.record_trajectory;
  o.sample_dt = o.record_trajectory ? settings.sample_dt : 0.0;
  o.record_events = false;
  I.simulator = std::make_unique<sim::Simulator>(*I.system, o);

  I.section_domain = I.map->section_domain();
  I.section_guard = I.map->section_guard();
  const std::string& td = I.loop->description().re_origin_guard;
  for (int d = 0; d < I.system->num_domains() && I.td_domain < 0; ++d) {
    const int g = I.loop->guard_index(d, td);
    if (g >= 0) {
      I.td_domain = d;
      I.td_guard = g;
    }
  }
  if (I.td_domain < 0) throw ConfigError("closed-loop run: no domain has the re-origin guard '" + td + "'");
  I.section_is_touchdown = I.section_domain == I.td_domain && I.section_guard == I.td_guard;

  // Virtual-compliance stiffness entries and the event parameters added to them.
  const auto& layout = I.loop->parameter_layout();
  const auto& desc = I.loop->description();
  for (const auto& block : layout.blocks()) {
    if (block.name.rfind("vc.", 0) != 0) continue;
    for (int k = 0; k < block.size; ++k) {
      const std::string& entry = block.entry_names[static_cast<size_t>(k)];
      const std::string suffix = ".stiffness";
      if (entry.size() < suffix.size() || entry.compare(entry.size() - suffix.size(), suffix.size(), suffix) != 0) continue;
      std::vector<int> offsets;
      for (const auto& e : desc.event_parameters)
        if (e.kind == hzd::EventParameterDescription::Kind::vc_stiffness &&
            entry == "vc." + e.domain + "." + e.target + ".stiffness")
          offsets.push_back(layout.entry("beta." + e.name));
      I.stiffness_entries.emplace_back(block.offset + k, offsets);
    }
  }
  const auto& robot_desc = I.loop->plant().description();
  double mass = 0.0;
  for (const auto& b : robot_desc.bodies) mass += b.mass;
  if (robot_desc.boom) mass += robot_desc.boom->weight_mass;
  I.weight = mass * robot_desc.gravity.norm();
  for (const auto& a : robot_desc.actuators) I.drive.push_back(a.drive.coefficients);
}

ClosedLoopRunner::~ClosedLoopRunner() = default;

RunResult ClosedLoopRunner::run(const Perturbation& perturbation) {
  Impl& I = *impl_;
  RunResult out;
  I.elapsed = 0.0;
  I.trajectory = I.settings.record_trajectory ? &out.trajectory : nullptr;
  struct StopRecording {
    Impl& impl;
    ~StopRecording() { impl.trajectory = nullptr; }
  } stop_recording{I};
  Eigen::VectorXd x = I.orbit->state;
  switch (perturbation.kind) {
    case Perturbation::Kind::none:
    case Perturbation::Kind::impact:
      break;
    case Perturbation::Kind::coordinate: {
      const auto& names = I.map->coordinate_names();
      const auto it = std::find(names.begin(), names.end(), perturbation.coordinate);
      if (it == names.end())
        throw ConfigError("perturbation: '" + perturbation.coordinate + "' is not a local coordinate of section " +
                          I.map->section());
      Eigen::VectorXd z = I.orbit->fixed_point;
      z[it - names.begin()] += perturbation.delta;
      x = I.map->embed(z);
      break;
    }
    case Perturbation::Kind::speed: {
      const int c = I.loop->plant().description().coordinate_index(perturbation.coordinate);
      if (c < 0) throw ConfigError("speed perturbation: unknown coordinate '" + perturbation.coordinate + "'");
      const double v = x[I.n + c];
      if (std::abs(v) < 1e-9) throw ConfigError("speed perturbation: '" + perturbation.coordinate + "' does not move");
      const double change = perturbation.relative != 0.0 ? perturbation.relative * v : perturbation.delta;
      x.segment(I.n, I.n) *= 1.0 + change / v;
      break;
    }
    case Perturbation::Kind::push:
      I.apply_push(perturbation, x);
      break;
  }
  const Eigen::VectorXd& z_star = I.orbit->fixed_point;
  Eigen::VectorXd beta_prev = Eigen::VectorXd::Zero(I.P_map);
  Eigen::VectorXd gamma = Eigen::VectorXd::Zero(I.gamma ? static_cast<Eigen::Index>(I.gamma->law.terms.size()) : 0);
  double time = 0.0, length = 0.0, work = 0.0;
  out.states.push_back(I.map->local(x));
  out.deviations.push_back(deviation(out.states.back(), z_star));
  bool fell = false;
  for (int k = 0; k < I.settings.steps; ++k) {
    Impl::StepRecord rec;
    const bool ok = I.step(x, beta_prev, gamma,
                           (k == 0 && perturbation.kind == Perturbation::Kind::impact) ? &perturbation : nullptr, rec);
    time += rec.time;
    work += rec.work;
    if (!ok) {
      fell = true;
      out.reason = rec.failure;
      break;
    }
    length += rec.length;
    out.steps_run = k + 1;
    out.step_times.push_back(rec.time);
    out.step_lengths.push_back(rec.length);
    out.betas.push_back(rec.beta_map);
    out.gammas.push_back(rec.gamma);
    out.states.push_back(I.map->local(x));
    out.deviations.push_back(deviation(out.states.back(), z_star));
    out.changes.push_back(((out.states.back() - out.states[out.states.size() - 2]).cwiseAbs().array() /
                           z_star.cwiseAbs().cwiseMax(1.0).array())
                              .maxCoeff());
  }
  out.initial_deviation = out.deviations.front();
  out.worst_deviation = *std::max_element(out.deviations.begin(), out.deviations.end());
  out.final_deviation = out.deviations.back();
  out.average_speed = time > 0 ? length / time : 0.0;
  out.cost_of_transport = I.settings.cost_of_transport && length > 0 ? work / (I.weight * length)
                                                                     : std::numeric_limits<double>::quiet_NaN();
  if (fell) {
    out.outcome = RunResult::Outcome::fell;
    return out;
  }
  out.model_changed = I.model.true_plant || I.model.cable_stiffness > 0.0 || I.model.ground_height != 0.0;
  out.final_change = out.changes.empty() ? 0.0 : out.changes.back();
  int first = -1;
  if (out.model_changed) {
    // c_k is defined from step 1 on; the run has settled from step k when c_j ≤ tol for j ≥ k.
    for (int k = static_cast<int>(out.changes.size()) - 1; k >= 0; --k) {
      if (out.changes[static_cast<size_t>(k)] > I.settings.converged_tolerance) break;
      first = k + 1;
    }
  } else {
    for (int k = static_cast<int>(out.deviations.size()) - 1; k >= 0; --k) {
      if (out.deviations[static_cast<size_t>(k)] > I.settings.converged_tolerance) break;
      first = k;
    }
  }
  out.steps_to_converge = first;
  out.outcome = first >= 0 ? RunResult::Outcome::converged : RunResult::Outcome::not_converged;
  return out;
}

bool ClosedLoopRunner::outer_step(const OuterState& from, OuterState& to) {
  Impl& I = *impl_;
  Eigen::VectorXd beta_prev = from.beta_prev.size() ? from.beta_prev : Eigen::VectorXd::Zero(I.P_map);
  Eigen::VectorXd gamma = from.gamma;
  if (I.gamma && gamma.size() == 0) gamma = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(I.gamma->law.terms.size()));
  Eigen::VectorXd x = I.map->embed(from.z, beta_prev);
  Impl::StepRecord rec;
  if (!I.step(x, beta_prev, gamma, nullptr, rec)) return false;
  to.z = I.map->local(x);
  to.beta_prev = beta_prev;
  to.gamma = gamma;
  return true;
}

DecayCheck measure_decay(const PeriodicOrbit& orbit, const EventLqr* beta, double size, int steps, int skip) {
  if (!orbit.converged) throw ConfigError("decay check: the periodic orbit did not converge");
  if (steps <= skip + 1) throw ConfigError("decay check: steps must exceed skip + 1");
  const int N = static_cast<int>(orbit.fixed_point.size());
  const Eigen::MatrixXd M = beta ? Eigen::MatrixXd(beta->A + beta->B * beta->K) : orbit.A.sensitivity;
  const stability::EigenvalueReport report = stability::eigenvalue_report(M);
  DecayCheck out;
  out.predicted = report.spectral_radius;
  Eigen::VectorXd direction = report.dominant_mode.head(N).real();
  if (direction.cwiseAbs().maxCoeff() == 0.0) direction = report.dominant_mode.head(N).imag();
  if (direction.cwiseAbs().maxCoeff() == 0.0) direction.setOnes();  // the mode lives in β_m only
  direction /= direction.cwiseAbs().maxCoeff();
  RunSettings settings;
  settings.cost_of_transport = false;
  settings.simulation = PoincareMapOptions::default_simulation_options();
  ClosedLoopRunner runner(orbit, beta, nullptr, {}, nullptr, settings);
  ClosedLoopRunner::OuterState state;
  state.z = orbit.fixed_point + size * std::max(1.0, orbit.fixed_point.cwiseAbs().maxCoeff()) * direction;
  out.deviations.push_back((state.z - orbit.fixed_point).norm());
  const double linear_limit = 1e-2 * std::max(1.0, orbit.fixed_point.cwiseAbs().maxCoeff());
  for (int k = 0; k < steps; ++k) {
    ClosedLoopRunner::OuterState next;
    if (!runner.outer_step(state, next)) throw sim::SimulationError("decay check: a perturbed step fell");
    state = next;
    out.deviations.push_back((state.z - orbit.fixed_point).norm());
    if (out.deviations.back() > linear_limit) break;
  }
  const int done = static_cast<int>(out.deviations.size()) - 1;
  if (done < skip + 2) throw ConfigError("decay check: the perturbation left the linear range within " +
                                         std::to_string(done) + " steps");
  const double first = out.deviations[static_cast<size_t>(skip)], last = out.deviations.back();
  out.observed = std::pow(last / first, 1.0 / (done - skip));
  return out;
}

Eigen::MatrixXd outer_loop_jacobian(const PeriodicOrbit& orbit, const EventLqr* beta, const GammaController* gamma,
                                    double relative_step) {
  RunSettings settings;
  settings.cost_of_transport = false;
  settings.simulation = PoincareMapOptions::default_simulation_options();
  settings.simulation.record_trajectory = false;
  ClosedLoopRunner runner(orbit, beta, gamma, {}, nullptr, settings);
  const int N = static_cast<int>(orbit.fixed_point.size());
  const int P = static_cast<int>(orbit.parameter_names.size());
  std::vector<int> moving;
  if (beta)
    for (int r : beta->remembered) moving.push_back(beta->parameter_positions[static_cast<size_t>(r)]);
  const int M = static_cast<int>(moving.size());
  const int G = gamma ? static_cast<int>(gamma->law.terms.size()) : 0;
  const int D = N + M + G;
  auto pack = [&](const ClosedLoopRunner::OuterState& s) {
    Eigen::VectorXd v(D);
    v.head(N) = s.z;
    for (int m = 0; m < M; ++m) v[N + m] = s.beta_prev[moving[static_cast<size_t>(m)]];
    if (G) v.tail(G) = s.gamma;
    return v;
  };
  auto unpack = [&](const Eigen::VectorXd& v) {
    ClosedLoopRunner::OuterState s;
    s.z = v.head(N);
    s.beta_prev = Eigen::VectorXd::Zero(P);
    for (int m = 0; m < M; ++m) s.beta_prev[moving[static_cast<size_t>(m)]] = v[N + m];
    s.gamma = G ? Eigen::VectorXd(v.tail(G)) : Eigen::VectorXd();
    return s;
  };
  ClosedLoopRunner::OuterState star;
  star.z = orbit.fixed_point;
  star.beta_prev = Eigen::VectorXd::Zero(P);
  star.gamma = Eigen::VectorXd::Zero(G);
  const Eigen::VectorXd v0 = pack(star);
  auto f = [&](const Eigen::VectorXd& v, Eigen::VectorXd& out) {
    ClosedLoopRunner::OuterState to;
    if (!runner.outer_step(unpack(v), to))
      throw sim::SimulationError("outer-loop Jacobian: a perturbed step fell");
    out = pack(to);
  };
  return numerics::central_difference_jacobian(f, v0, D, relative_step);
}

}  // namespace gait::analysis
