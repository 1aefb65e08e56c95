#include "gait/gaitopt/gait_nlp.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <system_error>
#include <thread>

#include "cached_sets.hpp"
#include "difference_model.hpp"
#include "gait/errors.hpp"
#include "gait/opt/evaluator.hpp"

namespace gait::gaitopt {

namespace {

Eigen::VectorXd to_vector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

bool is_switch_guard(const hzd::ClosedLoop& cl, int d, int g) {
  return cl.guard_name(d, g).rfind("switch_to_", 0) == 0;
}

// A unilateral spring at its rest is a kink of every force: MABEL's stance starts with the
// B-spring at its stop, and the slopes on either side of it differ by a factor of about -100.
// The flow starting there compresses the spring, so a derivative that is consistent with the
// simulation (and hence with the continuity rows) is the one-sided difference on the compression
// side. Returns +1 or -1, the direction of compression along coordinate j, if q sits within the
// step h of a unilateral spring's rest along j; 0 otherwise (difference centrally).
int unilateral_rest_side(const hzd::ClosedLoop& cl, const Eigen::VectorXd& q, int j, double h) {
  for (const auto& spring : cl.plant().description().springs) {
    if (!spring.unilateral) continue;
    const double coefficient = spring.deflection.coefficients[j];
    if (coefficient == 0.0) continue;
    if (std::abs(spring.deflection.value(q) - spring.rest) > std::abs(coefficient) * h) continue;
    return coefficient > 0.0 ? spring.compression_sign : -spring.compression_sign;
  }
  return 0;
}

}  // namespace

double path_row_smoothing(double path_tolerance) { return 0.1 * std::sqrt(path_tolerance); }

double path_row_integral(double row_value, double path_tolerance) {
  const double eps = path_row_smoothing(path_tolerance);
  return (row_value + eps) * (row_value + eps) - eps * eps;
}

std::vector<Phase> step_phases(const hzd::ClosedLoop& cl) {
  const std::string& re_origin = cl.description().re_origin_guard;
  int start = -1;
  for (int d = 0; d < cl.num_domains() && start < 0; ++d)
    for (int g = 0; g < cl.num_guards(d); ++g)
      if (cl.guard_name(d, g) == re_origin && !cl.transition(d, g).is_terminal()) {
        start = cl.transition(d, g).next_domain;
        break;
      }
  if (start < 0)
    throw ConfigError("gait optimisation: no closed-loop guard named '" + re_origin +
                      "' (the re-origin guard of [controller.re_origin]) to delimit a step");
  std::vector<Phase> phases;
  std::set<int> seen_hybrid;
  int d = start;
  for (;;) {
    if (static_cast<int>(phases.size()) >= cl.num_domains())
      throw ConfigError("gait optimisation: the phases from domain '" + cl.domain_name(start) +
                        "' do not return to it within " + std::to_string(cl.num_domains()) + " domains");
    Phase ph;
    ph.domain = d;
    ph.hybrid_domain = cl.hybrid_domain(d);
    ph.subphase = cl.subphase(d);
    ph.name = cl.domain_name(d);
    ph.first_of_domain = ph.subphase == 0;
    // The switch to the next subphase when there is one, else the first non-terminal guard.
    for (int g = 0; g < cl.num_guards(d) && ph.end_guard < 0; ++g)
      if (is_switch_guard(cl, d, g)) ph.end_guard = g;
    ph.last_of_domain = ph.end_guard < 0;
    for (int g = 0; g < cl.num_guards(d) && ph.end_guard < 0; ++g)
      if (!cl.transition(d, g).is_terminal()) ph.end_guard = g;
    if (ph.end_guard < 0)
      throw ConfigError("gait optimisation: domain '" + ph.name + "' has no guard leading to another phase");
    ph.end_guard_name = cl.guard_name(d, ph.end_guard);
    ph.next_domain = cl.transition(d, ph.end_guard).next_domain;
    ph.re_origin = ph.last_of_domain && ph.end_guard_name == re_origin;
    if (ph.first_of_domain && !seen_hybrid.insert(ph.hybrid_domain).second)
      throw ConfigError("gait optimisation: hybrid-model domain of '" + ph.name +
                        "' occurs twice in one step; the transcription supports each domain once per step");
    phases.push_back(ph);
    d = ph.next_domain;
    if (d == start) break;
  }
  if (!phases.back().re_origin)
    throw ConfigError("gait optimisation: the step does not end with the re-origin guard '" + re_origin + "'");
  if (!phases.front().first_of_domain)
    throw ConfigError("gait optimisation: the re-origin reset must lead into the first subphase of a domain");
  return phases;
}

namespace {

// What one hybrid-model domain of the step contributes to p.
struct DomainInfo {
  int hybrid = -1;
  std::string name;
  int first_phase = -1, last_phase = -1;
  hzd::VirtualConstraintStructure structure;
  int outputs = 0, degree = 0;
  int alpha_offset = -1, theta_offset = -1;
  std::vector<int> switch_indices;
  double phase_scale = 1.0;
  Eigen::VectorXd output_scale;
};

// Where a decision variable goes.
struct VariableTarget {
  int phase = -1;  // start.<phase> entry `entry`
  int entry = -1;
  int parameter = -1;  // or p[parameter]
};

struct PhaseEvaluation {
  bool ok = false;
  std::string failure;
  Eigen::VectorXd x_minus, x_plus;
  double duration = 0.0;
  Eigen::MatrixXd d_minus, d_plus;  // N × nw
  Eigen::RowVectorXd d_duration;    // 1 × nw
  // Largest and smallest c·q of each robot-file limit over the phase (Core::extremum_rows).
  Eigen::VectorXd max_value, min_value;
  Eigen::MatrixXd d_max, d_min;     // limits × nw
};

struct Evaluation {
  Eigen::VectorXd w;
  bool has_values = false, has_jacobians = false;
  bool ok = false;
  std::string failure;
  Eigen::VectorXd p;
  Eigen::MatrixXd dp;  // np × nw
  std::vector<PhaseEvaluation> phases;
};

}  // namespace

// Everything an evaluation needs; shared by the sets (which outlive no GaitNlp in normal use, but
// hold it by shared_ptr so that a copied Problem stays valid).
struct Core {
  std::shared_ptr<const hzd::ClosedLoop> cl;
  OptimisationDescription description;
  double speed = 0.0;
  std::vector<Phase> phases;
  std::vector<DomainInfo> domains;  // in order of first appearance in the step
  std::map<int, int> domain_of_hybrid;
  Scales scales;
  int n = 0, N = 0, np = 0, nw = 0;
  Eigen::VectorXd base_p;
  std::vector<VariableTarget> targets;
  std::map<std::string, opt::SetSpan> spans;
  std::vector<int> start_offset;  // per phase
  bool exact = true;

  std::vector<std::string> path_row_names, workspace_row_names;
  // The robot file's limits c·q as rows over the closed-loop state, whose extrema over each phase
  // the simulations report (the workspace rows); empty without workspace constraints.
  Eigen::MatrixXd extremum_rows;

  // The system the sensitivity runs integrate: the closed loop itself, or the closed loop with
  // difference-quotient model Jacobians.
  std::unique_ptr<detail::DifferenceModel> difference_model;
  const sim::HybridSystem& sensitivity_system() const {
    return difference_model ? static_cast<const sim::HybridSystem&>(*difference_model) : *cl;
  }

  // One simulator per phase and kind of run. Seeded ones integrate only the directions of the
  // decision variables their phase depends on (the seed count differs from phase to phase).
  mutable std::vector<std::unique_ptr<sim::Simulator>> values_simulators, sensitivity_simulators, seeded_simulators;
  mutable std::vector<std::vector<int>> seeded_columns;  // per phase: phase_columns(k)
  bool seeded = true;
  mutable Evaluation cache;

  sim::SimulationOptions simulation_options(bool sensitivities) const {
    sim::SimulationOptions o;
    o.rel_tol = description.simulation.rel_tol;
    o.abs_tol = description.simulation.abs_tol;
    o.t_max = description.simulation.max_phase_time;
    o.max_events = 1;
    // A phase that needs this many steps has gone wrong (e.g. it crossed a non-smooth point of the
    // flow); fail fast instead of grinding.
    o.max_num_steps = 20000;
    o.sensitivities = sensitivities;
    o.sensitivity_error_control = description.simulation.sensitivity_error_control;
    o.record_trajectory = false;
    o.record_events = false;
    o.extremum_rows = extremum_rows;
    return o;
  }

