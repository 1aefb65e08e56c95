#include "gait/hzd/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <type_traits>

#include "gait/errors.hpp"

namespace gait::hzd {

int HybridPlant::domain_index(const std::string& name) const {
  const auto& d = domains();
  for (size_t i = 0; i < d.size(); ++i)
    if (d[i].name == name) return static_cast<int>(i);
  return -1;
}

Eigen::MatrixXd HybridPlant::constraint_jacobian(int domain, const Vector<double>& q) const {
  const auto& constraints = domains().at(static_cast<size_t>(domain)).constraints;
  const int n = num_coordinates();
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(constraints.size()), n);
  // A point is usually held in x and in z: one point Jacobian serves both rows.
  int last_point = -1;
  Eigen::Matrix<double, 2, Eigen::Dynamic> point_rows;
  for (size_t i = 0; i < constraints.size(); ++i) {
    const auto& c = constraints[i];
    const auto row = static_cast<Eigen::Index>(i);
    if (c.kind == PlantConstraint::Kind::coordinate) {
      J(row, c.coordinate) = 1.0;
      continue;
    }
    const int point = description().point_index(c.point);
    if (point != last_point) point_rows = point_jacobian(point, q);
    last_point = point;
    J.row(row) = point_rows.row(c.axis);
  }
  return J;
}

void HybridPlant::dynamics_and_rest(int domain, const Vector<double>& q, const Vector<double>& dq,
                                    AffineDynamics<double>& out, AffineDynamics<double>& at_rest) const {
  dynamics(domain, q, dq, out);
  dynamics(domain, q, Vector<double>::Zero(dq.size()), at_rest);
}

void differentiated_dynamics(const HybridPlant& plant, int domain, const Vector<ADPlantScalar>& q,
                             const Vector<ADPlantScalar>& dq, AffineDynamics<ADPlantScalar>& out) {
  const Eigen::Index n = q.size();
  Eigen::Index D = 0;
  for (Eigen::Index k = 0; k < n; ++k) D = std::max({D, q[k].derivatives().size(), dq[k].derivatives().size()});
  // Directions 2j and 2j + 1 of an input (zero beyond its derivative size).
  auto pair = [](const ADPlantScalar& x, Eigen::Index j) {
    ADPairScalar::DerType d = ADPairScalar::DerType::Zero();
    for (Eigen::Index i = 0; i < 2; ++i)
      if (2 * j + i < x.derivatives().size()) d[i] = x.derivatives()[2 * j + i];
    return ADPairScalar(x.value(), d);
  };
  Vector<ADPairScalar> q2(n), dq2(n);
  AffineDynamics<ADPairScalar> pass;
  const Eigen::Index passes = std::max<Eigen::Index>(1, (D + 1) / 2);
  for (Eigen::Index j = 0; j < passes; ++j) {
    for (Eigen::Index k = 0; k < n; ++k) {
      q2[k] = pair(q[k], j);
      dq2[k] = pair(dq[k], j);
    }
    plant.dynamics(domain, q2, dq2, pass);
    auto gather = [&](const auto& from, auto& to) {
      if (j == 0) to.resize(from.rows(), from.cols());
      for (Eigen::Index i = 0; i < from.size(); ++i) {
        if (j == 0) to(i) = ADPlantScalar(from(i).value(), ADPlantScalar::DerType::Zero(D));
        for (Eigen::Index c = 0; c < 2 && 2 * j + c < D; ++c) to(i).derivatives()[2 * j + c] = from(i).derivatives()[c];
      }
    };
    gather(pass.ddq_drift, out.ddq_drift);
    gather(pass.ddq_input, out.ddq_input);
    gather(pass.lambda_drift, out.lambda_drift);
    gather(pass.lambda_input, out.lambda_input);
  }
}

std::optional<int> StateLayout::find(const std::string& name) const {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  return std::nullopt;
}

int StateLayout::index(const std::string& name) const {
  if (const auto i = find(name)) return *i;
  throw ConfigError("unknown state entry '" + name +
                    "' (names look like q.<coordinate>, dq.<coordinate>, memory.step_length, acc.effort)");
}

namespace {

double value_of(double x) { return x; }
double value_of(const ADScalar& x) { return x.value(); }
double value_of(const ADLoopScalar& x) { return x.value(); }

template <class S>
S smooth_excess_squared(const S& excess) {
  // max(0, e)²: C¹, so that CVODES integrates the penalty without restarts.
  if (value_of(excess) <= 0.0) return S(0.0 * excess);
  return S(excess * excess);
}

template <class S>
S affine(const robot::LinearCombination& c, const Vector<S>& q) {
  S sum(c.offset);
  for (Eigen::Index k = 0; k < c.coefficients.size(); ++k)
    if (c.coefficients[k] != 0.0) {
      const S t = c.coefficients[k] * q[k];
      sum = S(sum + t);
    }
  return sum;
}

template <class S>
S linear(const robot::LinearCombination& c, const Vector<S>& dq) {
  S sum(0.0);
  for (Eigen::Index k = 0; k < c.coefficients.size(); ++k)
    if (c.coefficients[k] != 0.0) {
      const S t = c.coefficients[k] * dq[k];
      sum = S(sum + t);
    }
  return sum;
}

template <class S>
Vector<S> to_scalar(const Eigen::VectorXd& v, int num_directions) {
  Vector<S> out(v.size());
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if constexpr (std::is_same_v<S, double>)
      out[i] = v[i];
    else
      out[i] = ad_constant(v[i], num_directions);
  }
  return out;
}

enum class GuardKind { subphase_switch, plant, fall_lower, fall_upper, phase_reversal };

struct GuardData {
  std::string name;
  GuardKind kind = GuardKind::plant;
  int plant_guard = -1;
  int fall_limit = -1;
  int direction = sim::GuardDirection::falling;
  sim::Transition transition;
  bool re_origin = false;
  bool needs_dynamics = false;
};

struct HybridDomainData {
  const DomainControllerDescription* controller = nullptr;
  VirtualConstraintStructure structure;
  int alpha_offset = -1;
  int theta_offset = -1;
  int switch_offset = -1;
  int first_domain = -1;
  int lambda_normal = -1;
  int lambda_tangential = -1;
  int clearance_point = -1;
  std::vector<int> output_input_positions;  ///< positions in u_domain
  std::vector<int> vc_positions;            ///< positions in u_domain
  std::vector<int> input_actuators;         ///< actuator of each u_domain entry
  std::vector<std::pair<int, int>> output_offsets;  ///< (beta index, output row)
  std::vector<int> switch_offsets;                  ///< beta indices
};

struct DomainData {
  std::string name;
  int hybrid = -1;
  int subphase = 0;
  int vc_offset = -1;  ///< parameter offset of this subphase's vc block, or −1
  std::vector<std::pair<int, int>> vc_stiffness_offsets;  ///< (beta index, vc number)
  std::vector<std::pair<int, int>> vc_rest_offsets;
  std::vector<int> active_parameters;
  std::vector<GuardData> guards;
  std::vector<std::string> output_names;
};

}  // namespace

template <class S>
struct CoreResult {
  Vector<S> u_domain;
  Vector<S> ddq;
  Vector<S> lambda;
  VirtualConstraintEvaluation<S> constraints;
  Vector<S> accumulator_rates;
};

struct ClosedLoop::Impl {
  std::shared_ptr<const HybridPlant> plant;
  ControllerDescription description;
  std::shared_ptr<const Controller> controller;
  ClosedLoopOptions options;
  bool correction = true;
  ParameterLayout layout;
  StateLayout state;
  std::vector<HybridDomainData> hybrid;
  std::vector<DomainData> domains;
  int beta_offset = -1;
  std::vector<double> torque_limits;  ///< per actuator, < 0 when unlimited
  int re_origin_point = -1;

