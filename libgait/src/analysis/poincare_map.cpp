#include "gait/analysis/poincare_map.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/hzd/autodiff.hpp"
#include "gait/numerics/finite_difference.hpp"

namespace gait::analysis {

std::vector<std::string> section_names() { return {"sc_sd", "touchdown", "mid_flight"}; }

std::string canonical_section_name(const std::string& name) {
  if (name == "sc_sd" || name == "theta_sc_sd" || name == "switch") return "sc_sd";
  if (name == "touchdown") return "touchdown";
  if (name == "mid_flight" || name == "mid_phase") return "mid_flight";
  throw ConfigError("unknown Poincaré section '" + name + "' (known: sc_sd, touchdown, mid_flight)");
}

sim::SimulationOptions PoincareMapOptions::default_simulation_options() {
  sim::SimulationOptions o;
  o.rel_tol = 1e-12;
  o.abs_tol = 1e-13;
  o.method = sim::SimulationOptions::Method::cvodes_adams;
  o.record_trajectory = false;
  o.record_events = false;
  o.max_events = 200;
  o.t_max = 20.0;
  return o;
}

namespace {

struct SectionLocation {
  int domain = -1;  ///< closed-loop domain of the guard
  int guard = -1;   ///< guard index in the AnalysisSystem
  std::optional<PhaseSectionGuard> phase_section;
};

/// Where a named section lives. For mid_flight the guard index is the one the AnalysisSystem
/// will append (num_guards of the closed loop).
SectionLocation locate_section(const hzd::ClosedLoop& loop, const std::string& canonical) {
  SectionLocation s;
  const std::string& re_origin = loop.description().re_origin_guard;
  int touchdown_domain = -1, touchdown_guard = -1;
  for (int d = 0; d < loop.num_domains() && touchdown_domain < 0; ++d) {
    const int g = loop.guard_index(d, re_origin);
    if (g >= 0) {
      touchdown_domain = d;
      touchdown_guard = g;
    }
  }
  if (canonical == "sc_sd") {
    for (int d = 0; d < loop.num_domains(); ++d)
      for (int g = 0; g < loop.num_guards(d); ++g)
        if (loop.guard_name(d, g).rfind("switch_to_", 0) == 0) {
          s.domain = d;
          s.guard = g;
          return s;
        }
    throw ConfigError("section sc_sd: no domain of the closed loop has subphases (no switch_to_* guard)");
  }
  if (touchdown_domain < 0)
    throw ConfigError("section " + canonical + ": no domain has the re-origin guard '" + re_origin + "'");
  if (canonical == "touchdown") {
    s.domain = touchdown_domain;
    s.guard = touchdown_guard;
    return s;
  }
  // mid_flight: the middle of the phase of the domain that ends at touchdown.
  const int h = loop.hybrid_domain(touchdown_domain);
  PhaseSectionGuard ps;
  ps.hybrid_domain = h;
  ps.phase_fraction = 0.5;
  ps.name = "section_mid_" + loop.plant().domains()[static_cast<size_t>(h)].name;
  s.phase_section = ps;
  // The subphase of h active at s = ½ is not known before simulating; the closed-loop domains of
  // h all get the guard, and the section is the one whose subphase contains s = ½. With a single
  // subphase (MABEL flight) that is the first domain of h.
  s.domain = loop.first_domain_of(h);
  for (int d = 0; d < loop.num_domains(); ++d)
    if (loop.hybrid_domain(d) == h && loop.subphase(d) > 0) {
      // Subphase switches in θ: pick the last subphase whose switch comes before s = ½. The switch
      // values are parameters; they are compared at construction (see PoincareMap::Impl).
      s.domain = -2;  // resolved with the parameters
      break;
    }
  s.guard = loop.num_guards(touchdown_domain);
  return s;
}

int resolve_subphase_domain(const hzd::ClosedLoop& loop, int h, double s_target, const Eigen::VectorXd& p) {
  int domain = loop.first_domain_of(h);
  const auto vcp = loop.constraint_parameters(h, p);
  const auto& layout = loop.parameter_layout();
  const std::string dname = loop.plant().domains()[static_cast<size_t>(h)].name;
  for (int d = 0; d < loop.num_domains(); ++d) {
    if (loop.hybrid_domain(d) != h || loop.subphase(d) == 0) continue;
    const auto& dc = loop.domain_controller(d);
    const int entry = layout.entry("switch." + dname + "." + dc.subphases[static_cast<size_t>(loop.subphase(d))]);
    const double s_switch = (p[entry] - vcp.theta_plus) / (vcp.theta_minus - vcp.theta_plus);
    if (s_switch <= s_target) domain = d;
  }
  return domain;
}

struct ConstraintRow {
  bool point = false;
  int point_index = -1;
  int axis = 1;
  int coordinate = -1;
  double value = 0.0;
};

}  // namespace

struct PoincareMap::Impl {
  std::shared_ptr<const hzd::ClosedLoop> loop;
  Eigen::VectorXd p_full;
  std::string section;
  PoincareMapOptions options;
  std::unique_ptr<AnalysisSystem> system;       ///< accumulators dropped: sensitivities, guards
  std::unique_ptr<AnalysisSystem> full_system;  ///< with accumulators: plain steps
  std::unique_ptr<sim::Simulator> plain, sensitive, accumulating;
  int nr = 0;  ///< state size of `system`
  int domain = -1, guard = -1, start_domain = -1, hybrid = -1;
  int n = 0, nx = 0;
  Eigen::VectorXd reference;  ///< on S after construction
  std::vector<ConstraintRow> constraints;
  std::vector<int> q_dep, q_ind, dq_dep, dq_ind;  ///< coordinate indices (q_dep: constraints first, then section)
  std::vector<int> local_indices;                 ///< into x
  std::vector<std::string> names;
  std::vector<int> parameter_indices;
  std::vector<std::string> parameter_names;
  std::vector<int> moving;
  // restricted map
  bool restricted = false;
  std::vector<int> zd_free;  ///< free coordinates of the zero dynamics
  std::vector<std::string> restricted_names;
  double section_theta = 0.0;