  const opt::SetSpan& span(const std::string& name) const { return spans.at(name); }
  bool has_set(const std::string& name) const { return spans.count(name) > 0; }

  Eigen::VectorXd start(const Eigen::VectorXd& w, int k) const { return w.segment(start_offset[static_cast<size_t>(k)], 2 * n); }

  // p(w) and, if asked, dp/dw (np × nw). Returns false if a phase rate after a transition is 0.
  bool assemble(const Eigen::VectorXd& w, Eigen::VectorXd& p, Eigen::MatrixXd* dp) const {
    p = base_p;
    if (dp) dp->setZero(np, nw);
    for (int v = 0; v < nw; ++v) {
      const auto& t = targets[static_cast<size_t>(v)];
      if (t.parameter < 0) continue;
      p[t.parameter] = w[v];
      if (dp) (*dp)(t.parameter, v) = 1.0;
    }
    bool ok = true;
    for (const auto& D : domains) {
      const int k0 = D.first_phase;
      const int off = start_offset[static_cast<size_t>(k0)];
      const Eigen::VectorXd z = start(w, k0);
      const Eigen::VectorXd q = z.head(n), dq = z.tail(n);
      const Eigen::VectorXd& c = D.structure.phase_gradient;
      const double theta_plus = c.dot(q) + D.structure.phase_offset;
      p[D.theta_offset] = theta_plus;
      if (dp) {
        dp->row(D.theta_offset).setZero();
        dp->row(D.theta_offset).segment(off, n) = c.transpose();
      }
      if (!exact) continue;
      const Eigen::MatrixXd& H = D.structure.output_matrix;
      const int M = D.degree;
      const Eigen::VectorXd y = H * q + D.structure.output_offset;
      const Eigen::VectorXd ydot = H * dq;
      const double theta_minus = p[D.theta_offset + 1];
      const double rate = c.dot(dq);
      const double span = theta_minus - theta_plus;
      if (!(std::abs(rate) > 1e-12) || span == 0.0) {
        ok = false;
        continue;
      }
      const double f = span / (M * rate);
      for (int i = 0; i < D.outputs; ++i) {
        const int a0 = D.alpha_offset + i, a1 = D.alpha_offset + i + D.outputs;
        p[a0] = y[i];
        p[a1] = y[i] + ydot[i] * f;
        if (!dp) continue;
        dp->row(a0).setZero();
        dp->row(a1).setZero();
        dp->row(a0).segment(off, n) = H.row(i);
        // f = (θ⁻ − c·q − θ₀)/(M c·q̇): df/dq = −cᵀ/(M rate), df/dq̇ = −f cᵀ/rate, df/dθ⁻ = 1/(M rate).
        dp->row(a1).segment(off, n) = H.row(i) - ydot[i] / (M * rate) * c.transpose();
        dp->row(a1).segment(off + n, n) = f * H.row(i) - ydot[i] * f / rate * c.transpose();
        dp->row(a1) += ydot[i] / (M * rate) * dp->row(D.theta_offset + 1);
      }
    }
    return ok;
  }

  const Evaluation& evaluate(const Eigen::VectorXd& w, bool jacobians) const {
    if (cache.has_values && cache.w.size() == w.size() && cache.w == w && (!jacobians || cache.has_jacobians))
      return cache;
    Evaluation& e = cache;
    e = Evaluation{};
    e.w = w;
    e.has_values = true;
    e.has_jacobians = jacobians;
    e.phases.resize(phases.size());
    if (!assemble(w, e.p, jacobians ? &e.dp : nullptr)) {
      e.failure = "a phase starts with zero phase rate (hybrid invariance undefined)";
      return e;
    }
    const bool seeded_run = jacobians && seeded;
    // Every phase has its own simulators, so that the phases can run on different threads.
    auto& simulators = seeded_run ? seeded_simulators : jacobians ? sensitivity_simulators : values_simulators;
    if (simulators.size() != phases.size()) simulators.resize(phases.size());
    if (seeded_run && seeded_columns.size() != phases.size()) seeded_columns.resize(phases.size());

    std::vector<std::exception_ptr> errors(phases.size());
    auto run_phase = [&](size_t k) {
      try {
        evaluate_phase(k, w, jacobians, seeded_run, simulators[k], e);
      } catch (...) {
        errors[k] = std::current_exception();
      }
    };
    const size_t workers = std::min(phases.size(), thread_count());
    if (workers <= 1) {
      // One after the other; a failed phase ends the evaluation (the later ones would not help).
      for (size_t k = 0; k < phases.size() && (k == 0 || e.phases[k - 1].ok); ++k) run_phase(k);
    } else {
      std::atomic<size_t> next{0};
      auto worker = [&]() {
        for (size_t k = next.fetch_add(1); k < phases.size(); k = next.fetch_add(1)) run_phase(k);
      };
      std::vector<std::thread> threads;
      try {
        for (size_t t = 1; t < workers; ++t) threads.emplace_back(worker);
      } catch (const std::system_error&) {
        // No more threads to be had: the ones started and this one share the phases.
      }
      worker();
      for (auto& t : threads) t.join();
    }
    // The outcome is the serial one whatever ran: the first phase that threw or failed decides,
    // and the phases after it count as not evaluated.
    e.ok = true;
    for (size_t k = 0; k < phases.size(); ++k) {
      if (errors[k]) {
        e.has_values = false;  // not a result to return from the cache
        std::rethrow_exception(errors[k]);
      }
      if (!e.phases[k].ok) {
        e.ok = false;
        e.failure = e.phases[k].failure;
        for (size_t later = k + 1; later < phases.size(); ++later) e.phases[later] = PhaseEvaluation{};
        break;
      }
    }
    return e;
  }

  size_t thread_count() const {
    const int wanted = description.simulation.threads;
    if (wanted > 0) return static_cast<size_t>(wanted);
    return std::max(1u, std::thread::hardware_concurrency());
  }