  int n() const { return state.num_coordinates; }

  // ---- construction ----

  void build() {
    const auto& robot = plant->description();
    const auto& plant_domains = plant->domains();
    const int n = robot.num_coordinates();
    correction = options.correction_polynomials.value_or(description.correction_polynomials);

    for (const auto& a : robot.actuators) torque_limits.push_back(a.torque_limit ? *a.torque_limit : -1.0);
    re_origin_point = robot.point_index(description.re_origin_point);
    if (re_origin_point < 0) throw ConfigError("re-origin point '" + description.re_origin_point + "' is not a robot point");
    if (description.horizontal_index < 0 || description.horizontal_index >= n)
      throw ConfigError("re-origin coordinate '" + description.horizontal_coordinate + "' is not a coordinate");

    hybrid.resize(plant_domains.size());
    int max_outputs = 0;
    for (size_t h = 0; h < plant_domains.size(); ++h) {
      const auto& pd = plant_domains[h];
      const DomainControllerDescription* dc = description.find_domain(pd.name);
      if (!dc) throw ConfigError("hybrid-model domain '" + pd.name + "' has no controller");
      auto& hd = hybrid[h];
      hd.controller = dc;
      const int p = dc->num_outputs();
      max_outputs = std::max(max_outputs, p);
      hd.structure.output_matrix.resize(p, n);
      hd.structure.output_offset.resize(p);
      for (int i = 0; i < p; ++i) {
        if (dc->outputs[i].combination.coefficients.size() != n)
          throw ConfigError("output '" + dc->outputs[i].name + "' has the wrong number of coefficients");
        hd.structure.output_matrix.row(i) = dc->outputs[i].combination.coefficients.transpose();
        hd.structure.output_offset[i] = dc->outputs[i].combination.offset;
      }
      hd.structure.phase_gradient = dc->phase.coefficients;
      hd.structure.phase_offset = dc->phase.offset;
      hd.structure.degree = dc->degree;
      hd.input_actuators = pd.inputs;
      const int m = static_cast<int>(pd.inputs.size());
      for (int idx : dc->output_input_indices) {
        if (idx < 0 || idx >= m) throw ConfigError("domain '" + pd.name + "': output input index out of range");
        hd.output_input_positions.push_back(idx);
      }
      for (const auto& v : dc->virtual_compliance) {
        if (v.input_index < 0 || v.input_index >= m) throw ConfigError("domain '" + pd.name + "': vc input out of range");
        hd.vc_positions.push_back(v.input_index);
      }
      if (static_cast<int>(hd.output_input_positions.size() + hd.vc_positions.size()) != m)
        throw ConfigError("domain '" + pd.name + "': outputs and virtual compliances must drive every input exactly once");
      for (size_t c = 0; c < pd.constraints.size(); ++c) {
        const auto& pc = pd.constraints[c];
        if (pc.kind != PlantConstraint::Kind::point) continue;
        if (pc.axis == 1 && hd.lambda_normal < 0) {
          hd.lambda_normal = static_cast<int>(c);
          for (size_t c2 = 0; c2 < pd.constraints.size(); ++c2)
            if (pd.constraints[c2].kind == PlantConstraint::Kind::point && pd.constraints[c2].point == pc.point &&
                pd.constraints[c2].axis == 0)
              hd.lambda_tangential = static_cast<int>(c2);
        }
      }
      if (dc->clearance) hd.clearance_point = robot.point_index(dc->clearance->point);
    }

    // Parameter layout: alpha, theta, switch, vc per hybrid domain; then beta.
    for (size_t h = 0; h < hybrid.size(); ++h) {
      auto& hd = hybrid[h];
      const auto& dc = *hd.controller;
      std::vector<std::string> names;
      for (int k = 0; k <= dc.degree; ++k)
        for (const auto& o : dc.outputs) names.push_back("alpha." + dc.domain + "." + o.name + "." + std::to_string(k));
      hd.alpha_offset = layout.add_block("alpha." + dc.domain, names);
      hd.theta_offset = layout.add_block("theta." + dc.domain, {"theta." + dc.domain + ".plus", "theta." + dc.domain + ".minus"});
      if (dc.num_subphases() > 1) {
        std::vector<std::string> sw;
        for (int j = 1; j < dc.num_subphases(); ++j) sw.push_back("switch." + dc.domain + "." + dc.subphases[j]);
        hd.switch_offset = layout.add_block("switch." + dc.domain, sw);
      }
      hd.first_domain = static_cast<int>(domains.size());
      for (int j = 0; j < dc.num_subphases(); ++j) {
        DomainData d;
        d.name = dc.subphase_domain_name(j);
        d.hybrid = static_cast<int>(h);
        d.subphase = j;
        if (!dc.virtual_compliance.empty()) {
          std::vector<std::string> vc;
          for (const auto& v : dc.virtual_compliance) {
            vc.push_back("vc." + d.name + "." + v.input + ".stiffness");
            vc.push_back("vc." + d.name + "." + v.input + ".rest");
          }
          d.vc_offset = layout.add_block("vc." + d.name, vc);
        }
        domains.push_back(std::move(d));
      }
    }
    {
      std::vector<std::string> beta;
      for (const auto& e : description.event_parameters) beta.push_back("beta." + e.name);
      beta_offset = layout.add_block("beta", beta);
    }
    for (size_t b = 0; b < description.event_parameters.size(); ++b) {
      const auto& e = description.event_parameters[b];
      const int beta = beta_offset + static_cast<int>(b);
      using K = EventParameterDescription::Kind;
      if (e.kind == K::output_offset || e.kind == K::switch_offset) {
        const int h = plant->domain_index(e.domain);
        if (h < 0) throw ConfigError("event parameter '" + e.name + "': unknown domain '" + e.domain + "'");
        auto& hd = hybrid[static_cast<size_t>(h)];
        if (e.kind == K::switch_offset) {
          hd.switch_offsets.push_back(beta);
        } else {
          int row = -1;
          for (int i = 0; i < hd.controller->num_outputs(); ++i)
            if (hd.controller->outputs[i].name == e.target) row = i;
          if (row < 0) throw ConfigError("event parameter '" + e.name + "': unknown output '" + e.target + "'");
          hd.output_offsets.emplace_back(beta, row);
        }
      } else {
        int d = -1;
        for (size_t k = 0; k < domains.size(); ++k)
          if (domains[k].name == e.domain) d = static_cast<int>(k);
        if (d < 0) throw ConfigError("event parameter '" + e.name + "': unknown subphase domain '" + e.domain + "'");
        const auto& vcs = hybrid[static_cast<size_t>(domains[d].hybrid)].controller->virtual_compliance;
        int v = -1;
        for (size_t k = 0; k < vcs.size(); ++k)
          if (vcs[k].input == e.target) v = static_cast<int>(k);
        if (v < 0) throw ConfigError("event parameter '" + e.name + "': unknown vc input '" + e.target + "'");
        (e.kind == K::vc_stiffness ? domains[d].vc_stiffness_offsets : domains[d].vc_rest_offsets).emplace_back(beta, v);
      }
    }

    // State layout.
    state.num_coordinates = n;
    state.q_offset = 0;
    state.dq_offset = n;
    state.memory_offset = 2 * n;
    state.max_outputs = max_outputs;
    for (const auto& c : robot.coordinates) state.names.push_back("q." + c.name);
    for (const auto& c : robot.coordinates) state.names.push_back("dq." + c.name);
    state.memory_error = static_cast<int>(state.names.size());
    for (int i = 0; i < max_outputs; ++i) state.names.push_back("memory.error." + std::to_string(i));
    state.memory_error_slope = static_cast<int>(state.names.size());
    for (int i = 0; i < max_outputs; ++i) state.names.push_back("memory.error_slope." + std::to_string(i));
    state.memory_s_entry = static_cast<int>(state.names.size());
    state.names.push_back("memory.s_entry");
    state.memory_step_length = static_cast<int>(state.names.size());
    state.names.push_back("memory.step_length");
    state.num_memory = static_cast<int>(state.names.size()) - state.memory_offset;
    state.accumulator_offset = static_cast<int>(state.names.size());
    state.acc_effort = static_cast<int>(state.names.size());
    state.names.push_back("acc.effort");
    state.acc_effort_actuator = static_cast<int>(state.names.size());
    for (const auto& a : robot.actuators) state.names.push_back("acc.effort." + a.name);
    state.acc_torque_limit = static_cast<int>(state.names.size());
    state.names.push_back("acc.torque_limit");
    state.acc_normal_force = static_cast<int>(state.names.size());
    state.names.push_back("acc.normal_force");
    state.acc_friction = static_cast<int>(state.names.size());
    state.names.push_back("acc.friction");
    state.acc_clearance = static_cast<int>(state.names.size());
    state.names.push_back("acc.clearance");
    state.acc_phase_rate = static_cast<int>(state.names.size());
    state.names.push_back("acc.phase_rate");
    state.acc_time_domain = static_cast<int>(state.names.size());
    for (const auto& pd : plant_domains) state.names.push_back("acc.time." + pd.name);
    state.num_accumulators = static_cast<int>(state.names.size()) - state.accumulator_offset;
    state.size = static_cast<int>(state.names.size());

    // Guards, transitions and output channels of each closed-loop domain.
    for (size_t d = 0; d < domains.size(); ++d) {
      auto& dd = domains[d];
      const auto& hd = hybrid[static_cast<size_t>(dd.hybrid)];
      const auto& dc = *hd.controller;
      const auto& pd = plant_domains[static_cast<size_t>(dd.hybrid)];
      if (dd.subphase + 1 < dc.num_subphases()) {
        GuardData g;
        g.name = "switch_to_" + dc.subphases[static_cast<size_t>(dd.subphase + 1)];
        g.kind = GuardKind::subphase_switch;
        g.direction = sim::GuardDirection::rising;
        g.transition = sim::Transition::to(static_cast<int>(d) + 1);
        dd.guards.push_back(g);
      }
      for (size_t k = 0; k < pd.guards.size(); ++k) {
        const auto& pg = pd.guards[k];
        GuardData g;
        g.name = pg.name;
        g.kind = GuardKind::plant;
        g.plant_guard = static_cast<int>(k);
        g.direction = pg.direction;
        if (pg.next_domain < 0 || pg.next_domain >= static_cast<int>(hybrid.size()))
          throw ConfigError("guard '" + pg.name + "' leads to an unknown domain");
        g.transition = sim::Transition::to(hybrid[static_cast<size_t>(pg.next_domain)].first_domain);
        g.re_origin = pg.name == description.re_origin_guard;
        g.needs_dynamics = pg.kind == PlantGuard::Kind::constraint_force;
        dd.guards.push_back(g);
      }
      for (size_t f = 0; f < description.fall_limits.size(); ++f) {
        const auto& fl = description.fall_limits[f];
        if (!fl.domains.empty() && std::find(fl.domains.begin(), fl.domains.end(), pd.name) == fl.domains.end()) continue;
        auto describe = [](double v) {
          std::ostringstream s;
          s << v;
          return s.str();
        };
        if (fl.lower) {
          GuardData g;
          g.name = "fall_" + fl.name + "_low";
          g.kind = GuardKind::fall_lower;
          g.fall_limit = static_cast<int>(f);
          g.direction = sim::GuardDirection::falling;
          g.transition = sim::Transition::terminal("fall: " + fl.name + " below " + describe(*fl.lower));
          dd.guards.push_back(g);
        }
        if (fl.upper) {
          GuardData g;
          g.name = "fall_" + fl.name + "_high";
          g.kind = GuardKind::fall_upper;
          g.fall_limit = static_cast<int>(f);
          g.direction = sim::GuardDirection::rising;
          g.transition = sim::Transition::terminal("fall: " + fl.name + " above " + describe(*fl.upper));
          dd.guards.push_back(g);
        }
      }
      {
        GuardData g;
        g.name = "phase_reversal";
        g.kind = GuardKind::phase_reversal;
        g.direction = sim::GuardDirection::falling;
        std::ostringstream why;
        why << "fall: phase " << dc.phase_name << " of " << dc.domain << " went backwards (s < -" << dc.phase_margin << ")";
        g.transition = sim::Transition::terminal(why.str());
        dd.guards.push_back(g);
      }

      // Active parameters of the flow.
      std::set<int> active;
      const int p_h = dc.num_outputs();
      for (int i = 0; i < p_h * (dc.degree + 1); ++i) active.insert(hd.alpha_offset + i);
      active.insert(hd.theta_offset);
      active.insert(hd.theta_offset + 1);
      if (dd.vc_offset >= 0)
        for (int i = 0; i < 2 * static_cast<int>(dc.virtual_compliance.size()); ++i) active.insert(dd.vc_offset + i);
      for (const auto& [beta, row] : hd.output_offsets) active.insert(beta);
      for (const auto& [beta, v] : dd.vc_stiffness_offsets) active.insert(beta);
      for (const auto& [beta, v] : dd.vc_rest_offsets) active.insert(beta);
      dd.active_parameters.assign(active.begin(), active.end());

      for (const auto& a : robot.actuators) dd.output_names.push_back("u." + a.name);
      for (const auto& c : pd.constraints) {
        if (c.kind == PlantConstraint::Kind::point)
          dd.output_names.push_back("lambda." + c.point + (c.axis == 0 ? ".x" : ".z"));
        else
          dd.output_names.push_back("lambda." + robot.coordinates[static_cast<size_t>(c.coordinate)].name);
      }
      for (const auto& o : dc.outputs) dd.output_names.push_back("y." + o.name);
      for (const auto& o : dc.outputs) dd.output_names.push_back("ydot." + o.name);
      dd.output_names.push_back("theta");
      dd.output_names.push_back("s");
      dd.output_names.push_back("s_dot");
      for (const auto& pt : description.stick_figure_points) {
        if (robot.point_index(pt) < 0) throw ConfigError("stick-figure point '" + pt + "' is not a robot point");
        dd.output_names.push_back("point." + pt + ".x");
        dd.output_names.push_back("point." + pt + ".z");
      }
    }
  }