  int nc() const { return static_cast<int>(constraints.size()); }
  int N() const { return static_cast<int>(local_indices.size()); }
  int P() const { return static_cast<int>(parameter_indices.size()); }

  Eigen::VectorXd beta_or_zero(const Eigen::VectorXd& b) const {
    if (b.size() == 0) return Eigen::VectorXd::Zero(P());
    if (b.size() != P())
      throw ConfigError("Poincaré map: " + std::to_string(b.size()) + " event parameters given, " + std::to_string(P()) +
                        " expected");
    return b;
  }

  Eigen::VectorXd selected(const Eigen::VectorXd& beta) const {
    Eigen::VectorXd s(P());
    for (int k = 0; k < P(); ++k) s[k] = p_full[parameter_indices[static_cast<size_t>(k)]] + beta[k];
    return s;
  }

  /// c(q) (n_c) and its Jacobian (n_c × n).
  void constraint_values(const Eigen::VectorXd& q, Eigen::VectorXd& c, Eigen::MatrixXd& J) const {
    const auto& plant = loop->plant();
    c.resize(nc());
    J.setZero(nc(), n);
    for (int i = 0; i < nc(); ++i) {
      const auto& row = constraints[static_cast<size_t>(i)];
      if (row.point) {
        c[i] = plant.point_position(row.point_index, q)[row.axis];
        J.row(i) = plant.point_jacobian(row.point_index, q).row(row.axis);
      } else {
        c[i] = q[row.coordinate] - row.value;
        J(i, row.coordinate) = 1.0;
      }
    }
  }

  /// V_q = ∂(J_c(q) q̇)/∂q at fixed q̇ (n_c × n), by forward-mode AD of the point velocities.
  Eigen::MatrixXd constraint_velocity_gradient(const Eigen::VectorXd& q, const Eigen::VectorXd& dq) const {
    Eigen::MatrixXd V = Eigen::MatrixXd::Zero(nc(), n);
    hzd::Vector<hzd::ADScalar> qa(n), dqa(n);
    for (int k = 0; k < n; ++k) {
      qa[k] = hzd::ad_variable(q[k], n, k);
      dqa[k] = hzd::ad_constant(dq[k], n);
    }
    for (int i = 0; i < nc(); ++i) {
      const auto& row = constraints[static_cast<size_t>(i)];
      if (!row.point) continue;
      const auto v = loop->plant().point_velocity(row.point_index, qa, dqa);
      V.row(i) = hzd::ad_gradient(v[row.axis], n).transpose();
    }
    return V;
  }

  double section_value(const Eigen::VectorXd& x, const Eigen::VectorXd& sel) const {
    Eigen::VectorXd g(system->num_guards(domain));
    system->guards(domain, 0.0, system->reduce(x), sel, g);
    return g[guard];
  }

  void section_gradient(const Eigen::VectorXd& x, const Eigen::VectorXd& sel, Eigen::RowVectorXd& dgdx,
                        Eigen::RowVectorXd& dgdp) const {
    Eigen::RowVectorXd reduced(nr);
    dgdp.resize(P());
    system->guard_gradients(domain, guard, 0.0, system->reduce(x), sel, reduced, dgdp);
    dgdx = Eigen::RowVectorXd::Zero(nx);
    dgdx.head(nr) = reduced;
  }

