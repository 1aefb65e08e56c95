#include "gait/analysis/analysis_system.hpp"

#include <algorithm>
#include <set>

#include "gait/errors.hpp"

namespace gait::analysis {

namespace {

enum class GuardRole { delegated, plant, phase_section };

}  // namespace

struct AnalysisSystem::Impl {
  std::shared_ptr<const hzd::ClosedLoop> loop;
  Eigen::VectorXd base;
  AnalysisSystemOptions options;
  /// Per closed-loop domain: plant-guard index of each closed-loop guard (−1 if not a plant guard).
  std::vector<std::vector<int>> plant_guard_of;
  std::vector<int> section_guard;  ///< per domain: index of the added guard or −1
  int re_origin_point = -1;
  int theta_plus_entry = -1, theta_minus_entry = -1;  ///< of the phase-section domain
  std::vector<int> selected_position;                 ///< per full entry: position in the selection or −1
  int nx_full = 0, nx = 0;                            ///< closed-loop and own state sizes

  Eigen::VectorXd expand(const Eigen::VectorXd& x) const {
    if (nx == nx_full) return x;
    Eigen::VectorXd out = Eigen::VectorXd::Zero(nx_full);
    out.head(nx) = x;
    return out;
  }

  Eigen::VectorXd full(const Eigen::VectorXd& selected) const {
    Eigen::VectorXd p = base;
    for (size_t k = 0; k < options.parameters.size(); ++k)
      p[options.parameters[k]] = selected[static_cast<Eigen::Index>(k)];
    return p;
  }

  bool mismatched() const { return static_cast<bool>(options.true_plant); }

  /// Accelerations and constraint forces of the true plant under the controller's inputs.
  void true_dynamics(int domain, const Eigen::VectorXd& x, const Eigen::VectorXd& p, hzd::ClosedLoopEvaluation& e,
                     Eigen::VectorXd& ddq, Eigen::VectorXd& lambda) const {
    const int n = loop->state_layout().num_coordinates;
    e = loop->evaluate(domain, x, p);
    hzd::AffineDynamics<double> dyn;
    const Eigen::VectorXd q = x.head(n), dq = x.segment(n, n);
    options.true_plant->dynamics(loop->hybrid_domain(domain), q, dq, dyn);
    ddq = dyn.ddq_drift + dyn.ddq_input * e.u_domain;
    lambda = dyn.lambda_drift + dyn.lambda_input * e.u_domain;
  }