  // ---- parameters ----

  template <class S>
  VirtualConstraintParameters<S> constraint_parameters(int h, const Vector<S>& p) const {
    const auto& hd = hybrid[static_cast<size_t>(h)];
    const int rows = hd.structure.num_outputs();
    const int cols = hd.structure.degree + 1;
    VirtualConstraintParameters<S> out;
    out.alpha.resize(rows, cols);
    for (int k = 0; k < cols; ++k)
      for (int i = 0; i < rows; ++i) out.alpha(i, k) = p[hd.alpha_offset + i + rows * k];
    for (const auto& [beta, row] : hd.output_offsets)
      for (int k = 2; k < cols; ++k) out.alpha(row, k) = S(out.alpha(row, k) + p[beta]);
    out.theta_plus = p[hd.theta_offset];
    out.theta_minus = p[hd.theta_offset + 1];
    return out;
  }

  template <class S>
  S switch_theta(const DomainData& dd, const Vector<S>& p) const {
    const auto& hd = hybrid[static_cast<size_t>(dd.hybrid)];
    S theta = p[hd.switch_offset + dd.subphase];
    for (int beta : hd.switch_offsets) theta = S(theta + p[beta]);
    return theta;
  }

  template <class S>
  CorrectionMemory<S> correction_state(int h, const Vector<S>& memory) const {
    CorrectionMemory<S> c;
    c.active = correction;
    c.width = description.correction_width;
    c.degree = description.correction_degree;
    if (!c.active) return c;
    const int p = hybrid[static_cast<size_t>(h)].structure.num_outputs();
    const int e0 = state.memory_error - state.memory_offset;
    const int e1 = state.memory_error_slope - state.memory_offset;
    c.error = memory.segment(e0, p);
    c.error_slope = memory.segment(e1, p);
    c.s_entry = memory[state.memory_s_entry - state.memory_offset];
    return c;
  }