  /// F = [J_c; ∂g/∂q] at x ((n_c + 1) × n).
  Eigen::MatrixXd position_jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& sel) const {
    Eigen::VectorXd c;
    Eigen::MatrixXd Jc;
    constraint_values(x.head(n), c, Jc);
    Eigen::RowVectorXd dgdx, dgdp;
    section_gradient(x, sel, dgdx, dgdp);
    Eigen::MatrixXd F(nc() + 1, n);
    F.topRows(nc()) = Jc;
    F.row(nc()) = dgdx.head(n);
    return F;
  }

  static Eigen::MatrixXd columns(const Eigen::MatrixXd& M, const std::vector<int>& cols) {
    Eigen::MatrixXd out(M.rows(), static_cast<Eigen::Index>(cols.size()));
    for (size_t k = 0; k < cols.size(); ++k) out.col(static_cast<Eigen::Index>(k)) = M.col(cols[k]);
    return out;
  }

  /// Dependent coordinates of F by elimination with the exclusivity score (see the header).
  static std::vector<int> choose_dependent(Eigen::MatrixXd F, double tolerance) {
    const Eigen::Index rows = F.rows(), cols = F.cols();
    const Eigen::RowVectorXd column_norms = F.colwise().norm();
    std::vector<int> chosen;
    std::vector<bool> used(static_cast<size_t>(cols), false);
    for (Eigen::Index i = 0; i < rows; ++i) {
      const double row_scale = F.row(i).cwiseAbs().maxCoeff();
      int best = -1;
      double best_score = -1.0;
      for (Eigen::Index j = 0; j < cols; ++j) {
        if (used[static_cast<size_t>(j)]) continue;
        const double a = std::abs(F(i, j));
        if (!(a > tolerance * std::max(row_scale, 1e-300)) || row_scale == 0.0) continue;
        // Most exclusive first; among equally exclusive ones the largest entry (a unit column).
        const double score = a / column_norms[j];
        if (score > best_score + 1e-9 || (score > best_score - 1e-9 && best >= 0 && a > std::abs(F(i, best)) * (1 + 1e-9))) {
          best_score = std::max(score, best_score);
          best = static_cast<int>(j);
        }
      }
      if (best < 0) return {};
      chosen.push_back(best);
      used[static_cast<size_t>(best)] = true;
      for (Eigen::Index r = i + 1; r < rows; ++r) F.row(r) -= (F(r, best) / F(i, best)) * F.row(i);
    }
    return chosen;
  }

  Eigen::VectorXd embed(const Eigen::VectorXd& z, const Eigen::VectorXd& beta_prev) const {
    if (z.size() != N())
      throw ConfigError("Poincaré map: " + std::to_string(z.size()) + " local coordinates given, " + std::to_string(N()) +
                        " expected");
    const Eigen::VectorXd sel = selected(beta_or_zero(beta_prev));
    Eigen::VectorXd x = reference;
    for (int k = 0; k < N(); ++k) x[local_indices[static_cast<size_t>(k)]] = z[k];
    const auto& layout = loop->state_layout();
    x.segment(layout.accumulator_offset, layout.num_accumulators).setZero();
    // Dependent positions: c(q) = 0 and g(x) = 0.
    const int nd = nc() + 1;
    Eigen::VectorXd r(nd);
    double norm = 0.0, previous = std::numeric_limits<double>::infinity();
    for (int iteration = 0; iteration < 50; ++iteration) {
      Eigen::VectorXd c;
      Eigen::MatrixXd Jc;
      constraint_values(x.head(n), c, Jc);
      r.head(nc()) = c;
      r[nc()] = section_value(x, sel);
      norm = r.norm();
      if (norm <= 1e-14 || (norm <= 1e-12 && norm > 0.5 * previous)) break;  // converged, or round-off
      previous = norm;
      const Eigen::MatrixXd Fd = columns(position_jacobian(x, sel), q_dep);
      const Eigen::VectorXd step = Fd.fullPivLu().solve(r);
      double scale = 1.0;
      if (step.cwiseAbs().maxCoeff() > 0.2) scale = 0.2 / step.cwiseAbs().maxCoeff();
      for (int k = 0; k < nd; ++k) x[q_dep[static_cast<size_t>(k)]] -= scale * step[k];
    }
    if (!(norm <= 1e-11)) {
      std::ostringstream s;
      s << "Poincaré section " << section << ": the local coordinates do not determine a state on the section "
        << "(Newton residual " << norm << ")";
      throw DataError(s.str());
    }
    // Dependent rates: J_c q̇ = 0.
    Eigen::VectorXd c;
    Eigen::MatrixXd Jc;
    constraint_values(x.head(n), c, Jc);
    if (nc() > 0) {
      Eigen::VectorXd dq_ind_values(static_cast<Eigen::Index>(dq_ind.size()));
      for (size_t k = 0; k < dq_ind.size(); ++k) dq_ind_values[static_cast<Eigen::Index>(k)] = x[n + dq_ind[k]];
      const std::vector<int> dep(q_dep.begin(), q_dep.begin() + nc());
      const Eigen::VectorXd dq_d = -columns(Jc, dep).fullPivLu().solve(columns(Jc, dq_ind) * dq_ind_values);
      for (int k = 0; k < nc(); ++k) x[n + dep[static_cast<size_t>(k)]] = dq_d[k];
    }
    return x;
  }