  double phase_fraction(int domain, const Eigen::VectorXd& x, const Eigen::VectorXd& p, double* theta_out = nullptr,
                        double* plus = nullptr, double* minus = nullptr) const {
    const int h = loop->hybrid_domain(domain);
    const auto& structure = loop->constraint_structure(h);
    const int n = loop->state_layout().num_coordinates;
    const double theta = structure.phase_gradient.dot(x.head(n)) + structure.phase_offset;
    const auto vcp = loop->constraint_parameters(h, p);
    if (theta_out) *theta_out = theta;
    if (plus) *plus = vcp.theta_plus;
    if (minus) *minus = vcp.theta_minus;
    return (theta - vcp.theta_plus) / (vcp.theta_minus - vcp.theta_plus);
  }
};

AnalysisSystem::AnalysisSystem(std::shared_ptr<const hzd::ClosedLoop> closed_loop, Eigen::VectorXd base_parameters,
                               AnalysisSystemOptions options)
    : impl_(std::make_unique<Impl>()) {
  if (!closed_loop) throw ConfigError("AnalysisSystem: no closed loop");
  Impl& I = *impl_;
  I.loop = std::move(closed_loop);
  I.base = std::move(base_parameters);
  I.options = std::move(options);
  const hzd::ClosedLoop& loop = *I.loop;
  const int np = loop.parameter_layout().size();
  if (I.base.size() != np)
    throw ConfigError("AnalysisSystem: parameter vector has " + std::to_string(I.base.size()) + " entries, the closed loop " +
                      std::to_string(np));
  I.selected_position.assign(static_cast<size_t>(np), -1);
  for (size_t k = 0; k < I.options.parameters.size(); ++k) {
    const int i = I.options.parameters[k];
    if (i < 0 || i >= np) throw ConfigError("AnalysisSystem: parameter index " + std::to_string(i) + " out of range");
    if (I.selected_position[static_cast<size_t>(i)] >= 0)
      throw ConfigError("AnalysisSystem: parameter '" + loop.parameter_layout().entry_name(i) + "' selected twice");
    I.selected_position[static_cast<size_t>(i)] = static_cast<int>(k);
  }
  I.nx_full = loop.state_dim();
  {
    const auto& sl = loop.state_layout();
    // The accumulators are the closed loop's last block (gait/hzd/closed_loop.hpp).
    if (sl.accumulator_offset + sl.num_accumulators != sl.size)
      throw ConfigError("AnalysisSystem: the accumulators are not the last block of the closed-loop state");
    I.nx = I.options.accumulators ? I.nx_full : sl.accumulator_offset;
  }
  const auto& plant = loop.plant();
  if (I.options.true_plant) {
    const auto& tp = *I.options.true_plant;
    bool same = tp.num_coordinates() == plant.num_coordinates() && tp.domains().size() == plant.domains().size();
    for (size_t h = 0; same && h < plant.domains().size(); ++h) {
      const auto& a = plant.domains()[h];
      const auto& b = tp.domains()[h];
      same = a.name == b.name && a.inputs == b.inputs && a.constraints.size() == b.constraints.size() &&
             a.guards.size() == b.guards.size();
      for (size_t g = 0; same && g < a.guards.size(); ++g) same = a.guards[g].name == b.guards[g].name;
    }
    if (!same)
      throw ConfigError("AnalysisSystem: the true plant's coordinates, domains, inputs or guards differ from the controller's plant");
  }
  I.re_origin_point = plant.description().point_index(loop.description().re_origin_point);
  for (int d = 0; d < loop.num_domains(); ++d) {
    const int h = loop.hybrid_domain(d);
    const auto& pd = plant.domains()[static_cast<size_t>(h)];
    std::vector<int> map(static_cast<size_t>(loop.num_guards(d)), -1);
    for (int g = 0; g < loop.num_guards(d); ++g)
      for (size_t k = 0; k < pd.guards.size(); ++k)
        if (pd.guards[k].name == loop.guard_name(d, g)) map[static_cast<size_t>(g)] = static_cast<int>(k);
    I.plant_guard_of.push_back(std::move(map));
  }
  I.section_guard.assign(static_cast<size_t>(loop.num_domains()), -1);
  if (I.options.phase_section) {
    const auto& ps = *I.options.phase_section;
    if (ps.hybrid_domain < 0 || ps.hybrid_domain >= static_cast<int>(plant.domains().size()))
      throw ConfigError("AnalysisSystem: section domain index " + std::to_string(ps.hybrid_domain) + " out of range");
    if (!(ps.phase_fraction > 0.0 && ps.phase_fraction < 1.0))
      throw ConfigError("AnalysisSystem: section phase fraction must lie in (0, 1)");
    for (int d = 0; d < loop.num_domains(); ++d)
      if (loop.hybrid_domain(d) == ps.hybrid_domain) I.section_guard[static_cast<size_t>(d)] = loop.num_guards(d);
    const std::string& dname = plant.domains()[static_cast<size_t>(ps.hybrid_domain)].name;
    I.theta_plus_entry = loop.parameter_layout().entry("theta." + dname + ".plus");
    I.theta_minus_entry = loop.parameter_layout().entry("theta." + dname + ".minus");
  }
}

AnalysisSystem::~AnalysisSystem() = default;

Eigen::VectorXd AnalysisSystem::full_parameters(const Eigen::VectorXd& selected) const {
  if (selected.size() != param_dim())
    throw ConfigError("AnalysisSystem: " + std::to_string(selected.size()) + " parameters given, " +
                      std::to_string(param_dim()) + " expected");
  return impl_->full(selected);
}

Eigen::VectorXd AnalysisSystem::selected_parameters(const Eigen::VectorXd& full) const {
  if (full.size() != impl_->base.size()) throw ConfigError("AnalysisSystem: full parameter vector has the wrong size");
  Eigen::VectorXd s(param_dim());
  for (int k = 0; k < param_dim(); ++k) s[k] = full[impl_->options.parameters[static_cast<size_t>(k)]];
  return s;
}

const Eigen::VectorXd& AnalysisSystem::base_parameters() const { return impl_->base; }
const std::vector<int>& AnalysisSystem::parameter_indices() const { return impl_->options.parameters; }
const hzd::ClosedLoop& AnalysisSystem::closed_loop() const { return *impl_->loop; }
std::shared_ptr<const hzd::ClosedLoop> AnalysisSystem::closed_loop_ptr() const { return impl_->loop; }
const AnalysisSystemOptions& AnalysisSystem::options() const { return impl_->options; }
int AnalysisSystem::phase_section_guard(int domain) const {
  if (domain < 0 || domain >= num_domains()) return -1;
  return impl_->section_guard[static_cast<size_t>(domain)];
}

Eigen::VectorXd AnalysisSystem::reduce(const Eigen::VectorXd& closed_loop_state) const {
  if (closed_loop_state.size() != impl_->nx_full) throw ConfigError("AnalysisSystem::reduce: wrong state size");
  return closed_loop_state.head(impl_->nx);
}

Eigen::VectorXd AnalysisSystem::expand(const Eigen::VectorXd& state) const {
  if (state.size() != impl_->nx) throw ConfigError("AnalysisSystem::expand: wrong state size");
  return impl_->expand(state);
}

int AnalysisSystem::state_dim() const { return impl_->nx; }
int AnalysisSystem::param_dim() const { return static_cast<int>(impl_->options.parameters.size()); }
int AnalysisSystem::num_domains() const { return impl_->loop->num_domains(); }
std::string AnalysisSystem::domain_name(int domain) const { return impl_->loop->domain_name(domain); }

void AnalysisSystem::flow(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                          Eigen::VectorXd& xdot) const {
  const Impl& I = *impl_;
  const Eigen::VectorXd pf = I.full(p);
  const Eigen::VectorXd xf = I.expand(x);
  Eigen::VectorXd out(I.nx_full);
  if (!I.mismatched()) {
    I.loop->flow(domain, t, xf, pf, out);
  } else {
    const auto& layout = I.loop->state_layout();
    const int n = layout.num_coordinates;
    hzd::ClosedLoopEvaluation e;
    Eigen::VectorXd ddq, lambda;
    I.true_dynamics(domain, xf, pf, e, ddq, lambda);
    out.setZero();
    out.head(n) = xf.segment(n, n);
    out.segment(n, n) = ddq;
    out.segment(layout.accumulator_offset, layout.num_accumulators) = e.accumulator_rates;
  }
  xdot = out.head(I.nx);
}

void AnalysisSystem::flow_jacobians(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                    Eigen::MatrixXd& dfdx, Eigen::MatrixXd& dfdp) const {
  const Impl& I = *impl_;
  if (I.mismatched()) {
    // The true plant has no derivative layer here; CVODES's Newton iteration (and the rarely
    // wanted sensitivities) get the central-difference twin.
    const sim::FlowJacobians fd = sim::finite_difference_flow_jacobians(*this, domain, t, x, p);
    dfdx = fd.dfdx;
    dfdp = fd.dfdp;
    return;
  }
  const Eigen::VectorXd pf = I.full(p);
  Eigen::MatrixXd dfdx_full(I.nx_full, I.nx_full), dfdp_full(I.nx_full, pf.size());
  I.loop->flow_jacobians(domain, t, I.expand(x), pf, dfdx_full, dfdp_full);
  dfdx = dfdx_full.topLeftCorner(I.nx, I.nx);
  for (int k = 0; k < param_dim(); ++k)
    dfdp.col(k) = dfdp_full.col(I.options.parameters[static_cast<size_t>(k)]).head(I.nx);
}

int AnalysisSystem::num_guards(int domain) const {
  return impl_->loop->num_guards(domain) + (impl_->section_guard[static_cast<size_t>(domain)] >= 0 ? 1 : 0);
}

std::string AnalysisSystem::guard_name(int domain, int guard) const {
  if (guard == impl_->section_guard[static_cast<size_t>(domain)]) return impl_->options.phase_section->name;
  return impl_->loop->guard_name(domain, guard);
}

void AnalysisSystem::guards(int domain, double t, const Eigen::VectorXd& x_in, const Eigen::VectorXd& p,
                            Eigen::VectorXd& g) const {
  const Impl& I = *impl_;
  const Eigen::VectorXd pf = I.full(p);
  const Eigen::VectorXd x = I.expand(x_in);
  const int nl = I.loop->num_guards(domain);
  Eigen::VectorXd gl(nl);
  I.loop->guards(domain, t, x, pf, gl);
  g.head(nl) = gl;
  const int h = I.loop->hybrid_domain(domain);
  const auto& pd = I.loop->plant().domains()[static_cast<size_t>(h)];
  const auto& map = I.plant_guard_of[static_cast<size_t>(domain)];
  bool need_true = false;
  for (int k = 0; k < nl; ++k) {
    const int pg = map[static_cast<size_t>(k)];
    if (pg < 0) continue;
    const auto& guard = pd.guards[static_cast<size_t>(pg)];
    if (guard.name == I.loop->description().re_origin_guard && guard.kind == hzd::PlantGuard::Kind::point_position &&
        guard.axis == 1)
      g[k] -= I.options.ground_height;
    if (I.mismatched() && guard.kind == hzd::PlantGuard::Kind::constraint_force) need_true = true;
  }
  if (need_true) {
    hzd::ClosedLoopEvaluation e;
    Eigen::VectorXd ddq, lambda;
    I.true_dynamics(domain, x, pf, e, ddq, lambda);
    for (int k = 0; k < nl; ++k) {
      const int pg = map[static_cast<size_t>(k)];
      if (pg < 0) continue;
      const auto& guard = pd.guards[static_cast<size_t>(pg)];
      if (guard.kind == hzd::PlantGuard::Kind::constraint_force) g[k] = lambda[guard.lambda_index] - guard.threshold;
    }
  }
  const int sg = I.section_guard[static_cast<size_t>(domain)];
  if (sg >= 0) g[sg] = I.phase_fraction(domain, x, pf) - I.options.phase_section->phase_fraction;
}

void AnalysisSystem::guard_gradients(int domain, int guard, double t, const Eigen::VectorXd& x_in,
                                     const Eigen::VectorXd& p, Eigen::RowVectorXd& dgdx, Eigen::RowVectorXd& dgdp) const {
  const Impl& I = *impl_;
  const Eigen::VectorXd pf = I.full(p);
  const Eigen::VectorXd x = I.expand(x_in);
  const int sg = I.section_guard[static_cast<size_t>(domain)];
  if (guard == sg) {
    double theta = 0, plus = 0, minus = 0;
    const double s = I.phase_fraction(domain, x, pf, &theta, &plus, &minus);
    const double span = minus - plus;
    const int n = I.loop->state_layout().num_coordinates;
    const auto& structure = I.loop->constraint_structure(I.loop->hybrid_domain(domain));
    dgdx.setZero();
    dgdx.head(n) = structure.phase_gradient.transpose() / span;
    dgdp.setZero();
    const int ip = I.selected_position[static_cast<size_t>(I.theta_plus_entry)];
    const int im = I.selected_position[static_cast<size_t>(I.theta_minus_entry)];
    if (ip >= 0) dgdp[ip] = (s - 1.0) / span;
    if (im >= 0) dgdp[im] = -s / span;
    return;
  }
  const int pg = I.plant_guard_of[static_cast<size_t>(domain)][static_cast<size_t>(guard)];
  // Constraint-force guards (liftoff) by central differences: their value depends on u(x), and
  // ClosedLoop::guard_gradients crashes on them (AutoDiff derivative sizes of the plant layer do
  // not match the guard's x+p directions; reported to the hzd owner).
  if (pg >= 0 &&
      I.loop->plant().domains()[static_cast<size_t>(I.loop->hybrid_domain(domain))].guards[static_cast<size_t>(pg)].kind ==
          hzd::PlantGuard::Kind::constraint_force) {
    const sim::GuardGradients fd = sim::finite_difference_guard_gradients(*this, domain, guard, t, x_in, p);
    dgdx = fd.dgdx;
    dgdp = fd.dgdp;
    return;
  }
  Eigen::RowVectorXd dgdx_full(I.nx_full), dgdp_full(pf.size());
  I.loop->guard_gradients(domain, guard, t, x, pf, dgdx_full, dgdp_full);
  dgdx = dgdx_full.head(I.nx);
  for (int k = 0; k < param_dim(); ++k) dgdp[k] = dgdp_full[I.options.parameters[static_cast<size_t>(k)]];
}

int AnalysisSystem::guard_direction(int domain, int guard) const {
  if (guard == impl_->section_guard[static_cast<size_t>(domain)]) return sim::GuardDirection::rising;
  return impl_->loop->guard_direction(domain, guard);
}

sim::Transition AnalysisSystem::transition(int domain, int guard) const {
  if (guard == impl_->section_guard[static_cast<size_t>(domain)]) return sim::Transition::to(domain);
  return impl_->loop->transition(domain, guard);
}

void AnalysisSystem::reset(int domain, int guard, const Eigen::VectorXd& x_minus_in, const Eigen::VectorXd& p,
                           Eigen::VectorXd& x_plus) const {
  const Impl& I = *impl_;
  if (guard == I.section_guard[static_cast<size_t>(domain)]) {
    x_plus = x_minus_in;
    return;
  }
  const Eigen::VectorXd pf = I.full(p);
  const Eigen::VectorXd x_minus = I.expand(x_minus_in);
  const int pg = I.plant_guard_of[static_cast<size_t>(domain)][static_cast<size_t>(guard)];
  Eigen::VectorXd out(I.nx_full);
  if (!I.mismatched() || pg < 0) {
    I.loop->reset(domain, guard, x_minus, pf, out);
  } else {
    // The closed loop's reset with the true plant's impact: relabelled impact map, horizontal
    // re-origin after the re-origin guard, then the correction memory of the next domain.
    const auto& layout = I.loop->state_layout();
    const int n = layout.num_coordinates;
    const int h = I.loop->hybrid_domain(domain);
    Eigen::VectorXd q_plus, dq_plus;
    I.options.true_plant->reset(h, pg, Eigen::VectorXd(x_minus.head(n)), Eigen::VectorXd(x_minus.segment(n, n)),
                                q_plus, dq_plus);
    out = x_minus;
    if (I.loop->guard_name(domain, guard) == I.loop->description().re_origin_guard) {
      const double shift = I.options.true_plant->point_position(I.re_origin_point, q_plus)[0];
      q_plus[I.loop->description().horizontal_index] -= shift;
      out[layout.memory_step_length] = shift;
    }
    out.head(n) = q_plus;
    out.segment(n, n) = dq_plus;
    I.loop->set_correction_memory(I.loop->transition(domain, guard).next_domain, out, pf);
  }
  x_plus = out.head(I.nx);
}

void AnalysisSystem::reset_jacobians(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                                     Eigen::MatrixXd& dx_plus_dx, Eigen::MatrixXd& dx_plus_dp) const {
  const Impl& I = *impl_;
  if (guard == I.section_guard[static_cast<size_t>(domain)]) {
    dx_plus_dx.setIdentity();
    dx_plus_dp.setZero();
    return;
  }
  if (I.mismatched()) {
    const sim::ResetJacobians fd = sim::finite_difference_reset_jacobians(*this, domain, guard, x_minus, p);
    dx_plus_dx = fd.dx_plus_dx;
    dx_plus_dp = fd.dx_plus_dp;
    return;
  }
  const Eigen::VectorXd pf = I.full(p);
  Eigen::MatrixXd dxx_full(I.nx_full, I.nx_full), dxp_full(I.nx_full, pf.size());
  I.loop->reset_jacobians(domain, guard, I.expand(x_minus), pf, dxx_full, dxp_full);
  dx_plus_dx = dxx_full.topLeftCorner(I.nx, I.nx);
  for (int k = 0; k < param_dim(); ++k)
    dx_plus_dp.col(k) = dxp_full.col(I.options.parameters[static_cast<size_t>(k)]).head(I.nx);
}

std::vector<std::string> AnalysisSystem::output_names(int domain) const { return impl_->loop->output_names(domain); }

void AnalysisSystem::outputs(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                             Eigen::VectorXd& y) const {
  impl_->loop->outputs(domain, t, impl_->expand(x), impl_->full(p), y);
}

int vertical_coordinate(const hzd::HybridPlant& plant, const Eigen::VectorXd& q) {
  const int n = plant.num_coordinates();
  const int points = static_cast<int>(plant.description().points.size());
  for (int k = 0; k < n; ++k) {
    bool vertical = points > 0;
    for (int pt = 0; pt < points && vertical; ++pt) {
      const Eigen::Matrix<double, 2, Eigen::Dynamic> J = plant.point_jacobian(pt, q);
      vertical = std::abs(J(0, k)) < 1e-12 && std::abs(J(1, k) - 1.0) < 1e-12;
    }
    if (vertical) return k;
  }
  return -1;
}

}  // namespace gait::analysis