  // ---- the closed-loop core: inputs, accelerations, forces, integrands ----

  template <class S>
  void core(int d, const Vector<S>& q, const Vector<S>& dq, const Vector<S>& memory, const Vector<S>& p,
            const AffineDynamics<S>& dyn, bool with_accumulators, CoreResult<S>& r) const {
    const auto& dd = domains[static_cast<size_t>(d)];
    const auto& hd = hybrid[static_cast<size_t>(dd.hybrid)];
    const auto& dc = *hd.controller;
    const int n = this->n();
    const int m = static_cast<int>(hd.input_actuators.size());
    const int np = static_cast<int>(hd.output_input_positions.size());

    const VirtualConstraintParameters<S> vcp = constraint_parameters(dd.hybrid, p);
    evaluate_virtual_constraints(hd.structure, vcp, correction_state(dd.hybrid, memory), q, dq, r.constraints);
    const auto& vc = r.constraints;

    r.u_domain.resize(m);
    for (size_t v = 0; v < dc.virtual_compliance.size(); ++v) {
      const auto& desc = dc.virtual_compliance[v];
      S stiffness = p[dd.vc_offset + 2 * static_cast<int>(v)];
      S rest = p[dd.vc_offset + 2 * static_cast<int>(v) + 1];
      for (const auto& [beta, k] : dd.vc_stiffness_offsets)
        if (k == static_cast<int>(v)) stiffness = S(stiffness + p[beta]);
      for (const auto& [beta, k] : dd.vc_rest_offsets)
        if (k == static_cast<int>(v)) rest = S(rest + p[beta]);
      const S deflection = S(affine(desc.coordinate, q) - rest);
      S u = S(-(stiffness * deflection));
      if (desc.damping != 0.0) {
        const S damping = S(desc.damping * linear(desc.coordinate, dq));
        u = S(u - damping);
      }
      r.u_domain[hd.vc_positions[v]] = u;
    }

    // Drift with the virtual-compliance inputs applied: a + A_vc u_vc.
    Vector<S> ddq0 = dyn.ddq_drift;
    for (int pos : hd.vc_positions)
      for (int k = 0; k < n; ++k) {
        const S t = S(dyn.ddq_input(k, pos) * r.u_domain[pos]);
        ddq0[k] = S(ddq0[k] + t);
      }
    OutputDynamics<S> od;
    od.y = vc.y;
    od.y_dot = vc.y_dot;
    od.drift.resize(np);
    od.decoupling.resize(np, np);
    for (int i = 0; i < np; ++i) {
      S drift = vc.velocity_term[i];
      for (int k = 0; k < n; ++k) {
        const S t = S(vc.jacobian(i, k) * ddq0[k]);
        drift = S(drift + t);
      }
      od.drift[i] = drift;
      for (int j = 0; j < np; ++j) {
        const int pos = hd.output_input_positions[static_cast<size_t>(j)];
        S sum(0.0);
        for (int k = 0; k < n; ++k) {
          const S t = S(vc.jacobian(i, k) * dyn.ddq_input(k, pos));
          sum = S(sum + t);
        }
        od.decoupling(i, j) = sum;
      }
    }
    Vector<S> u_out;
    controller->output_inputs(od, u_out);
    for (int j = 0; j < np; ++j) r.u_domain[hd.output_input_positions[static_cast<size_t>(j)]] = u_out[j];

    r.ddq = dyn.ddq_drift;
    for (int pos = 0; pos < m; ++pos)
      for (int k = 0; k < n; ++k) {
        const S t = S(dyn.ddq_input(k, pos) * r.u_domain[pos]);
        r.ddq[k] = S(r.ddq[k] + t);
      }
    const int c = static_cast<int>(dyn.lambda_drift.size());
    r.lambda = dyn.lambda_drift;
    for (int pos = 0; pos < m; ++pos)
      for (int k = 0; k < c; ++k) {
        const S t = S(dyn.lambda_input(k, pos) * r.u_domain[pos]);
        r.lambda[k] = S(r.lambda[k] + t);
      }

    if (!with_accumulators) return;
    const int na = state.num_accumulators;
    const int a0 = state.accumulator_offset;
    r.accumulator_rates.resize(na);
    for (int i = 0; i < na; ++i) r.accumulator_rates[i] = S(0.0 * q[0]);
    S effort(0.0 * q[0]), limit_excess(0.0 * q[0]);
    for (int pos = 0; pos < m; ++pos) {
      const int a = hd.input_actuators[static_cast<size_t>(pos)];
      const S u2 = S(r.u_domain[pos] * r.u_domain[pos]);
      r.accumulator_rates[state.acc_effort_actuator - a0 + a] = u2;
      effort = S(effort + u2);
      const double limit = torque_limits[static_cast<size_t>(a)];
      if (limit >= 0.0) {
        const S over = S(r.u_domain[pos] - limit);
        const S under = S(-r.u_domain[pos] - limit);
        limit_excess = S(limit_excess + smooth_excess_squared(over));
        limit_excess = S(limit_excess + smooth_excess_squared(under));
      }
    }
    r.accumulator_rates[state.acc_effort - a0] = effort;
    r.accumulator_rates[state.acc_torque_limit - a0] = limit_excess;
    if (hd.lambda_normal >= 0) {
      const S normal = r.lambda[hd.lambda_normal];
      const S deficit = S(description.path.min_normal_force - normal);
      r.accumulator_rates[state.acc_normal_force - a0] = smooth_excess_squared(deficit);
      if (hd.lambda_tangential >= 0) {
        const S tangential = r.lambda[hd.lambda_tangential];
        const S cone = S(description.path.friction_coefficient * normal);
        const S a = S(tangential - cone);
        const S b = S(-tangential - cone);
        r.accumulator_rates[state.acc_friction - a0] = S(smooth_excess_squared(a) + smooth_excess_squared(b));
      }
    }
    if (hd.clearance_point >= 0) {
      const double sv = value_of(vc.s);
      if (sv > 0.0 && sv < 1.0) {
        const S one_minus = S(1.0 - vc.s);
        const S bump = S(vc.s * one_minus);
        const S target = S(16.0 * dc.clearance->height * S(bump * bump));
        const auto position = plant->point_position(hd.clearance_point, q);
        const S gap = S(target - position[1]);
        r.accumulator_rates[state.acc_clearance - a0] = smooth_excess_squared(gap);
      }
    }
    {
      const S slow = S(description.path.min_phase_rate - vc.s_dot);
      r.accumulator_rates[state.acc_phase_rate - a0] = smooth_excess_squared(slow);
    }
    r.accumulator_rates[state.acc_time_domain - a0 + dd.hybrid] = S(1.0 + 0.0 * q[0]);
  }