  /// ∂q/∂(z_q, β_prev) and the induced rates: returns T (nx × (N + P)).
  Eigen::MatrixXd embedding_derivative(const Eigen::VectorXd& x, const Eigen::VectorXd& beta_prev) const {
    const Eigen::VectorXd sel = selected(beta_or_zero(beta_prev));
    const int cols = N() + P();
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(nx, cols);
    const Eigen::MatrixXd F = position_jacobian(x, sel);
    Eigen::RowVectorXd dgdx, dgdp;
    section_gradient(x, sel, dgdx, dgdp);
    const Eigen::FullPivLU<Eigen::MatrixXd> Fd(columns(F, q_dep));
    // Column of each local coordinate.
    Eigen::MatrixXd dq_dz = Eigen::MatrixXd::Zero(n, cols);  // positions
    for (int k = 0; k < N(); ++k) {
      const int idx = local_indices[static_cast<size_t>(k)];
      if (idx < n) dq_dz(idx, k) = 1.0;
    }
    {
      Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nc() + 1, cols);
      rhs.leftCols(N()) = F * dq_dz.leftCols(N());
      rhs.block(nc(), N(), 1, P()) = dgdp;
      const Eigen::MatrixXd dep = -Fd.solve(rhs);
      for (int k = 0; k <= nc(); ++k) dq_dz.row(q_dep[static_cast<size_t>(k)]) = dep.row(k);
    }
    T.topRows(n) = dq_dz;
    // Rates.
    Eigen::MatrixXd ddq_dz = Eigen::MatrixXd::Zero(n, cols);
    for (int k = 0; k < N(); ++k) {
      const int idx = local_indices[static_cast<size_t>(k)];
      if (idx >= n && idx < 2 * n) ddq_dz(idx - n, k) = 1.0;
    }
    if (nc() > 0) {
      Eigen::VectorXd c;
      Eigen::MatrixXd Jc;
      constraint_values(x.head(n), c, Jc);
      const Eigen::MatrixXd V = constraint_velocity_gradient(x.head(n), x.segment(n, n));
      const std::vector<int> dep(q_dep.begin(), q_dep.begin() + nc());
      Eigen::MatrixXd rhs = V * dq_dz + Jc * ddq_dz;  // the dependent rows of ddq_dz are still 0
      const Eigen::MatrixXd d = -columns(Jc, dep).fullPivLu().solve(rhs);
      for (int k = 0; k < nc(); ++k) ddq_dz.row(dep[static_cast<size_t>(k)]) = d.row(k);
    }
    T.middleRows(n, n) = ddq_dz;
    for (int k = 0; k < N(); ++k) {
      const int idx = local_indices[static_cast<size_t>(k)];
      if (idx >= 2 * n) T(idx, k) = 1.0;
    }
    return T;
  }

  Eigen::VectorXd local(const Eigen::VectorXd& x) const {
    Eigen::VectorXd z(N());
    for (int k = 0; k < N(); ++k) z[k] = x[local_indices[static_cast<size_t>(k)]];
    return z;
  }

  PoincareStep run(const Eigen::VectorXd& z, const Eigen::VectorXd& beta_in, bool sensitivities,
                   const Eigen::VectorXd& beta_prev, bool accumulate = false) {
    const Eigen::VectorXd beta = beta_or_zero(beta_in);
    const Eigen::VectorXd sel = selected(beta);
    PoincareStep out;
    out.x_start = embed(z, beta_prev);
    const AnalysisSystem& sys = accumulate ? *full_system : *system;
    const Eigen::VectorXd x_minus = sys.reduce(out.x_start);
    Eigen::VectorXd x_plus(sys.state_dim());
    sys.reset(domain, guard, x_minus, sel, x_plus);
    sim::Simulator& simulator = accumulate ? *accumulating : sensitivities ? *sensitive : *plain;
    const sim::SimulationResult r =
        simulator.run(start_domain, 0.0, x_plus, sel,
                      sim::StopCondition::at_event(domain, guard, sim::StopCondition::Side::before_reset, 1));
    out.stop_reason = r.stop_reason;
    out.stats = r.stats;
    out.events = r.num_events;
    out.return_time = r.final_time;
    if (r.stop_reason != sim::StopReason::reached_stop_event) {
      out.returned = false;
      out.message = r.terminal_reason.empty() ? r.message : r.terminal_reason;
      if (out.message.empty()) out.message = sim::to_string(r.stop_reason);
      out.x_next = sys.expand(r.final_state);
      return out;
    }
    out.returned = true;
    out.x_next = sys.expand(r.final_state);
    out.z_next = local(out.x_next);
    if (sensitivities) {
      Eigen::MatrixXd Rx(nr, nr), Rp(nr, P());
      system->reset_jacobians(domain, guard, x_minus, sel, Rx, Rp);
      const auto& J = *r.jacobians;
      Eigen::MatrixXd Phi = Eigen::MatrixXd::Zero(nx, nx);
      Phi.topLeftCorner(nr, nr) = J.dxf_dx0 * Rx;
      Eigen::MatrixXd dxdp = Eigen::MatrixXd::Zero(nx, P());
      dxdp.topRows(nr) = J.dxf_dx0 * Rp + J.dxf_dp;
      const Eigen::MatrixXd Tfull = embedding_derivative(out.x_start, beta_prev);
      Eigen::MatrixXd E = Eigen::MatrixXd::Zero(N(), nx);
      for (int k = 0; k < N(); ++k) E(k, local_indices[static_cast<size_t>(k)]) = 1.0;
      out.state_jacobian = Phi;
      out.A = E * Phi * Tfull.leftCols(N());
      out.B = E * dxdp;
      out.C = E * Phi * Tfull.rightCols(P());
    }
    return out;
  }
};