  // Simulates phase k of the step at w into e.phases[k]; reads only w, e.p and e.dp, so phases
  // may run concurrently.
  void evaluate_phase(size_t k, const Eigen::VectorXd& w, bool jacobians, bool seeded_run,
                      std::unique_ptr<sim::Simulator>& simulator, Evaluation& e) const {
    const Phase& ph = phases[k];
    PhaseEvaluation& r = e.phases[k];
    const int off = start_offset[k];
    const auto& layout = cl->state_layout();
    const Eigen::VectorXd z = start(w, static_cast<int>(k));
    const Eigen::VectorXd x0 = cl->make_state(ph.domain, z.head(n), z.tail(n), e.p);
    const auto stop = sim::StopCondition::at_event(ph.domain, ph.end_guard, sim::StopCondition::Side::before_reset);
    std::vector<int> columns;
    sim::SimulationResult run;
    if (seeded_run) {
      // Seed directions: the phase's decision variables, dz/dw_j = (dx0/dw_j, dp/dw_j).
      if (!simulator) {
        seeded_columns[k] = phase_columns(static_cast<int>(k));
        sim::SimulationOptions o = simulation_options(true);
        o.sensitivity_directions = static_cast<int>(seeded_columns[k].size());
        simulator = std::make_unique<sim::Simulator>(sensitivity_system(), o);
      }
      columns = seeded_columns[k];
      const auto k_cols = static_cast<Eigen::Index>(columns.size());
      Eigen::MatrixXd seeds = Eigen::MatrixXd::Zero(N + np, k_cols);
      for (Eigen::Index c = 0; c < k_cols; ++c) {
        const int j = columns[static_cast<size_t>(c)], entry = j - off;
        if (entry >= 0 && entry < 2 * n) seeds(entry < n ? layout.q_offset + entry : layout.dq_offset + entry - n, c) = 1.0;
        seeds.bottomRows(np).col(c) = e.dp.col(j);
      }
      run = simulator->run(ph.domain, 0.0, x0, e.p, stop, seeds);
    } else {
      if (!simulator)
        simulator = std::make_unique<sim::Simulator>(jacobians ? sensitivity_system() : *cl, simulation_options(jacobians));
      run = simulator->run(ph.domain, 0.0, x0, e.p, stop);
    }
    if (run.stop_reason != sim::StopReason::reached_stop_event || !run.final_state.allFinite()) {
      r.failure = ph.name + ": " + sim::to_string(run.stop_reason) + (run.message.empty() ? "" : " (" + run.message + ")");
      return;
    }
    r.ok = true;
    r.duration = run.final_time;
    r.x_minus = run.final_state;
    r.x_plus.resize(N);
    cl->reset(ph.domain, ph.end_guard, r.x_minus, e.p, r.x_plus);
    const auto limits = static_cast<Eigen::Index>(run.maxima.size());
    r.max_value.resize(limits);
    r.min_value.resize(limits);
    for (Eigen::Index i = 0; i < limits; ++i) {
      r.max_value[i] = run.maxima[static_cast<size_t>(i)].value;
      r.min_value[i] = run.minima[static_cast<size_t>(i)].value;
    }
    if (!jacobians) return;
    if (seeded_run) {
      const sim::DirectionalJacobians& J = *run.directional_jacobians;
      r.d_minus = Eigen::MatrixXd::Zero(N, nw);
      r.d_duration = Eigen::RowVectorXd::Zero(nw);
      for (size_t c = 0; c < columns.size(); ++c) {
        r.d_minus.col(columns[c]) = J.dxf.col(static_cast<Eigen::Index>(c));
        r.d_duration[columns[c]] = J.dtf[static_cast<Eigen::Index>(c)];
      }
    } else {
      const sim::StepJacobians& J = *run.jacobians;
      r.d_minus = J.dxf_dp * e.dp;
      r.d_minus.middleCols(off, n) += J.dxf_dx0.middleCols(layout.q_offset, n);
      r.d_minus.middleCols(off + n, n) += J.dxf_dx0.middleCols(layout.dq_offset, n);
      r.d_duration = J.dtf_dp * e.dp;
      r.d_duration.segment(off, n) += J.dtf_dx0.segment(layout.q_offset, n);
      r.d_duration.segment(off + n, n) += J.dtf_dx0.segment(layout.dq_offset, n);
    }
    Eigen::MatrixXd Rx = Eigen::MatrixXd::Zero(N, N), Rp = Eigen::MatrixXd::Zero(N, np);
    sensitivity_system().reset_jacobians(ph.domain, ph.end_guard, r.x_minus, e.p, Rx, Rp);
    r.d_plus = Rx * r.d_minus + Rp * e.dp;
    r.d_max.resize(limits, nw);
    r.d_min.resize(limits, nw);
    for (Eigen::Index i = 0; i < limits; ++i) {
      r.d_max.row(i) = chained(run.maxima[static_cast<size_t>(i)], e.dp, off, columns);
      r.d_min.row(i) = chained(run.minima[static_cast<size_t>(i)], e.dp, off, columns);
    }
  }

  // d/dw of a simulated quantity given d/d(x0, p), for a phase whose start (q, q̇) is at `off`;
  // or given its derivatives along the seed directions, the w columns `columns`.
  Eigen::RowVectorXd chained(const sim::StateExtremum& x, const Eigen::MatrixXd& dp, int off,
                             const std::vector<int>& columns) const {
    if (!columns.empty()) {
      Eigen::RowVectorXd d = Eigen::RowVectorXd::Zero(nw);
      for (size_t c = 0; c < columns.size(); ++c) d[columns[c]] = x.d_dseed[static_cast<Eigen::Index>(c)];
      return d;
    }
    const auto& layout = cl->state_layout();
    Eigen::RowVectorXd d = x.d_dp * dp;
    d.segment(off, n) += x.d_dx0.segment(layout.q_offset, n);
    d.segment(off + n, n) += x.d_dx0.segment(layout.dq_offset, n);
    return d;
  }

  // The decision-vector columns of the variable sets a phase depends on.
  std::vector<int> phase_columns(int k) const {
    std::vector<int> out;
    for (const auto& name : phase_dependencies(k)) {
      const opt::SetSpan& s = span(name);
      for (Eigen::Index j = s.offset; j < s.offset + s.size; ++j) out.push_back(static_cast<int>(j));
    }
    return out;
  }

  // The variable sets a phase's outcome depends on.
  std::vector<std::string> phase_dependencies(int k) const {
    std::vector<std::string> out;
    const Phase& ph = phases[static_cast<size_t>(k)];
    auto add = [&](const std::string& name) {
      if (has_set(name) && std::find(out.begin(), out.end(), name) == out.end()) out.push_back(name);
    };
    add("start." + ph.name);
    const DomainInfo& D = domains[static_cast<size_t>(domain_of_hybrid.at(ph.hybrid_domain))];
    add("start." + phases[static_cast<size_t>(D.first_phase)].name);
    add("alpha." + D.name);
    add("theta_end." + D.name);
    add("switch." + D.name);
    add("vc." + ph.name);
    return out;
  }

  std::vector<std::string> all_dependencies() const {
    std::vector<std::string> out;
    for (size_t k = 0; k < phases.size(); ++k)
      for (const auto& s : phase_dependencies(static_cast<int>(k)))
        if (std::find(out.begin(), out.end(), s) == out.end()) out.push_back(s);
    return out;
  }