  // ---- guards ----

  template <class S>
  S guard_value(int d, int guard, const Vector<S>& x, const Vector<S>& p, const CoreResult<S>* with_core) const {
    const auto& dd = domains[static_cast<size_t>(d)];
    const auto& hd = hybrid[static_cast<size_t>(dd.hybrid)];
    const auto& g = dd.guards[static_cast<size_t>(guard)];
    const int n = this->n();
    const Vector<S> q = x.head(n);
    switch (g.kind) {
      case GuardKind::subphase_switch: {
        const auto vcp = constraint_parameters(dd.hybrid, p);
        const S theta = S(detail::dot(hd.structure.phase_gradient, q) + hd.structure.phase_offset);
        const S span = S(vcp.theta_minus - vcp.theta_plus);
        return S(S(theta - switch_theta(dd, p)) / span);
      }
      case GuardKind::plant: {
        const auto& pg = plant->domains()[static_cast<size_t>(dd.hybrid)].guards[static_cast<size_t>(g.plant_guard)];
        switch (pg.kind) {
          case PlantGuard::Kind::point_position: {
            const int point = plant->description().point_index(pg.point);
            const auto position = plant->point_position(point, q);
            return S(position[pg.axis] - pg.threshold);
          }
          case PlantGuard::Kind::coordinate_value:
            return S(q[pg.coordinate] - pg.threshold);
          case PlantGuard::Kind::constraint_force: {
            if (with_core) return S(with_core->lambda[pg.lambda_index] - pg.threshold);
            CoreResult<S> r;
            evaluate_core(d, x, p, false, r);
            return S(r.lambda[pg.lambda_index] - pg.threshold);
          }
        }
        break;
      }
      case GuardKind::fall_lower:
      case GuardKind::fall_upper: {
        const auto& fl = description.fall_limits[static_cast<size_t>(g.fall_limit)];
        S value;
        if (fl.combination) {
          value = affine(*fl.combination, q);
        } else {
          const auto position = plant->point_position(plant->description().point_index(fl.point), q);
          value = position[1];
        }
        const double bound = g.kind == GuardKind::fall_lower ? *fl.lower : *fl.upper;
        return S(value - bound);
      }
      case GuardKind::phase_reversal: {
        const auto vcp = constraint_parameters(dd.hybrid, p);
        const S theta = S(detail::dot(hd.structure.phase_gradient, q) + hd.structure.phase_offset);
        const S span = S(vcp.theta_minus - vcp.theta_plus);
        const S s = S(S(theta - vcp.theta_plus) / span);
        return S(s + hd.controller->phase_margin);
      }
    }
    return S(0.0);
  }

  /// Core at (x, p) in one scalar type throughout (double, or ADScalar with uniform directions).
  template <class S>
  void evaluate_core(int d, const Vector<S>& x, const Vector<S>& p, bool with_accumulators, CoreResult<S>& r) const {
    const int n = this->n();
    const Vector<S> q = x.head(n);
    const Vector<S> dq = x.segment(n, n);
    const Vector<S> memory = x.segment(state.memory_offset, state.num_memory);
    AffineDynamics<S> dyn;
    plant->dynamics(domains[static_cast<size_t>(d)].hybrid, q, dq, dyn);
    core(d, q, dq, memory, p, dyn, with_accumulators, r);
  }

  // ---- resets ----

  template <class S>
  void reset_map(int d, int guard, const Vector<S>& x, const Vector<S>& p, Vector<S>& x_plus) const {
    const auto& dd = domains[static_cast<size_t>(d)];
    const auto& g = dd.guards[static_cast<size_t>(guard)];
    x_plus = x;
    if (g.kind == GuardKind::subphase_switch) return;
    if (g.kind != GuardKind::plant)
      throw std::logic_error("ClosedLoop::reset called for the terminal guard '" + g.name + "'");
    const int n = this->n();
    const Vector<S> q = x.head(n);
    const Vector<S> dq = x.segment(n, n);
    Vector<S> q_plus, dq_plus;
    plant->reset(dd.hybrid, g.plant_guard, q, dq, q_plus, dq_plus);
    if (g.re_origin) {
      const auto position = plant->point_position(re_origin_point, q_plus);
      const S shift = position[0];
      q_plus[description.horizontal_index] = S(q_plus[description.horizontal_index] - shift);
      x_plus[state.memory_step_length] = shift;
      if (options.reset_accumulators_at_re_origin)
        for (int i = 0; i < state.num_accumulators; ++i)
          x_plus[state.accumulator_offset + i] = S(0.0 * x[state.accumulator_offset + i]);
    }
    x_plus.head(n) = q_plus;
    x_plus.segment(n, n) = dq_plus;
    const int next = g.transition.next_domain;
    write_memory(next, q_plus, dq_plus, p, x_plus);
  }

  template <class S>
  void write_memory(int d, const Vector<S>& q, const Vector<S>& dq, const Vector<S>& p, Vector<S>& x) const {
    const int h = domains[static_cast<size_t>(d)].hybrid;
    const int pmax = state.max_outputs;
    const S zero = S(0.0 * q[0]);
    for (int i = 0; i < pmax; ++i) {
      x[state.memory_error + i] = zero;
      x[state.memory_error_slope + i] = zero;
    }
    x[state.memory_s_entry] = zero;
    if (!correction) return;
    const auto& hd = hybrid[static_cast<size_t>(h)];
    Vector<S> error, slope;
    S s_entry;
    correction_memory(hd.structure, constraint_parameters(h, p), q, dq, options.min_phase_rate_for_correction, error,
                      slope, s_entry);
    for (Eigen::Index i = 0; i < error.size(); ++i) {
      x[state.memory_error + i] = error[i];
      x[state.memory_error_slope + i] = slope[i];
    }
    x[state.memory_s_entry] = s_entry;
  }

  // ---- checks ----

  void check_domain(int d) const {
    if (d < 0 || d >= static_cast<int>(domains.size()))
      throw ConfigError("closed-loop domain index " + std::to_string(d) + " out of range (0.." +
                        std::to_string(domains.size() - 1) + ")");
  }
  void check_guard(int d, int g) const {
    check_domain(d);
    if (g < 0 || g >= static_cast<int>(domains[static_cast<size_t>(d)].guards.size()))
      throw ConfigError("guard index " + std::to_string(g) + " out of range in domain " + domains[static_cast<size_t>(d)].name);
  }
  void check_sizes(const Eigen::VectorXd& x, const Eigen::VectorXd& p) const {
    if (x.size() != state.size)
      throw ConfigError("closed-loop state has " + std::to_string(x.size()) + " entries, expected " + std::to_string(state.size));
    if (p.size() != layout.size())
      throw ConfigError("parameter vector has " + std::to_string(p.size()) + " entries, expected " +
                        std::to_string(layout.size()));
  }
};

// ---------------------------------------------------------------------------------------------

ClosedLoop::ClosedLoop(std::shared_ptr<const HybridPlant> plant, ControllerDescription description,
                       ClosedLoopOptions options)
    : ClosedLoop(plant, description,
                 std::shared_ptr<const Controller>(
                     make_controller(description.kind, {description.epsilon, description.kp, description.kd})),
                 options) {}