PoincareMap::PoincareMap(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                         const std::string& section, const Eigen::VectorXd& reference, PoincareMapOptions options)
    : impl_(std::make_unique<Impl>()) {
  if (!closed_loop) throw ConfigError("PoincareMap: no closed loop");
  Impl& I = *impl_;
  I.loop = std::move(closed_loop);
  const hzd::ClosedLoop& loop = *I.loop;
  I.p_full = p;
  I.section = canonical_section_name(section);
  I.options = std::move(options);
  I.n = loop.state_layout().num_coordinates;
  I.nx = loop.state_dim();
  if (p.size() != loop.parameter_layout().size()) throw ConfigError("PoincareMap: parameter vector has the wrong size");
  if (reference.size() != I.nx) throw ConfigError("PoincareMap: reference state has the wrong size");

  // Parameters differentiated.
  const auto& layout = loop.parameter_layout();
  if (I.options.parameters.empty()) {
    if (const auto* block = layout.find_block("beta"))
      for (int k = 0; k < block->size; ++k) {
        I.parameter_indices.push_back(block->offset + k);
        I.parameter_names.push_back(block->entry_names[static_cast<size_t>(k)]);
      }
  } else {
    for (const auto& name : I.options.parameters) {
      I.parameter_indices.push_back(layout.entry(name));
      I.parameter_names.push_back(name);
    }
  }

  SectionLocation where = locate_section(loop, I.section);
  AnalysisSystemOptions so;
  so.parameters = I.parameter_indices;
  so.phase_section = where.phase_section;
  so.accumulators = false;
  I.system = std::make_unique<AnalysisSystem>(I.loop, p, so);
  so.accumulators = true;
  I.full_system = std::make_unique<AnalysisSystem>(I.loop, p, so);
  I.nr = I.system->state_dim();
  if (where.domain == -2) where.domain = resolve_subphase_domain(loop, where.phase_section->hybrid_domain, 0.5, p);
  I.domain = where.domain;
  I.guard = where.phase_section ? I.system->phase_section_guard(I.domain) : where.guard;
  I.hybrid = loop.hybrid_domain(I.domain);
  const sim::Transition t = I.system->transition(I.domain, I.guard);
  if (t.is_terminal()) throw ConfigError("section " + I.section + " is a terminal guard");
  I.start_domain = t.next_domain;

  sim::SimulationOptions plain = I.options.simulation;
  plain.sensitivities = false;
  plain.record_trajectory = false;
  plain.record_events = false;
  sim::SimulationOptions sensitive = plain;
  sensitive.sensitivities = true;
  I.plain = std::make_unique<sim::Simulator>(*I.system, plain);
  I.accumulating = std::make_unique<sim::Simulator>(*I.full_system, plain);
  I.sensitive = std::make_unique<sim::Simulator>(*I.system, sensitive);

  // Constraints of the section's domain.
  const auto& plant = loop.plant();
  for (const auto& c : plant.domains()[static_cast<size_t>(I.hybrid)].constraints) {
    ConstraintRow row;
    row.point = c.kind == hzd::PlantConstraint::Kind::point;
    if (row.point) {
      row.point_index = plant.description().point_index(c.point);
      row.axis = c.axis;
    } else {
      row.coordinate = c.coordinate;
      row.value = c.value;
    }
    I.constraints.push_back(row);
  }

  const Eigen::VectorXd sel0 = I.selected(Eigen::VectorXd::Zero(I.P()));
  Eigen::RowVectorXd dgdx, dgdp;
  I.section_gradient(reference, sel0, dgdx, dgdp);
  const double gq = dgdx.head(I.n).norm();
  if (dgdx.segment(I.n, I.n).norm() > 1e-12 * std::max(gq, 1.0))
    throw ConfigError("section " + I.section + " depends on velocities; only position sections are supported");
  if (!(gq > 0.0)) throw ConfigError("section " + I.section + " does not depend on the configuration");
  for (int k = 0; k < I.P(); ++k)
    if (std::abs(dgdp[k]) > 1e-12 * gq) I.moving.push_back(k);

  const Eigen::MatrixXd F = I.position_jacobian(reference, sel0);
  I.q_dep = Impl::choose_dependent(F, 1e-9);
  if (static_cast<int>(I.q_dep.size()) != I.nc() + 1)
    throw ConfigError("section " + I.section + ": the constraints and the section are not independent at the reference state");
  const std::vector<int> dep_rates(I.q_dep.begin(), I.q_dep.begin() + I.nc());
  const auto& state_names = loop.state_layout().names;
  for (int k = 0; k < I.n; ++k)
    if (std::find(I.q_dep.begin(), I.q_dep.end(), k) == I.q_dep.end()) {
      I.q_ind.push_back(k);
      I.local_indices.push_back(k);
      I.names.push_back(state_names[static_cast<size_t>(k)]);
    }
  for (int k = 0; k < I.n; ++k)
    if (std::find(dep_rates.begin(), dep_rates.end(), k) == dep_rates.end()) {
      I.dq_ind.push_back(k);
      I.local_indices.push_back(I.n + k);
      I.names.push_back(state_names[static_cast<size_t>(I.n + k)]);
    } else {
      I.dq_dep.push_back(k);
    }
  const auto& sl = loop.state_layout();
  for (const auto& name : I.options.memory_coordinates) {
    const int idx = sl.index(name);
    if (idx < sl.memory_offset || idx >= sl.memory_offset + sl.num_memory)
      throw ConfigError("Poincaré map: '" + name + "' is not a correction-memory entry");
    I.local_indices.push_back(idx);
    I.names.push_back(name);
  }

  // Put the reference on the section (it may come from a coarser simulation).
  I.reference = reference;
  I.reference = I.embed(I.local(reference), Eigen::VectorXd());

  // Restricted map: the section must be a level set of the domain's phase.
  const auto& structure = loop.constraint_structure(I.hybrid);
  const Eigen::VectorXd c = structure.phase_gradient;
  const Eigen::VectorXd gqv = dgdx.head(I.n).transpose();
  const double cos_angle = std::abs(c.dot(gqv)) / (c.norm() * gqv.norm());
  if (cos_angle > 1.0 - 1e-12) {
    const int po = structure.num_outputs();
    const int nfree = I.n - po - 1 - I.nc();
    Eigen::VectorXd cv;
    Eigen::MatrixXd Jc;
    I.constraint_values(I.reference.head(I.n), cv, Jc);
    Eigen::MatrixXd rows(I.nc() + po + 1, I.n);
    rows.topRows(I.nc()) = Jc;
    rows.middleRows(I.nc(), po) = structure.output_matrix;
    rows.row(I.nc() + po) = c.transpose();
    int rank = static_cast<int>(Eigen::FullPivLU<Eigen::MatrixXd>(rows).rank());
    for (int k = 0; k < I.n && static_cast<int>(I.zd_free.size()) < nfree; ++k) {
      Eigen::MatrixXd trial(rows.rows() + 1, I.n);
      trial.topRows(rows.rows()) = rows;
      trial.row(rows.rows()) = Eigen::RowVectorXd::Unit(I.n, k);
      const int r = static_cast<int>(Eigen::FullPivLU<Eigen::MatrixXd>(trial).rank());
      if (r > rank) {
        rows = trial;
        rank = r;
        I.zd_free.push_back(k);
      }
    }
    if (static_cast<int>(I.zd_free.size()) == nfree && rank == I.n) {
      I.restricted = true;
      const auto& coordinates = plant.description().coordinates;
      for (int k : I.zd_free) I.restricted_names.push_back("q." + coordinates[static_cast<size_t>(k)].name);
      I.restricted_names.push_back("dtheta");
      for (int k : I.zd_free) I.restricted_names.push_back("dq." + coordinates[static_cast<size_t>(k)].name);
      I.section_theta = c.dot(I.reference.head(I.n)) + structure.phase_offset;
    }
  }
}