  // Step length (memory of the re-origin reset) and step time, with derivatives if asked.
  void step(const Evaluation& e, double& length, double& time, Eigen::RowVectorXd* d_length,
            Eigen::RowVectorXd* d_time) const {
    const int slot = cl->state_layout().memory_step_length;
    const PhaseEvaluation& last = e.phases.back();
    length = last.x_plus[slot];
    time = 0.0;
    for (const auto& r : e.phases) time += r.duration;
    if (d_length) *d_length = last.d_plus.row(slot);
    if (d_time) {
      d_time->setZero(nw);
      for (const auto& r : e.phases) *d_time += r.d_duration;
    }
  }
};

namespace {

using Compute = std::function<void(const Core&, const Evaluation&, Eigen::Ref<Eigen::VectorXd>, Eigen::MatrixXd*)>;

// A set's rows (and, with J, their Jacobian w.r.t. the whole decision vector) from an evaluation.
using GaitConstraint = detail::CachedConstraintSet<Evaluation>;
using GaitCost = detail::CachedCostTerm<Evaluation>;

detail::CachedEvaluation<Evaluation> core_evaluation(std::shared_ptr<const Core> core) {
  return [core = std::move(core)](const Eigen::VectorXd& w, bool jacobians) -> const Evaluation& {
    return core->evaluate(w, jacobians);
  };
}

std::shared_ptr<GaitConstraint> make_constraint(std::string name, Eigen::VectorXd lower, Eigen::VectorXd upper,
                                                Eigen::VectorXd scaling, std::vector<std::string> dependencies,
                                                std::shared_ptr<const Core> core, Compute compute) {
  auto rows = [core, compute](const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g) { compute(*core, e, g, nullptr); };
  auto jacobian = [core, compute, rows = lower.size()](const Evaluation& e, const std::string& variable_set,
                                                      Eigen::Ref<Eigen::VectorXd> values) {
    Eigen::VectorXd g(rows);
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(rows, core->nw);
    compute(*core, e, g, &J);
    const auto& span = core->span(variable_set);
    opt::dense_block(values, rows, span.size) = J.middleCols(span.offset, span.size);
  };
  return std::make_shared<GaitConstraint>(std::move(name), std::move(lower), std::move(upper), std::move(scaling),
                                          std::move(dependencies), core_evaluation(core), std::move(rows),
                                          std::move(jacobian));
}

using CostCompute = std::function<double(const Core&, const Evaluation&, Eigen::RowVectorXd*)>;

std::shared_ptr<GaitCost> make_cost(std::string name, double weight, std::vector<std::string> dependencies,
                                    std::shared_ptr<const Core> core, CostCompute compute) {
  auto value = [core, compute](const Evaluation& e) { return compute(*core, e, nullptr); };
  auto gradient = [core, compute](const Evaluation& e, const std::string& variable_set,
                                  Eigen::Ref<Eigen::VectorXd> out) {
    Eigen::RowVectorXd d;
    compute(*core, e, &d);
    const auto& span = core->span(variable_set);
    out = d.segment(span.offset, span.size).transpose();
  };
  return std::make_shared<GaitCost>(std::move(name), weight, std::move(dependencies), core_evaluation(core),
                                    std::move(value), std::move(gradient));
}

// Coordinates held by holonomic coordinate constraints of a hybrid-model domain, with values.
std::map<int, double> pinned_coordinates(const hzd::HybridPlant& plant, int hybrid) {
  std::map<int, double> out;
  for (const auto& c : plant.domains()[static_cast<size_t>(hybrid)].constraints)
    if (c.kind == hzd::PlantConstraint::Kind::coordinate) out[c.coordinate] = c.value;
  return out;
}

Scales make_scales(const hzd::ClosedLoop& cl, const ScalingSettings& s) {
  const auto& robot = cl.plant().description();
  const int n = robot.num_coordinates();
  Scales out;
  out.length = s.length;
  out.time = s.time;
  out.coordinate = Eigen::VectorXd::Ones(n);
  for (int j = 0; j < n; ++j) {
    double length_gain = 0.0, angle_gain = 0.0;
    for (size_t i = 0; i < robot.linkage_coordinates.size(); ++i) {
      const double t = std::abs(robot.transmission(static_cast<Eigen::Index>(i), j));
      double& gain = robot.is_length_linkage_coordinate(i) ? length_gain : angle_gain;
      gain = std::max(gain, t);
    }
    if (length_gain > 0.0)
      out.coordinate[j] = s.length / length_gain;
    else if (angle_gain > 0.0)
      out.coordinate[j] = 1.0 / angle_gain;
  }
  double mass = 0.0;
  for (const auto& b : robot.bodies) mass += b.mass;
  if (robot.boom) mass += robot.boom->weight_mass;
  out.weight = mass * robot.gravity.norm();
  out.force = s.force.value_or(out.weight > 0.0 ? out.weight : 1.0);
  out.torque.resize(static_cast<Eigen::Index>(robot.actuators.size()));
  for (size_t a = 0; a < robot.actuators.size(); ++a)
    out.torque[static_cast<Eigen::Index>(a)] =
        s.torque.value_or(robot.actuators[a].torque_limit ? *robot.actuators[a].torque_limit : out.weight * s.length);
  return out;
}

std::string hybrid_name(const hzd::ClosedLoop& cl, int hybrid) {
  return cl.plant().domains()[static_cast<size_t>(hybrid)].name;
}

}  // namespace

struct GaitNlp::Impl {
  std::shared_ptr<Core> core;
  opt::Problem problem;
  double cost_weight = 1.0;
};

GaitNlp::~GaitNlp() = default;

GaitNlp::GaitNlp(std::shared_ptr<const hzd::ClosedLoop> closed_loop, OptimisationDescription description,
                 double target_speed, const GaitPoint& initial)
    : impl_(std::make_unique<Impl>()) {
  if (!closed_loop) throw ConfigError("gait optimisation: no closed loop");
  if (closed_loop->correction_polynomials())
    throw ConfigError("gait optimisation: build the closed loop with correction polynomials off "
                      "(ClosedLoopOptions::correction_polynomials = false); invariance is imposed on the coefficients");
  if (!std::isfinite(target_speed) || !(target_speed > 0.0))
    throw DataError("gait optimisation: target speed must be > 0, got " + std::to_string(target_speed));
  auto core = std::make_shared<Core>();
  impl_->core = core;
  Core& C = *core;
  C.cl = closed_loop;
  const hzd::ClosedLoop& cl = *closed_loop;
  C.description = std::move(description);
  const OptimisationDescription& desc = C.description;
  C.speed = target_speed;
  C.phases = step_phases(cl);
  C.exact = desc.variables.hybrid_invariance == InvarianceMode::exact;
  C.seeded = desc.simulation.seeded_sensitivities;
  C.n = cl.plant().num_coordinates();
  C.N = cl.state_dim();
  C.np = cl.param_dim();
  const int n = C.n;
  const int K = static_cast<int>(C.phases.size());
  if (initial.parameters.size() != C.np || static_cast<int>(initial.starts.size()) != K)
    throw ConfigError("gait optimisation: the initial gait has " + std::to_string(initial.parameters.size()) +
                      " parameters and " + std::to_string(initial.starts.size()) + " phase starts; expected " +
                      std::to_string(C.np) + " and " + std::to_string(K));
  for (const auto& s : initial.starts)
    if (s.size() != 2 * n) throw ConfigError("gait optimisation: a phase start state is not (q, q̇) of size 2n");
  C.base_p = initial.parameters;
  if (C.description.simulation.model_jacobians == ModelJacobians::central_difference)
    C.difference_model = std::make_unique<detail::DifferenceModel>(cl, C.description.simulation.difference_step);
  C.scales = make_scales(cl, desc.scaling);
  const Scales& sc = C.scales;
  const auto& layout = cl.parameter_layout();
  const auto& robot = cl.plant().description();

  for (int k = 0; k < K; ++k) {
    const Phase& ph = C.phases[static_cast<size_t>(k)];
    if (ph.first_of_domain) {
      DomainInfo D;
      D.hybrid = ph.hybrid_domain;
      D.name = hybrid_name(cl, ph.hybrid_domain);
      D.first_phase = k;
      D.structure = cl.constraint_structure(ph.hybrid_domain);
      D.outputs = D.structure.num_outputs();
      D.degree = D.structure.degree;
      D.alpha_offset = layout.block("alpha." + D.name).offset;
      D.theta_offset = layout.block("theta." + D.name).offset;
      if (const auto* b = layout.find_block("switch." + D.name))
        for (int i = 0; i < b->size; ++i) D.switch_indices.push_back(b->offset + i);
      D.phase_scale = D.structure.phase_gradient.cwiseAbs().dot(sc.coordinate);
      D.output_scale = D.structure.output_matrix.cwiseAbs() * sc.coordinate;
      C.domain_of_hybrid[D.hybrid] = static_cast<int>(C.domains.size());
      C.domains.push_back(std::move(D));
    }
    DomainInfo& D = C.domains[static_cast<size_t>(C.domain_of_hybrid.at(ph.hybrid_domain))];
    D.last_phase = k;
  }

  std::set<int> fixed(desc.variables.fixed_indices.begin(), desc.variables.fixed_indices.end());
  std::map<int, std::pair<double, double>> user_bounds;
  for (const auto& b : desc.variables.bounds) user_bounds[b.index] = {b.lower, b.upper};

  // ---- variable sets ----
  opt::Problem& problem = impl_->problem;
  Eigen::Index offset = 0;
  auto add_set = [&](const std::string& name, const std::vector<VariableTarget>& targets, Eigen::VectorXd init,
                     Eigen::VectorXd lower, Eigen::VectorXd upper, Eigen::VectorXd scale) {
    if (targets.empty()) return;
    for (Eigen::Index i = 0; i < init.size(); ++i) init[i] = std::clamp(init[i], lower[i], upper[i]);
    problem.add_variable_set(opt::VariableSet(name, init, lower, upper, scale));
    C.spans[name] = {name, offset, static_cast<Eigen::Index>(targets.size())};
    offset += static_cast<Eigen::Index>(targets.size());
    C.targets.insert(C.targets.end(), targets.begin(), targets.end());
  };
  auto parameter_set = [&](const std::string& name, const std::vector<int>& indices,
                           const std::function<double(int)>& scale_of,
                           const std::function<std::pair<double, double>(int)>& bounds_of) {
    std::vector<VariableTarget> targets;
    std::vector<double> init, lo, hi, scale;
    for (int index : indices) {
      if (fixed.count(index)) continue;
      targets.push_back({-1, -1, index});
      init.push_back(initial.parameters[index]);
      auto b = bounds_of(index);
      if (const auto it = user_bounds.find(index); it != user_bounds.end()) {
        b.first = std::max(b.first, it->second.first);
        b.second = std::min(b.second, it->second.second);
        if (b.first > b.second) b = it->second;
      }
      lo.push_back(b.first);
      hi.push_back(b.second);
      scale.push_back(scale_of(index));
    }
    add_set(name, targets, to_vector(init), to_vector(lo), to_vector(hi), to_vector(scale));
  };
  const auto unbounded = [](int) { return std::pair<double, double>(-opt::infinity, opt::infinity); };

  C.start_offset.assign(static_cast<size_t>(K), -1);
  for (int k = 0; k < K; ++k) {
    const Phase& ph = C.phases[static_cast<size_t>(k)];
    std::vector<VariableTarget> targets;
    for (int j = 0; j < 2 * n; ++j) targets.push_back({k, j, -1});
    Eigen::VectorXd scale(2 * n);
    scale << sc.coordinate, sc.coordinate / sc.time;
    C.start_offset[static_cast<size_t>(k)] = static_cast<int>(offset);
    add_set("start." + ph.name, targets, initial.starts[static_cast<size_t>(k)],
            Eigen::VectorXd::Constant(2 * n, -opt::infinity), Eigen::VectorXd::Constant(2 * n, opt::infinity), scale);
  }

  for (const DomainInfo& D : C.domains) {
    // Convex-hull bounds: an output that is (up to scale) a limited combination once the domain's
    // pinned coordinates are substituted keeps its whole curve in range if its coefficients do.
    const auto pinned = pinned_coordinates(cl.plant(), D.hybrid);
    std::vector<std::pair<double, double>> hull(static_cast<size_t>(D.outputs),
                                                {-opt::infinity, opt::infinity});
    if (desc.constraints.workspace)
      for (const auto& limit : robot.limits) {
        Eigen::VectorXd c = limit.coordinate.coefficients;
        double c0 = limit.coordinate.offset;
        for (const auto& [j, value] : pinned) {
          c0 += c[j] * value;
          c[j] = 0.0;
        }
        if (c.cwiseAbs().maxCoeff() == 0.0) continue;
        for (int i = 0; i < D.outputs; ++i) {
          const Eigen::VectorXd h = D.structure.output_matrix.row(i).transpose();
          Eigen::Index j;
          h.cwiseAbs().maxCoeff(&j);
          const double a = c[j] / h[j];
          if (a == 0.0 || (c - a * h).norm() > 1e-12 * c.norm()) continue;
          const double y0 = D.structure.output_offset[i];
          double lo = (limit.lower - c0) / a + y0, hi = (limit.upper - c0) / a + y0;
          if (a < 0.0) std::swap(lo, hi);
          auto& b = hull[static_cast<size_t>(i)];
          b.first = std::max(b.first, lo);
          b.second = std::min(b.second, hi);
        }
      }
    std::vector<int> alpha;
    for (int k = C.exact ? 2 : 0; k <= D.degree; ++k)
      for (int i = 0; i < D.outputs; ++i) alpha.push_back(D.alpha_offset + i + D.outputs * k);
    parameter_set("alpha." + D.name, alpha,
                  [&](int index) { return std::max(1e-3, D.output_scale[(index - D.alpha_offset) % D.outputs]); },
                  [&](int index) {
                    const auto b = hull[static_cast<size_t>((index - D.alpha_offset) % D.outputs)];
                    return b.first <= b.second ? b : std::pair<double, double>(-opt::infinity, opt::infinity);
                  });
    parameter_set("theta_end." + D.name, {D.theta_offset + 1}, [&](int) { return D.phase_scale; }, unbounded);
    if (desc.variables.switches)
      parameter_set("switch." + D.name, D.switch_indices, [&](int) { return D.phase_scale; }, unbounded);
  }
  if (desc.variables.virtual_compliance)
    for (const Phase& ph : C.phases) {
      const auto* block = layout.find_block("vc." + ph.name);
      if (!block) continue;
      const auto& dc = cl.domain_controller(ph.domain);
      std::vector<int> indices;
      std::map<int, std::pair<double, double>> bound;
      std::map<int, double> scale;
      for (const auto& vc : dc.virtual_compliance) {
        const int ks = layout.entry("vc." + ph.name + "." + vc.input + ".stiffness");
        const int kr = layout.entry("vc." + ph.name + "." + vc.input + ".rest");
        indices.push_back(ks);
        indices.push_back(kr);
        const double q_scale = vc.coordinate.coefficients.cwiseAbs().dot(sc.coordinate);
        double u_scale = 1.0;
        for (size_t a = 0; a < robot.actuators.size(); ++a)
          if (robot.actuators[a].name == vc.input) u_scale = sc.torque[static_cast<Eigen::Index>(a)];
        scale[ks] = u_scale / std::max(q_scale, 1e-12);
        scale[kr] = q_scale;
        bound[ks] = {0.0, opt::infinity};
        bound[kr] = {-opt::infinity, opt::infinity};
      }
      parameter_set("vc." + ph.name, indices, [&](int i) { return scale.at(i); }, [&](int i) { return bound.at(i); });
    }
  C.nw = static_cast<int>(offset);

  // ---- constraint sets ----
  const std::shared_ptr<const Core> cc = core;
  const auto& state = cl.state_layout();
  auto add_constraint = [&](const std::string& name, Eigen::VectorXd lo, Eigen::VectorXd hi, Eigen::VectorXd scale,
                            std::vector<std::string> deps, Compute compute) {
    if (lo.size() == 0) return;
    problem.add_constraint_set(
        make_constraint(name, std::move(lo), std::move(hi), std::move(scale), std::move(deps), cc, std::move(compute)));
  };

  for (int k = 0; k < K; ++k) {
    const int prev = (k + K - 1) % K;
    std::vector<std::string> deps = C.phase_dependencies(prev);
    const std::string own = "start." + C.phases[static_cast<size_t>(k)].name;
    if (std::find(deps.begin(), deps.end(), own) == deps.end()) deps.push_back(own);
    Eigen::VectorXd scale(2 * n);
    scale << sc.coordinate, sc.coordinate / sc.time;
    add_constraint("continuity." + C.phases[static_cast<size_t>(k)].name, Eigen::VectorXd::Zero(2 * n),
                   Eigen::VectorXd::Zero(2 * n), scale, deps,
                   [k, prev](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                     const auto& st = c.cl->state_layout();
                     const PhaseEvaluation& r = e.phases[static_cast<size_t>(prev)];
                     const int n = c.n;
                     g.head(n) = r.x_plus.segment(st.q_offset, n) - c.start(e.w, k).head(n);
                     g.tail(n) = r.x_plus.segment(st.dq_offset, n) - c.start(e.w, k).tail(n);
                     if (!J) return;
                     J->topRows(n) = r.d_plus.middleRows(st.q_offset, n);
                     J->bottomRows(n) = r.d_plus.middleRows(st.dq_offset, n);
                     J->middleCols(c.start_offset[static_cast<size_t>(k)], 2 * n) -= Eigen::MatrixXd::Identity(2 * n, 2 * n);
                   });
  }

  for (const DomainInfo& D : C.domains) {
    const int last = D.last_phase;
    const int hybrid = D.hybrid;
    const double s_end = desc.constraints.phase_end;
    add_constraint("phase_end." + D.name, Eigen::VectorXd::Constant(1, s_end), Eigen::VectorXd::Constant(1, s_end),
                   Eigen::VectorXd::Ones(1), C.phase_dependencies(last),
                   [last, hybrid](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                     // s(q⁻) = (θ(q⁻) − θ⁺)/(θ⁻ − θ⁺)
                     const DomainInfo& d = c.domains[static_cast<size_t>(c.domain_of_hybrid.at(hybrid))];
                     const auto& st = c.cl->state_layout();
                     const PhaseEvaluation& r = e.phases[static_cast<size_t>(last)];
                     const Eigen::VectorXd& cg = d.structure.phase_gradient;
                     const double theta = cg.dot(r.x_minus.segment(st.q_offset, c.n)) + d.structure.phase_offset;
                     const double tp = e.p[d.theta_offset], tm = e.p[d.theta_offset + 1];
                     const double span = tm - tp;
                     const double s = (theta - tp) / span;
                     g[0] = s;
                     if (J)
                       J->row(0) = (cg.transpose() * r.d_minus.middleRows(st.q_offset, c.n) - e.dp.row(d.theta_offset) -
                                    s * (e.dp.row(d.theta_offset + 1) - e.dp.row(d.theta_offset))) /
                                   span;
                   });
    if (!D.switch_indices.empty()) {
      const int S = static_cast<int>(D.switch_indices.size());
      std::vector<std::string> deps = C.phase_dependencies(D.first_phase);
      add_constraint("switch_order." + D.name, Eigen::VectorXd::Constant(S, 0.02), Eigen::VectorXd::Constant(S, 0.98),
                     Eigen::VectorXd::Ones(S), deps,
                     [hybrid](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                       const DomainInfo& d = c.domains[static_cast<size_t>(c.domain_of_hybrid.at(hybrid))];
                       const double tp = e.p[d.theta_offset], tm = e.p[d.theta_offset + 1];
                       for (size_t i = 0; i < d.switch_indices.size(); ++i) {
                         const double ts = e.p[d.switch_indices[i]];
                         g[static_cast<Eigen::Index>(i)] = (ts - tp) / (tm - tp);
                         if (!J) continue;
                         // s = (θ_s − θ⁺)/(θ⁻ − θ⁺)
                         const double span = tm - tp;
                         J->row(static_cast<Eigen::Index>(i)) = e.dp.row(d.switch_indices[i]) / span -
                                                                 (ts - tp) / (span * span) * e.dp.row(d.theta_offset + 1) +
                                                                 (ts - tm) / (span * span) * e.dp.row(d.theta_offset);
                       }
                     });
    }
    if (!C.exact) {
      const int p_d = D.outputs;
      Eigen::VectorXd scale(2 * p_d);
      scale << D.output_scale.cwiseMax(1e-3), D.output_scale.cwiseMax(1e-3);
      std::vector<std::string> deps = {"start." + C.phases[static_cast<size_t>(D.first_phase)].name};
      for (const std::string& s : {"alpha." + D.name, "theta_end." + D.name})
        if (C.has_set(s)) deps.push_back(s);
      add_constraint("invariance." + D.name, Eigen::VectorXd::Zero(2 * p_d), Eigen::VectorXd::Zero(2 * p_d), scale, deps,
                     [hybrid](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                       const DomainInfo& d = c.domains[static_cast<size_t>(c.domain_of_hybrid.at(hybrid))];
                       const int n = c.n, off = c.start_offset[static_cast<size_t>(d.first_phase)];
                       const Eigen::VectorXd z = c.start(e.w, d.first_phase);
                       const Eigen::MatrixXd& H = d.structure.output_matrix;
                       const Eigen::VectorXd& cg = d.structure.phase_gradient;
                       const Eigen::VectorXd y = H * z.head(n) + d.structure.output_offset, ydot = H * z.tail(n);
                       const double tp = e.p[d.theta_offset], tm = e.p[d.theta_offset + 1];
                       const double rate = cg.dot(z.tail(n));
                       const int M = d.degree, P = d.outputs;
                       const double f = (tm - tp) / (M * rate);
                       for (int i = 0; i < P; ++i) {
                         const int a0 = d.alpha_offset + i, a1 = d.alpha_offset + i + P;
                         g[i] = e.p[a0] - y[i];
                         g[P + i] = e.p[a1] - e.p[a0] - ydot[i] * f;
                         if (!J) continue;
                         J->row(i) = e.dp.row(a0);
                         J->row(i).segment(off, n) -= H.row(i);
                         Eigen::RowVectorXd df = (e.dp.row(d.theta_offset + 1) - e.dp.row(d.theta_offset)) / (M * rate);
                         df.segment(off + n, n) -= f / rate * cg.transpose();
                         J->row(P + i) = e.dp.row(a1) - e.dp.row(a0) - ydot[i] * df;
                         J->row(P + i).segment(off + n, n) -= f * H.row(i);
                       }
                     });
    }
  }

  // Path-constraint integrals, summed over the phases.
  {
    struct PathRow {
      int slot;
      double scale;
    };
    std::vector<PathRow> rows;
    std::vector<std::string> names;
    const double T = sc.time;
    bool any_limit = false;
    for (const auto& a : robot.actuators) any_limit = any_limit || a.torque_limit.has_value();
    double torque2 = 0.0;
    for (Eigen::Index a = 0; a < sc.torque.size(); ++a) torque2 = std::max(torque2, sc.torque[a] * sc.torque[a]);
    bool any_normal = false, any_tangential = false, any_clearance = false;
    for (const auto& ph : C.phases) {
      for (const auto& c : cl.plant().domains()[static_cast<size_t>(ph.hybrid_domain)].constraints)
        if (c.kind == hzd::PlantConstraint::Kind::point) (c.axis == 1 ? any_normal : any_tangential) = true;
      any_clearance = any_clearance || cl.domain_controller(ph.domain).clearance.has_value();
    }
    const auto& path = cl.description().path;
    const auto& cs = desc.constraints;
    auto add_row = [&](const char* name, int slot, double scale) {
      rows.push_back({slot, scale});
      names.push_back(name);
    };
    if (cs.torque_limits && any_limit) add_row("torque_limit", state.acc_torque_limit, torque2 * T);
    if (cs.normal_force && any_normal) add_row("normal_force", state.acc_normal_force, sc.force * sc.force * T);
    if (cs.friction && any_normal && any_tangential) add_row("friction", state.acc_friction, sc.force * sc.force * T);
    if (cs.clearance && any_clearance) add_row("clearance", state.acc_clearance, sc.length * sc.length * T);
    if (cs.phase_monotone && path.min_phase_rate > 0.0) add_row("phase_rate", state.acc_phase_rate, 1.0 / T);
    // Each row is a smoothed root of its scaled integral I, √(I + ε²) − ε (path_row_smoothing):
    // an L2 norm of the violation. The integral itself has a vanishing gradient wherever it is
    // small, so that a solver approaching its bound needs multipliers of order 1/√tolerance
    // (Ipopt's dual infeasibility reached 1e6 on MABEL); the root keeps the gradient of order one,
    // and ε keeps it smooth and bounded where the integral is only integration noise.
    const int R = static_cast<int>(rows.size());
    const double eps = path_row_smoothing(cs.path_tolerance);
    const double bound = std::sqrt(cs.path_tolerance + eps * eps) - eps;  // I = tolerance
    Eigen::VectorXd lo = Eigen::VectorXd::Constant(R, -opt::infinity), hi = Eigen::VectorXd::Constant(R, bound),
                    scale = Eigen::VectorXd::Ones(R);
    core->path_row_names = names;
    add_constraint("path", lo, hi, scale, C.all_dependencies(),
                   [rows, eps](const Core&, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                     for (size_t r = 0; r < rows.size(); ++r) {
                       const auto row = static_cast<Eigen::Index>(r);
                       double integral = 0.0;
                       if (J) J->row(row).setZero();
                       for (const auto& ph : e.phases) {
                         integral += ph.x_minus[rows[r].slot];
                         if (J) J->row(row) += ph.d_minus.row(rows[r].slot);
                       }
                       // An integrator can return a tiny negative value for an integral of squares.
                       const double scaled = std::max(integral / rows[r].scale, 0.0);
                       const double root = std::sqrt(scaled + eps * eps);
                       g[row] = root - eps;
                       if (J) J->row(row) /= 2.0 * root * rows[r].scale;
                     }
                   });
  }

  // Normal force at the start of every contact domain (differences of the closed loop's
  // evaluation; the start state and p enter it directly).
  if (desc.constraints.normal_force) {
    struct ContactRow {
      int phase, lambda;
    };
    std::vector<ContactRow> rows;
    for (int k = 0; k < K; ++k) {
      const Phase& ph = C.phases[static_cast<size_t>(k)];
      if (!ph.first_of_domain) continue;
      const auto& cons = cl.plant().domains()[static_cast<size_t>(ph.hybrid_domain)].constraints;
      for (size_t i = 0; i < cons.size(); ++i)
        if (cons[i].kind == hzd::PlantConstraint::Kind::point && cons[i].axis == 1) rows.push_back({k, static_cast<int>(i)});
    }
    if (!rows.empty()) {
      std::vector<std::string> deps;
      for (const auto& r : rows)
        for (const auto& d : C.phase_dependencies(r.phase))
          if (std::find(deps.begin(), deps.end(), d) == deps.end()) deps.push_back(d);
      const double step = desc.simulation.difference_step;
      add_constraint("contact_start", Eigen::VectorXd::Constant(static_cast<Eigen::Index>(rows.size()),
                                                                desc.constraints.contact_start_force * sc.weight),
                     Eigen::VectorXd::Constant(static_cast<Eigen::Index>(rows.size()), opt::infinity),
                     Eigen::VectorXd::Constant(static_cast<Eigen::Index>(rows.size()), sc.force), deps,
                     [rows, step](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                       const int n = c.n;
                       for (size_t r = 0; r < rows.size(); ++r) {
                         const Phase& ph = c.phases[static_cast<size_t>(rows[r].phase)];
                         const Eigen::VectorXd z = c.start(e.w, rows[r].phase);
                         auto force = [&](const Eigen::VectorXd& zz, const Eigen::VectorXd& pp) {
                           const Eigen::VectorXd x = c.cl->make_state(ph.domain, zz.head(n), zz.tail(n), pp);
                           return c.cl->evaluate(ph.domain, x, pp).lambda[rows[r].lambda];
                         };
                         g[static_cast<Eigen::Index>(r)] = force(z, e.p);
                         if (!J) continue;
                         Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(c.nw);
                         Eigen::VectorXd zs = z;
                         const int off = c.start_offset[static_cast<size_t>(rows[r].phase)];
                         const Eigen::VectorXd q_start = z.head(n);
                         for (int j = 0; j < 2 * n; ++j) {
                           const double h = step * std::max(1.0, std::abs(z[j]));
                           const int side = j < n ? unilateral_rest_side(*c.cl, q_start, j, h) : 0;
                           if (side != 0) {
                             zs[j] = z[j] + side * h;
                             const double f_side = force(zs, e.p);
                             zs[j] = z[j];
                             row[off + j] += (f_side - g[static_cast<Eigen::Index>(r)]) / (side * h);
                             continue;
                           }
                           zs[j] = z[j] + h;
                           const double fp = force(zs, e.p);
                           zs[j] = z[j] - h;
                           const double fm = force(zs, e.p);
                           zs[j] = z[j];
                           row[off + j] += (fp - fm) / (2 * h);
                         }
                         Eigen::VectorXd ps = e.p;
                         for (int j : c.cl->active_parameters(ph.domain)) {
                           const double h = step * std::max(1.0, std::abs(e.p[j]));
                           ps[j] = e.p[j] + h;
                           const double fp = force(z, ps);
                           ps[j] = e.p[j] - h;
                           const double fm = force(z, ps);
                           ps[j] = e.p[j];
                           row += (fp - fm) / (2 * h) * e.dp.row(j);
                         }
                         J->row(static_cast<Eigen::Index>(r)) = row;
                       }
                     });
    }
  }

  if (desc.constraints.speed) {
    // |ℓ/T − v| ≤ tol as (v − tol) T ≤ ℓ ≤ (v + tol) T: no division, so an iterate whose step
    // length passes through zero stays well defined.
    const double tol = desc.constraints.speed_tolerance;
    const int rows = tol > 0.0 ? 2 : 1;
    const double scale = target_speed * sc.time;
    Eigen::VectorXd lo = Eigen::VectorXd::Zero(rows), hi = tol > 0.0 ? Eigen::VectorXd::Constant(rows, opt::infinity).eval()
                                                                        : Eigen::VectorXd::Zero(rows).eval();
    add_constraint("speed", lo, hi, Eigen::VectorXd::Constant(rows, scale), C.all_dependencies(),
                   [target_speed, tol](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                     double L, T;
                     Eigen::RowVectorXd dL, dT;
                     c.step(e, L, T, J ? &dL : nullptr, J ? &dT : nullptr);
                     g[0] = L - (target_speed - tol) * T;
                     if (J) J->row(0) = dL - (target_speed - tol) * dT;
                     if (tol > 0.0) {
                       g[1] = (target_speed + tol) * T - L;
                       if (J) J->row(1) = (target_speed + tol) * dT - dL;
                     }
                   });
  }

  for (const auto& f : desc.constraints.domain_fractions) {
    std::vector<int> members;
    for (int k = 0; k < K; ++k)
      if (C.phases[static_cast<size_t>(k)].hybrid_domain == f.hybrid_domain) members.push_back(k);
    if (members.empty())
      throw ConfigError(desc.file + ": optimisation.constraints.domain_fractions: domain '" + f.domain +
                        "' is not part of the step");
    add_constraint("fraction." + f.domain, Eigen::VectorXd::Constant(1, f.lower), Eigen::VectorXd::Constant(1, f.upper),
                   Eigen::VectorXd::Ones(1), C.all_dependencies(),
                   [members](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                     double L, T, t = 0.0;
                     Eigen::RowVectorXd dT, dt = Eigen::RowVectorXd::Zero(c.nw);
                     c.step(e, L, T, nullptr, J ? &dT : nullptr);
                     for (int k : members) {
                       t += e.phases[static_cast<size_t>(k)].duration;
                       if (J) dt += e.phases[static_cast<size_t>(k)].d_duration;
                     }
                     g[0] = t / T;
                     if (J) J->row(0) = dt / T - t / (T * T) * dT;
                   });
  }

  // Rows c·q⁻ + c0 of phase ends (workspace limits, end bounds), with their Jacobians.
  struct EndStateRow {
    int phase;
    Eigen::VectorXd c;
    double c0;
  };
  const auto end_state_rows = [](std::vector<EndStateRow> rows) {
    return [rows](const Core& c, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
      const auto& st = c.cl->state_layout();
      for (size_t r = 0; r < rows.size(); ++r) {
        const PhaseEvaluation& ph = e.phases[static_cast<size_t>(rows[r].phase)];
        g[static_cast<Eigen::Index>(r)] = rows[r].c.dot(ph.x_minus.segment(st.q_offset, c.n)) + rows[r].c0;
        if (J) J->row(static_cast<Eigen::Index>(r)) = rows[r].c.transpose() * ph.d_minus.middleRows(st.q_offset, c.n);
      }
    };
  };

  if (desc.constraints.workspace && !robot.limits.empty()) {
    // Each limit over the whole of each phase, not only where phases meet: the largest and the
    // smallest c·q the simulation passes through (sim::SimulationOptions::extremum_rows).
    C.extremum_rows = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(robot.limits.size()), C.N);
    for (size_t i = 0; i < robot.limits.size(); ++i)
      C.extremum_rows.row(static_cast<Eigen::Index>(i)).segment(state.q_offset, n) =
          robot.limits[i].coordinate.coefficients.transpose();
    struct ExtremumRow {
      int phase, limit;
      bool maximum;
      double offset;
    };
    std::vector<ExtremumRow> rows;
    std::vector<double> lo, hi, scale;
    for (int k = 0; k < K; ++k) {
      const auto pinned = pinned_coordinates(cl.plant(), C.phases[static_cast<size_t>(k)].hybrid_domain);
      for (size_t i = 0; i < robot.limits.size(); ++i) {
        const auto& limit = robot.limits[i];
        bool free = false;
        for (int j = 0; j < n; ++j)
          if (limit.coordinate.coefficients[j] != 0.0 && !pinned.count(j)) free = true;
        if (!free) continue;
        const double range = std::isfinite(limit.upper - limit.lower) ? std::max(limit.upper - limit.lower, 1e-6) : 1.0;
        const std::string where = "@" + C.phases[static_cast<size_t>(k)].name;
        if (std::isfinite(limit.upper)) {
          rows.push_back({k, static_cast<int>(i), true, limit.coordinate.offset});
          lo.push_back(-opt::infinity);
          hi.push_back(limit.upper);
          scale.push_back(range);
          core->workspace_row_names.push_back(limit.name + ".max" + where);
        }
        if (std::isfinite(limit.lower)) {
          rows.push_back({k, static_cast<int>(i), false, limit.coordinate.offset});
          lo.push_back(limit.lower);
          hi.push_back(opt::infinity);
          scale.push_back(range);
          core->workspace_row_names.push_back(limit.name + ".min" + where);
        }
      }
    }
    add_constraint("workspace", to_vector(lo), to_vector(hi), to_vector(scale), C.all_dependencies(),
                   [rows](const Core&, const Evaluation& e, Eigen::Ref<Eigen::VectorXd> g, Eigen::MatrixXd* J) {
                     for (size_t r = 0; r < rows.size(); ++r) {
                       const ExtremumRow& row = rows[r];
                       const PhaseEvaluation& ph = e.phases[static_cast<size_t>(row.phase)];
                       const auto row_index = static_cast<Eigen::Index>(r);
                       g[row_index] = (row.maximum ? ph.max_value[row.limit] : ph.min_value[row.limit]) + row.offset;
                       if (J) J->row(row_index) = row.maximum ? ph.d_max.row(row.limit) : ph.d_min.row(row.limit);
                     }
                   });
  }