ClosedLoop::ClosedLoop(std::shared_ptr<const HybridPlant> plant, ControllerDescription description,
                       std::shared_ptr<const Controller> controller, ClosedLoopOptions options)
    : impl_(std::make_unique<Impl>()) {
  if (!plant) throw ConfigError("ClosedLoop: no plant");
  if (!controller) throw ConfigError("ClosedLoop: no controller");
  impl_->plant = std::move(plant);
  impl_->description = std::move(description);
  impl_->controller = std::move(controller);
  impl_->options = options;
  impl_->build();
}

ClosedLoop::~ClosedLoop() = default;

int ClosedLoop::state_dim() const { return impl_->state.size; }
int ClosedLoop::param_dim() const { return impl_->layout.size(); }
int ClosedLoop::num_domains() const { return static_cast<int>(impl_->domains.size()); }
std::string ClosedLoop::domain_name(int domain) const {
  impl_->check_domain(domain);
  return impl_->domains[static_cast<size_t>(domain)].name;
}

void ClosedLoop::flow(int domain, double, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                      Eigen::VectorXd& xdot) const {
  const Impl& I = *impl_;
  const int n = I.n();
  CoreResult<double> r;
  I.evaluate_core(domain, Vector<double>(x), Vector<double>(p), true, r);
  xdot.resize(I.state.size);
  xdot.setZero();
  xdot.head(n) = x.segment(n, n);
  xdot.segment(n, n) = r.ddq;
  xdot.segment(I.state.accumulator_offset, I.state.num_accumulators) = r.accumulator_rates;
}

void ClosedLoop::flow_jacobians(int domain, double, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                Eigen::MatrixXd& dfdx, Eigen::MatrixXd& dfdp) const {
  const Impl& I = *impl_;
  I.check_domain(domain);
  const auto& dd = I.domains[static_cast<size_t>(domain)];
  const int n = I.n();
  const int N = 2 * n;
  const int M = I.state.num_memory;
  const int P = static_cast<int>(dd.active_parameters.size());
  const int D = N + M + P;

  // Layer 1: the robot's constrained dynamics, differentiated in (q, q̇) only (stack-allocated
  // derivatives when 2n is small enough), widened to the D directions of layer 2.
  // Layer 2: the controller, differentiated in (q, q̇), the memory and the active parameters
  // (stack-allocated derivatives when D is small enough).
  auto layers = [&](auto loop_tag) {
    using L = decltype(loop_tag);
    AffineDynamics<L> dyn;
    auto widen = [&](const auto& dyn1) {
      auto widen_scalar = [&](const auto& x) {
        typename L::DerType d = L::DerType::Zero(D);
        if (x.derivatives().size() > 0) d.head(x.derivatives().size()) = x.derivatives();
        return L(x.value(), d);
      };
      auto widen_vector = [&](const auto& v) {
        Vector<L> out(v.size());
        for (Eigen::Index i = 0; i < v.size(); ++i) out[i] = widen_scalar(v[i]);
        return out;
      };
      auto widen_matrix = [&](const auto& m) {
        Matrix<L> out(m.rows(), m.cols());
        for (Eigen::Index i = 0; i < m.size(); ++i) out(i) = widen_scalar(m(i));
        return out;
      };
      dyn.ddq_drift = widen_vector(dyn1.ddq_drift);
      dyn.ddq_input = widen_matrix(dyn1.ddq_input);
      dyn.lambda_drift = widen_vector(dyn1.lambda_drift);
      dyn.lambda_input = widen_matrix(dyn1.lambda_input);
    };
    auto layer1 = [&](auto scalar_tag) {
      using A = decltype(scalar_tag);
      Vector<A> q1(n), dq1(n);
      for (int k = 0; k < n; ++k) {
        q1[k] = A(x[k], N, k);
        dq1[k] = A(x[n + k], N, n + k);
      }
      AffineDynamics<A> dyn1;
      // Two directions per pass where the stack scalar holds them: 235 -> 162 µs per MABEL flow
      // Jacobian (docs/optimisation.md, "Status (session 13)").
      if constexpr (std::is_same_v<A, ADPlantScalar>)
        differentiated_dynamics(*I.plant, dd.hybrid, q1, dq1, dyn1);
      else
        I.plant->dynamics(dd.hybrid, q1, dq1, dyn1);
      widen(dyn1);
    };
    if (N <= kMaxPlantDirections)
      layer1(ADPlantScalar());
    else
      layer1(ADScalar());

    Vector<L> q(n), dq(n), memory(M), pa(p.size());
    for (int k = 0; k < n; ++k) {
      q[k] = L(x[k], D, k);
      dq[k] = L(x[n + k], D, n + k);
    }
    for (int i = 0; i < M; ++i) memory[i] = L(x[I.state.memory_offset + i], D, N + i);
    for (Eigen::Index j = 0; j < p.size(); ++j) pa[j] = L(p[j], L::DerType::Zero(D));
    for (int j = 0; j < P; ++j) {
      const int index = dd.active_parameters[static_cast<size_t>(j)];
      pa[index] = L(p[index], D, N + M + j);
    }
    CoreResult<L> r;
    I.core(domain, q, dq, memory, pa, dyn, true, r);

    const int nx = I.state.size;
    dfdx.setZero(nx, nx);
    dfdp.setZero(nx, p.size());
    for (int k = 0; k < n; ++k) dfdx(k, n + k) = 1.0;
    auto scatter = [&](int row, const L& value) {
      if (value.derivatives().size() == 0) return;  // a constant
      dfdx.row(row).head(N + M) = value.derivatives().head(N + M).transpose();
      for (int j = 0; j < P; ++j) dfdp(row, dd.active_parameters[static_cast<size_t>(j)]) = value.derivatives()[N + M + j];
    };
    for (int k = 0; k < n; ++k) scatter(n + k, r.ddq[k]);
    for (int i = 0; i < I.state.num_accumulators; ++i) scatter(I.state.accumulator_offset + i, r.accumulator_rates[i]);
  };
  if (D <= kMaxLoopDirections)
    layers(ADLoopScalar());
  else
    layers(ADScalar());
}

int ClosedLoop::num_guards(int domain) const {
  impl_->check_domain(domain);
  return static_cast<int>(impl_->domains[static_cast<size_t>(domain)].guards.size());
}

std::string ClosedLoop::guard_name(int domain, int guard) const {
  impl_->check_guard(domain, guard);
  return impl_->domains[static_cast<size_t>(domain)].guards[static_cast<size_t>(guard)].name;
}

void ClosedLoop::guards(int domain, double, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                        Eigen::VectorXd& g) const {
  const Impl& I = *impl_;
  I.check_domain(domain);
  const auto& dd = I.domains[static_cast<size_t>(domain)];
  const Vector<double> xv = x, pv = p;
  std::optional<CoreResult<double>> r;
  for (const auto& guard : dd.guards)
    if (guard.needs_dynamics && !r) {
      r.emplace();
      I.evaluate_core(domain, xv, pv, false, *r);
    }
  g.resize(static_cast<Eigen::Index>(dd.guards.size()));
  for (size_t k = 0; k < dd.guards.size(); ++k)
    g[static_cast<Eigen::Index>(k)] = I.guard_value<double>(domain, static_cast<int>(k), xv, pv, r ? &*r : nullptr);
}

void ClosedLoop::guard_gradients(int domain, int guard, double, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                 Eigen::RowVectorXd& dgdx, Eigen::RowVectorXd& dgdp) const {
  const Impl& I = *impl_;
  I.check_guard(domain, guard);
  const int nx = static_cast<int>(x.size()), np = static_cast<int>(p.size());
  const int D = nx + np;
  Vector<ADScalar> xa(nx), pa(np);
  for (int i = 0; i < nx; ++i) xa[i] = ad_variable(x[i], D, i);
  for (int j = 0; j < np; ++j) pa[j] = ad_variable(p[j], D, nx + j);
  const ADScalar g = I.guard_value<ADScalar>(domain, guard, xa, pa, nullptr);
  const Eigen::VectorXd grad = ad_gradient(g, D);
  dgdx = grad.head(nx).transpose();
  dgdp = grad.tail(np).transpose();
}