PoincareMap::~PoincareMap() = default;
PoincareMap::PoincareMap(PoincareMap&&) noexcept = default;
PoincareMap& PoincareMap::operator=(PoincareMap&&) noexcept = default;

const std::string& PoincareMap::section() const { return impl_->section; }
int PoincareMap::dimension() const { return impl_->N(); }
const std::vector<std::string>& PoincareMap::coordinate_names() const { return impl_->names; }
const std::vector<int>& PoincareMap::coordinate_indices() const { return impl_->local_indices; }
int PoincareMap::num_parameters() const { return impl_->P(); }
const std::vector<std::string>& PoincareMap::parameter_names() const { return impl_->parameter_names; }
const std::vector<int>& PoincareMap::parameter_indices() const { return impl_->parameter_indices; }
const std::vector<int>& PoincareMap::section_moving_parameters() const { return impl_->moving; }
int PoincareMap::section_domain() const { return impl_->domain; }
int PoincareMap::section_guard() const { return impl_->guard; }
const AnalysisSystem& PoincareMap::system() const { return *impl_->system; }
const hzd::ClosedLoop& PoincareMap::closed_loop() const { return *impl_->loop; }
const Eigen::VectorXd& PoincareMap::nominal_parameters() const { return impl_->p_full; }

Eigen::VectorXd PoincareMap::local(const Eigen::VectorXd& x) const {
  if (x.size() != impl_->nx) throw ConfigError("Poincaré map: state has the wrong size");
  return impl_->local(x);
}