  if (!desc.constraints.end_bounds.empty()) {
    std::vector<EndStateRow> rows;
    std::vector<double> lo, hi, scale;
    for (const EndBound& b : desc.constraints.end_bounds) {
      int phase = -1;
      for (int k = 0; k < K; ++k)
        if (C.phases[static_cast<size_t>(k)].hybrid_domain == b.hybrid_domain && C.phases[static_cast<size_t>(k)].last_of_domain)
          phase = k;
      if (phase < 0) throw ConfigError("optimisation.constraints.end_bounds: domain '" + b.domain + "' is not part of the step");
      rows.push_back({phase, Eigen::VectorXd::Unit(n, b.coordinate_index), 0.0});
      lo.push_back(b.lower);
      hi.push_back(b.upper);
      scale.push_back(sc.coordinate[b.coordinate_index]);
    }
    add_constraint("end_bounds", to_vector(lo), to_vector(hi), to_vector(scale), C.all_dependencies(),
                   end_state_rows(std::move(rows)));
  }

  // ---- cost ----
  {
    const CostKind kind = desc.cost.kind;
    const double kappa = desc.cost.loss_coefficient;
    Eigen::VectorXd inverse_limit2(sc.torque.size());
    for (Eigen::Index a = 0; a < sc.torque.size(); ++a) {
      const auto& limit = robot.actuators[static_cast<size_t>(a)].torque_limit;
      inverse_limit2[a] = limit ? 1.0 / (*limit * *limit) : 1.0;
    }
    const double torque2 = sc.torque.squaredNorm();
    double reference = 1.0;
    switch (kind) {
      case CostKind::energy_per_distance: reference = torque2 * sc.time / sc.length; break;
      case CostKind::torque_squared: reference = static_cast<double>(sc.torque.size()) * sc.time; break;
      case CostKind::cost_of_transport: reference = kappa * torque2 * sc.time / (sc.weight * sc.length); break;
    }
    if (!(reference > 0.0) || !std::isfinite(reference)) reference = 1.0;
    impl_->cost_weight = 1.0 / reference;
    const double weight = sc.weight;
    const bool speed_constrained = desc.constraints.speed;
    problem.add_cost_term(make_cost(
        to_string(kind), impl_->cost_weight, C.all_dependencies(), cc,
        [kind, kappa, weight, inverse_limit2, speed_constrained](const Core& c, const Evaluation& e, Eigen::RowVectorXd* d) {
          const auto& st = c.cl->state_layout();
          double effort = 0.0;
          Eigen::RowVectorXd d_effort = Eigen::RowVectorXd::Zero(c.nw);
          for (const auto& ph : e.phases) {
            if (kind == CostKind::torque_squared) {
              for (Eigen::Index a = 0; a < inverse_limit2.size(); ++a) {
                effort += inverse_limit2[a] * ph.x_minus[st.acc_effort_actuator + a];
                if (d) d_effort += inverse_limit2[a] * ph.d_minus.row(st.acc_effort_actuator + a);
              }
            } else {
              effort += ph.x_minus[st.acc_effort];
              if (d) d_effort += ph.d_minus.row(st.acc_effort);
            }
          }
          if (kind == CostKind::torque_squared) {
            if (d) *d = d_effort;
            return effort;
          }
          // ℓ = v T on the feasible set; with the speed constrained, v T replaces ℓ so that the
          // cost stays finite where an iterate's step length passes through zero.
          double L, T;
          Eigen::RowVectorXd dL, dT;
          c.step(e, L, T, d ? &dL : nullptr, d ? &dT : nullptr);
          if (speed_constrained) {
            L = c.speed * T;
            if (d) dL = c.speed * dT;
          }
          const double factor = kind == CostKind::cost_of_transport ? kappa / weight : 1.0;
          if (d) *d = factor * (d_effort / L - effort / (L * L) * dL);
          return factor * effort / L;
        }));
  }
}