int ClosedLoop::guard_direction(int domain, int guard) const {
  impl_->check_guard(domain, guard);
  return impl_->domains[static_cast<size_t>(domain)].guards[static_cast<size_t>(guard)].direction;
}

sim::Transition ClosedLoop::transition(int domain, int guard) const {
  impl_->check_guard(domain, guard);
  return impl_->domains[static_cast<size_t>(domain)].guards[static_cast<size_t>(guard)].transition;
}

void ClosedLoop::reset(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                       Eigen::VectorXd& x_plus) const {
  impl_->check_guard(domain, guard);
  Vector<double> out;
  impl_->reset_map<double>(domain, guard, x_minus, p, out);
  x_plus = out;
}

void ClosedLoop::reset(int domain, int guard, const Vector<ADLoopScalar>& x_minus, const Vector<ADLoopScalar>& p,
                       Vector<ADLoopScalar>& x_plus) const {
  impl_->check_guard(domain, guard);
  impl_->reset_map<ADLoopScalar>(domain, guard, x_minus, p, x_plus);
}

void ClosedLoop::reset_jacobians(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                                 Eigen::MatrixXd& dx_plus_dx, Eigen::MatrixXd& dx_plus_dp) const {
  const Impl& I = *impl_;
  I.check_guard(domain, guard);
  const int nx = static_cast<int>(x_minus.size()), np = static_cast<int>(p.size());
  const int D = nx + np;
  Vector<ADScalar> xa(nx), pa(np), out;
  for (int i = 0; i < nx; ++i) xa[i] = ad_variable(x_minus[i], D, i);
  for (int j = 0; j < np; ++j) pa[j] = ad_variable(p[j], D, nx + j);
  I.reset_map<ADScalar>(domain, guard, xa, pa, out);
  dx_plus_dx.resize(nx, nx);
  dx_plus_dp.resize(nx, np);
  for (int i = 0; i < nx; ++i) {
    const Eigen::VectorXd g = ad_gradient(out[i], D);
    dx_plus_dx.row(i) = g.head(nx).transpose();
    dx_plus_dp.row(i) = g.tail(np).transpose();
  }
}

std::vector<std::string> ClosedLoop::output_names(int domain) const {
  impl_->check_domain(domain);
  return impl_->domains[static_cast<size_t>(domain)].output_names;
}

void ClosedLoop::outputs(int domain, double, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                         Eigen::VectorXd& y) const {
  const Impl& I = *impl_;
  const ClosedLoopEvaluation e = evaluate(domain, x, p);
  const auto& dd = I.domains[static_cast<size_t>(domain)];
  y.resize(static_cast<Eigen::Index>(dd.output_names.size()));
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < e.u.size(); ++i) y[k++] = e.u[i];
  for (Eigen::Index i = 0; i < e.lambda.size(); ++i) y[k++] = e.lambda[i];
  for (Eigen::Index i = 0; i < e.y.size(); ++i) y[k++] = e.y[i];
  for (Eigen::Index i = 0; i < e.y_dot.size(); ++i) y[k++] = e.y_dot[i];
  y[k++] = e.theta;
  y[k++] = e.s;
  y[k++] = e.s_dot;
  const Vector<double> q = x.head(I.n());
  for (const auto& pt : I.description.stick_figure_points) {
    const auto position = I.plant->point_position(I.plant->description().point_index(pt), q);
    y[k++] = position[0];
    y[k++] = position[1];
  }
}

const HybridPlant& ClosedLoop::plant() const { return *impl_->plant; }
const ControllerDescription& ClosedLoop::description() const { return impl_->description; }
const Controller& ClosedLoop::controller() const { return *impl_->controller; }
const ParameterLayout& ClosedLoop::parameter_layout() const { return impl_->layout; }
const StateLayout& ClosedLoop::state_layout() const { return impl_->state; }
bool ClosedLoop::correction_polynomials() const { return impl_->correction; }

int ClosedLoop::domain_index(const std::string& name) const {
  for (size_t d = 0; d < impl_->domains.size(); ++d)
    if (impl_->domains[d].name == name) return static_cast<int>(d);
  return -1;
}

int ClosedLoop::hybrid_domain(int domain) const {
  impl_->check_domain(domain);
  return impl_->domains[static_cast<size_t>(domain)].hybrid;
}

int ClosedLoop::subphase(int domain) const {
  impl_->check_domain(domain);
  return impl_->domains[static_cast<size_t>(domain)].subphase;
}

int ClosedLoop::first_domain_of(int hybrid_domain) const {
  if (hybrid_domain < 0 || hybrid_domain >= static_cast<int>(impl_->hybrid.size()))
    throw ConfigError("hybrid-model domain index " + std::to_string(hybrid_domain) + " out of range");
  return impl_->hybrid[static_cast<size_t>(hybrid_domain)].first_domain;
}

int ClosedLoop::guard_index(int domain, const std::string& name) const {
  impl_->check_domain(domain);
  const auto& guards = impl_->domains[static_cast<size_t>(domain)].guards;
  for (size_t g = 0; g < guards.size(); ++g)
    if (guards[g].name == name) return static_cast<int>(g);
  return -1;
}

const DomainControllerDescription& ClosedLoop::domain_controller(int domain) const {
  return *impl_->hybrid[static_cast<size_t>(hybrid_domain(domain))].controller;
}

const std::vector<int>& ClosedLoop::active_parameters(int domain) const {
  impl_->check_domain(domain);
  return impl_->domains[static_cast<size_t>(domain)].active_parameters;
}

ClosedLoopEvaluation ClosedLoop::evaluate(int domain, const Eigen::VectorXd& x, const Eigen::VectorXd& p) const {
  const Impl& I = *impl_;
  I.check_domain(domain);
  I.check_sizes(x, p);
  CoreResult<double> r;
  I.evaluate_core(domain, Vector<double>(x), Vector<double>(p), true, r);
  const auto& hd = I.hybrid[static_cast<size_t>(I.domains[static_cast<size_t>(domain)].hybrid)];
  ClosedLoopEvaluation e;
  e.u = Eigen::VectorXd::Zero(I.plant->num_actuators());
  for (size_t pos = 0; pos < hd.input_actuators.size(); ++pos)
    e.u[hd.input_actuators[pos]] = r.u_domain[static_cast<Eigen::Index>(pos)];
  e.u_domain = r.u_domain;
  e.ddq = r.ddq;
  e.lambda = r.lambda;
  e.y = r.constraints.y;
  e.y_dot = r.constraints.y_dot;
  e.y_ddot = r.constraints.jacobian * r.ddq + r.constraints.velocity_term;
  e.nominal_error = r.constraints.nominal_error;
  e.theta = r.constraints.theta;
  e.s = r.constraints.s;
  e.s_dot = r.constraints.s_dot;
  e.accumulator_rates = r.accumulator_rates;
  return e;
}

const VirtualConstraintStructure& ClosedLoop::constraint_structure(int hybrid_domain) const {
  if (hybrid_domain < 0 || hybrid_domain >= static_cast<int>(impl_->hybrid.size()))
    throw ConfigError("hybrid-model domain index " + std::to_string(hybrid_domain) + " out of range");
  return impl_->hybrid[static_cast<size_t>(hybrid_domain)].structure;
}