Eigen::VectorXd PoincareMap::embed(const Eigen::VectorXd& z, const Eigen::VectorXd& beta_prev) const {
  return impl_->embed(z, beta_prev);
}

Eigen::MatrixXd PoincareMap::embedding_jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& beta_prev) const {
  return impl_->embedding_derivative(x, beta_prev).leftCols(impl_->N());
}

Eigen::MatrixXd PoincareMap::embedding_parameter_jacobian(const Eigen::VectorXd& x,
                                                          const Eigen::VectorXd& beta_prev) const {
  return impl_->embedding_derivative(x, beta_prev).rightCols(impl_->P());
}

Eigen::VectorXd PoincareMap::start_point() const { return impl_->local(impl_->reference); }

PoincareStep PoincareMap::step(const Eigen::VectorXd& z, const Eigen::VectorXd& beta, JacobianMode mode,
                               const Eigen::VectorXd& beta_prev) {
  Impl& I = *impl_;
  if (mode != JacobianMode::central_differences) return I.run(z, beta, mode == JacobianMode::sensitivities, beta_prev);
  PoincareStep out = I.run(z, beta, false, beta_prev);
  if (!out.returned) return out;
  const int N = I.N(), P = I.P();
  const Eigen::VectorXd b = I.beta_or_zero(beta), bp = I.beta_or_zero(beta_prev);
  auto fail = [&](const PoincareStep& s) {
    throw sim::SimulationError("central differences of the Poincaré map: a perturbed step did not return to section " +
                               I.section + " (" + s.message + ")");
  };
  auto column = [&](const Eigen::VectorXd& zp, const Eigen::VectorXd& bpl, const Eigen::VectorXd& bprev) {
    const PoincareStep s = I.run(zp, bpl, false, bprev);
    if (!s.returned || s.events != out.events) fail(s);
    return s.z_next;
  };
  const double rel = I.options.fd_relative_step;
  out.A.resize(N, N);
  for (int k = 0; k < N; ++k) {
    const double h = numerics::fd_step(z[k], rel);
    Eigen::VectorXd zp = z, zm = z;
    zp[k] += h;
    zm[k] -= h;
    out.A.col(k) = (column(zp, b, bp) - column(zm, b, bp)) / (2.0 * h);
  }
  out.B.resize(N, P);
  out.C = Eigen::MatrixXd::Zero(N, P);
  for (int k = 0; k < P; ++k) {
    const double h = numerics::fd_step(b[k], rel);
    Eigen::VectorXd bpl = b, bmi = b;
    bpl[k] += h;
    bmi[k] -= h;
    out.B.col(k) = (column(z, bpl, bp) - column(z, bmi, bp)) / (2.0 * h);
  }
  for (int k : I.moving) {
    const double h = numerics::fd_step(bp[k], rel);
    Eigen::VectorXd bpl = bp, bmi = bp;
    bpl[k] += h;
    bmi[k] -= h;
    out.C.col(k) = (column(z, b, bpl) - column(z, b, bmi)) / (2.0 * h);
  }
  return out;
}