const opt::Problem& GaitNlp::problem() const { return impl_->problem; }
const std::vector<Phase>& GaitNlp::phases() const { return impl_->core->phases; }
const hzd::ClosedLoop& GaitNlp::closed_loop() const { return *impl_->core->cl; }
std::shared_ptr<const hzd::ClosedLoop> GaitNlp::closed_loop_ptr() const { return impl_->core->cl; }
const OptimisationDescription& GaitNlp::description() const { return impl_->core->description; }
double GaitNlp::target_speed() const { return impl_->core->speed; }
const Scales& GaitNlp::scales() const { return impl_->core->scales; }
double GaitNlp::cost_weight() const { return impl_->cost_weight; }
sim::SimulationOptions GaitNlp::simulation_options(bool sensitivities) const {
  return impl_->core->simulation_options(sensitivities);
}

const std::vector<std::string>& GaitNlp::workspace_row_names() const { return impl_->core->workspace_row_names; }

Eigen::VectorXd GaitNlp::encode(const GaitPoint& gait) const {
  const Core& C = *impl_->core;
  if (gait.parameters.size() != C.np || gait.starts.size() != C.phases.size())
    throw ConfigError("GaitNlp::encode: the gait does not fit the closed loop");
  Eigen::VectorXd w(C.nw);
  for (int v = 0; v < C.nw; ++v) {
    const auto& t = C.targets[static_cast<size_t>(v)];
    if (t.parameter >= 0) {
      w[v] = gait.parameters[t.parameter];
    } else {
      const auto& s = gait.starts[static_cast<size_t>(t.phase)];
      if (s.size() != 2 * C.n) throw ConfigError("GaitNlp::encode: a start state is not (q, q̇) of size 2n");
      w[v] = s[t.entry];
    }
  }
  return w;
}