VirtualConstraintParameters<double> ClosedLoop::constraint_parameters(int hybrid_domain, const Eigen::VectorXd& p) const {
  constraint_structure(hybrid_domain);
  if (p.size() != impl_->layout.size()) throw ConfigError("parameter vector has the wrong size");
  return impl_->constraint_parameters<double>(hybrid_domain, Vector<double>(p));
}

void ClosedLoop::set_correction_memory(int domain, Eigen::VectorXd& x, const Eigen::VectorXd& p) const {
  const Impl& I = *impl_;
  I.check_domain(domain);
  I.check_sizes(x, p);
  const int n = I.n();
  Vector<double> xv = x;
  I.write_memory<double>(domain, Vector<double>(x.head(n)), Vector<double>(x.segment(n, n)), Vector<double>(p), xv);
  x = xv;
}

Eigen::VectorXd ClosedLoop::with_consistent_velocity(int domain, const Eigen::VectorXd& x) const {
  const Impl& I = *impl_;
  I.check_domain(domain);
  if (x.size() != I.state.size) throw ConfigError("with_consistent_velocity: state has the wrong size");
  const int n = I.n();
  const auto& pd = I.plant->domains()[static_cast<size_t>(I.domains[static_cast<size_t>(domain)].hybrid)];
  const int c = static_cast<int>(pd.constraints.size());
  if (c == 0) return x;
  const Eigen::MatrixXd J = I.plant->constraint_jacobian(I.domains[static_cast<size_t>(domain)].hybrid, x.head(n));
  Eigen::VectorXd out = x;
  const Eigen::VectorXd dq = x.segment(n, n);
  out.segment(n, n) = dq - J.transpose() * (J * J.transpose()).ldlt().solve(J * dq);
  return out;
}

Eigen::VectorXd ClosedLoop::make_state(int domain, const Eigen::VectorXd& q, const Eigen::VectorXd& dq,
                                       const Eigen::VectorXd& p) const {
  const Impl& I = *impl_;
  const int n = I.n();
  if (q.size() != n || dq.size() != n)
    throw ConfigError("make_state: q and dq need " + std::to_string(n) + " entries each");
  Eigen::VectorXd x = Eigen::VectorXd::Zero(I.state.size);
  x.head(n) = q;
  x.segment(n, n) = dq;
  set_correction_memory(domain, x, p);
  return x;
}

Eigen::VectorXd ClosedLoop::state_on_zero_dynamics(int domain, const Eigen::VectorXd& p, double theta,
                                                   double theta_rate,
                                                   const std::vector<std::pair<std::string, double>>& free,
                                                   const std::vector<std::pair<std::string, double>>& free_rates,
                                                   const Eigen::VectorXd& guess) const {
  const Impl& I = *impl_;
  I.check_domain(domain);
  const int n = I.n();
  const auto& robot = I.plant->description();
  const int h = I.domains[static_cast<size_t>(domain)].hybrid;
  const auto& hd = I.hybrid[static_cast<size_t>(h)];
  const auto& pd = I.plant->domains()[static_cast<size_t>(h)];
  const int po = hd.structure.num_outputs();
  const int nc = static_cast<int>(pd.constraints.size());
  const int nf = static_cast<int>(free.size());
  const std::string where = "initial state in domain '" + I.domains[static_cast<size_t>(domain)].name + "'";
  if (po + 1 + nc + nf != n)
    throw DataError(where + ": " + std::to_string(po) + " outputs + 1 phase + " + std::to_string(nc) +
                    " constraints + " + std::to_string(nf) + " free coordinates must equal the " + std::to_string(n) +
                    " coordinates");
  auto resolve = [&](const std::string& name) {
    robot::LinearCombination c{Eigen::VectorXd::Zero(n), 0.0};
    const int i = robot.coordinate_index(name);
    if (i >= 0) {
      c.coefficients[i] = 1.0;
      return c;
    }
    const auto it = robot.defined_coordinates.find(name);
    if (it == robot.defined_coordinates.end()) throw DataError(where + ": unknown coordinate '" + name + "'");
    return it->second;
  };
  std::vector<robot::LinearCombination> free_combinations;
  for (const auto& [name, value] : free) free_combinations.push_back(resolve(name));
  if (free_rates.size() != free.size()) throw DataError(where + ": give a rate for every free coordinate");
  Eigen::VectorXd free_rate_values(nf);
  for (int k = 0; k < nf; ++k) {
    bool found = false;
    for (const auto& [name, rate] : free_rates)
      if (name == free[static_cast<size_t>(k)].first) {
        free_rate_values[k] = rate;
        found = true;
      }
    if (!found) throw DataError(where + ": no rate for free coordinate '" + free[static_cast<size_t>(k)].first + "'");
  }

  const auto vcp = I.constraint_parameters<double>(h, Vector<double>(p));
  CorrectionMemory<double> nominal;
  auto residual_and_jacobian = [&](const Eigen::VectorXd& q, Eigen::VectorXd& r, Eigen::MatrixXd& J) {
    r.resize(n);
    J.setZero(n, n);
    VirtualConstraintEvaluation<double> e;
    evaluate_virtual_constraints<double>(hd.structure, vcp, nominal, q, Eigen::VectorXd::Zero(n), e);
    r.head(po) = e.y;
    J.topRows(po) = e.jacobian;
    r[po] = e.theta - theta;
    J.row(po) = hd.structure.phase_gradient.transpose();
    int row = po + 1;
    J.middleRows(row, static_cast<Eigen::Index>(pd.constraints.size())) = I.plant->constraint_jacobian(h, q);
    for (const auto& c : pd.constraints) {
      if (c.kind == PlantConstraint::Kind::point)
        r[row] = I.plant->point_position(robot.point_index(c.point), Vector<double>(q))[c.axis];
      else
        r[row] = q[c.coordinate] - c.value;
      ++row;
    }
    for (int k = 0; k < nf; ++k) {
      r[row] = free_combinations[static_cast<size_t>(k)].value(q) - free[static_cast<size_t>(k)].second;
      J.row(row) = free_combinations[static_cast<size_t>(k)].coefficients.transpose();
      ++row;
    }
  };

  Eigen::VectorXd q = guess.size() == n ? guess : Eigen::VectorXd::Zero(n);
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  bool converged = false;
  for (int iteration = 0; iteration < 100; ++iteration) {
    residual_and_jacobian(q, r, J);
    if (r.norm() < 1e-12) {
      converged = true;
      break;
    }
    Eigen::FullPivLU<Eigen::MatrixXd> lu(J);
    if (lu.rank() < n) throw DataError(where + ": the coordinates do not determine the configuration (singular Jacobian)");
    const Eigen::VectorXd step = lu.solve(r);
    double scale = 1.0;
    const double limit = 0.5;  // rad or m per Newton step: keeps Newton in the basin of the guess
    if (step.cwiseAbs().maxCoeff() > limit) scale = limit / step.cwiseAbs().maxCoeff();
    q -= scale * step;
  }
  if (!converged) {
    residual_and_jacobian(q, r, J);
    if (r.norm() > 1e-9)
      throw DataError(where + ": no configuration satisfies the outputs, phase, constraints and free coordinates "
                      "near the guess (Newton residual " + std::to_string(r.norm()) + ")");
  }
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
  rhs[po] = theta_rate;
  rhs.tail(nf) = free_rate_values;
  const Eigen::VectorXd dq = J.fullPivLu().solve(rhs);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(I.state.size);
  x.head(n) = q;
  x.segment(n, n) = dq;
  return x;
}

}  // namespace gait::hzd