PoincareStep PoincareMap::step_accumulating(const Eigen::VectorXd& z, const Eigen::VectorXd& beta) {
  return impl_->run(z, beta, false, Eigen::VectorXd(), true);
}

bool PoincareMap::has_restricted_map() const { return impl_->restricted; }
const std::vector<std::string>& PoincareMap::restricted_coordinate_names() const { return impl_->restricted_names; }

Eigen::VectorXd PoincareMap::restricted_local(const Eigen::VectorXd& x) const {
  const Impl& I = *impl_;
  if (!I.restricted) throw ConfigError("section " + I.section + " has no restricted map (not a phase level set)");
  const int nf = static_cast<int>(I.zd_free.size());
  Eigen::VectorXd zr(2 * nf + 1);
  for (int k = 0; k < nf; ++k) zr[k] = x[I.zd_free[static_cast<size_t>(k)]];
  zr[nf] = I.loop->constraint_structure(I.hybrid).phase_gradient.dot(x.segment(I.n, I.n));
  for (int k = 0; k < nf; ++k) zr[nf + 1 + k] = x[I.n + I.zd_free[static_cast<size_t>(k)]];
  return zr;
}

Eigen::MatrixXd PoincareMap::restricted_projection() const {
  const Impl& I = *impl_;
  if (!I.restricted) throw ConfigError("section " + I.section + " has no restricted map (not a phase level set)");
  const int nf = static_cast<int>(I.zd_free.size());
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(2 * nf + 1, I.nx);
  for (int k = 0; k < nf; ++k) {
    E(k, I.zd_free[static_cast<size_t>(k)]) = 1.0;
    E(nf + 1 + k, I.n + I.zd_free[static_cast<size_t>(k)]) = 1.0;
  }
  E.block(nf, I.n, 1, I.n) = I.loop->constraint_structure(I.hybrid).phase_gradient.transpose();
  return E;
}

Eigen::VectorXd PoincareMap::restricted_embed(const Eigen::VectorXd& zr) const {
  const Impl& I = *impl_;
  if (!I.restricted) throw ConfigError("section " + I.section + " has no restricted map (not a phase level set)");
  const int nf = static_cast<int>(I.zd_free.size());
  if (zr.size() != 2 * nf + 1) throw ConfigError("restricted map: wrong number of coordinates");
  const auto& coordinates = I.loop->plant().description().coordinates;
  std::vector<std::pair<std::string, double>> free, rates;
  for (int k = 0; k < nf; ++k) {
    const std::string& name = coordinates[static_cast<size_t>(I.zd_free[static_cast<size_t>(k)])].name;
    free.emplace_back(name, zr[k]);
    rates.emplace_back(name, zr[nf + 1 + k]);
  }
  Eigen::VectorXd x = I.loop->state_on_zero_dynamics(I.domain, I.p_full, I.section_theta, zr[nf], free, rates,
                                                     Eigen::VectorXd(I.reference.head(I.n)));
  const auto& layout = I.loop->state_layout();
  x.segment(layout.memory_offset, layout.num_memory) = I.reference.segment(layout.memory_offset, layout.num_memory);
  return x;
}

Eigen::VectorXd reach_section(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                              const std::string& section, int domain, const Eigen::VectorXd& x0,
                              const sim::SimulationOptions& options) {
  const std::string canonical = canonical_section_name(section);
  SectionLocation where = locate_section(*closed_loop, canonical);
  AnalysisSystemOptions so;
  so.phase_section = where.phase_section;
  AnalysisSystem system(closed_loop, p, so);
  if (where.domain == -2) where.domain = resolve_subphase_domain(*closed_loop, where.phase_section->hybrid_domain, 0.5, p);
  const int guard = where.phase_section ? system.phase_section_guard(where.domain) : where.guard;
  sim::SimulationOptions o = options;
  o.sensitivities = false;
  o.record_trajectory = false;
  const sim::SimulationResult r =
      sim::simulate(system, domain, 0.0, x0, Eigen::VectorXd(), 
                    sim::StopCondition::at_event(where.domain, guard, sim::StopCondition::Side::before_reset, 1), o);
  if (r.stop_reason != sim::StopReason::reached_stop_event)
    throw sim::SimulationError("the gait does not reach section " + canonical + " from its initial state: " +
                               (r.terminal_reason.empty() ? r.message : r.terminal_reason));
  return r.final_state;
}

}  // namespace gait::analysis