GaitPoint GaitNlp::decode(const Eigen::VectorXd& w) const {
  const Core& C = *impl_->core;
  if (w.size() != C.nw) throw ConfigError("GaitNlp::decode: point of size " + std::to_string(w.size()) + ", expected " + std::to_string(C.nw));
  GaitPoint g;
  C.assemble(w, g.parameters, nullptr);
  for (size_t k = 0; k < C.phases.size(); ++k) g.starts.push_back(C.start(w, static_cast<int>(k)));
  return g;
}

double GaitNlp::cost(const Eigen::VectorXd& w) const {
  opt::Evaluator evaluator(impl_->problem);
  return evaluator.objective(w) / impl_->cost_weight;
}

PhaseOutcome GaitNlp::simulate_phase(const GaitPoint& gait, int k, double sample_dt, double tolerance_factor) const {
  const Core& C = *impl_->core;
  const Phase& ph = C.phases.at(static_cast<size_t>(k));
  sim::SimulationOptions o = C.simulation_options(false);
  o.rel_tol *= tolerance_factor;
  o.abs_tol *= tolerance_factor;
  // BDF's step count grows like tol^(-1/(order + 1)): at order 2 or more, tightening by a factor
  // f takes at most f^(-1/3) times the steps (22x at f = 1e-4). Scaling the limit by 1/f instead
  // (2e8 steps) let a check of a bad iterate chatter for many minutes past --max-time.
  o.max_num_steps = static_cast<long>(o.max_num_steps / std::cbrt(std::min(tolerance_factor, 1.0)));
  o.record_trajectory = sample_dt > 0.0;
  o.sample_dt = sample_dt;
  o.record_events = true;
  o.extremum_rows.resize(0, 0);  // the report reads the limits off its samples
  const auto& z = gait.starts.at(static_cast<size_t>(k));
  const Eigen::VectorXd x0 = C.cl->make_state(ph.domain, z.head(C.n), z.tail(C.n), gait.parameters);
  PhaseOutcome out;
  out.simulation = sim::simulate(*C.cl, ph.domain, 0.0, x0, gait.parameters,
                                 sim::StopCondition::at_event(ph.domain, ph.end_guard, sim::StopCondition::Side::before_reset), o);
  const auto& run = out.simulation;
  out.ok = run.stop_reason == sim::StopReason::reached_stop_event;
  if (!out.ok) {
    out.failure = ph.name + ": " + sim::to_string(run.stop_reason) + (run.message.empty() ? "" : " (" + run.message + ")");
    return out;
  }
  out.duration = run.final_time;
  out.x_minus = run.final_state;
  out.x_plus.resize(C.N);
  C.cl->reset(ph.domain, ph.end_guard, out.x_minus, gait.parameters, out.x_plus);
  return out;
}

}  // namespace gait::gaitopt
