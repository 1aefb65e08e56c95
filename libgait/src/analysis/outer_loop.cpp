#include "gait/analysis/outer_loop.hpp"

#include <algorithm>
#include <cmath>

#include "gait/errors.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::analysis {

namespace {

std::string full_beta_name(const std::string& name) { return name.rfind("beta.", 0) == 0 ? name : "beta." + name; }

}  // namespace

Eigen::VectorXd EventLqr::feedback(const Eigen::VectorXd& xi) const {
  Eigen::VectorXd beta = K * xi;
  for (Eigen::Index i = 0; i < beta.size(); ++i) beta[i] = std::clamp(beta[i], lower[i], upper[i]);
  return beta;
}

namespace {

EventLqr skeleton(const PeriodicOrbit& orbit, const std::vector<std::string>& wanted) {
  if (!orbit.converged) throw Error(ExitCode::failure, "Γ^β: the periodic orbit did not converge");
  EventLqr d;
  const auto& names = orbit.parameter_names;
  if (wanted.empty()) {
    for (size_t k = 0; k < names.size(); ++k) d.parameter_positions.push_back(static_cast<int>(k));
  } else {
    for (const auto& w : wanted) {
      const auto it = std::find(names.begin(), names.end(), full_beta_name(w));
      if (it == names.end()) {
        std::string known;
        for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
        throw ConfigError("Γ^β: unknown event parameter '" + w + "' (known: " + known + ")");
      }
      d.parameter_positions.push_back(static_cast<int>(it - names.begin()));
    }
  }
  for (int pos : d.parameter_positions) d.parameter_names.push_back(names[static_cast<size_t>(pos)]);
  for (size_t k = 0; k < d.parameter_positions.size(); ++k)
    if (std::find(orbit.section_moving_parameters.begin(), orbit.section_moving_parameters.end(),
                  d.parameter_positions[k]) != orbit.section_moving_parameters.end())
      d.remembered.push_back(static_cast<int>(k));
  d.state_names = orbit.coordinate_names;
  for (int r : d.remembered) {
    std::string n = d.parameter_names[static_cast<size_t>(r)];
    if (n.rfind("beta.", 0) == 0) n = n.substr(5);
    d.state_names.push_back("beta_prev." + n);
  }
  const int N = static_cast<int>(orbit.coordinate_names.size());
  const int P = static_cast<int>(d.parameter_positions.size());
  const int M = static_cast<int>(d.remembered.size());
  d.A = Eigen::MatrixXd::Zero(N + M, N + M);
  d.B = Eigen::MatrixXd::Zero(N + M, P);
  d.A.topLeftCorner(N, N) = orbit.A.sensitivity;
  for (int k = 0; k < P; ++k) d.B.block(0, k, N, 1) = orbit.B.sensitivity.col(d.parameter_positions[static_cast<size_t>(k)]);
  for (int m = 0; m < M; ++m) {
    const int pos = d.parameter_positions[static_cast<size_t>(d.remembered[static_cast<size_t>(m)])];
    d.A.block(0, N + m, N, 1) = orbit.C.sensitivity.col(pos);
    d.B(N + m, d.remembered[static_cast<size_t>(m)]) = 1.0;
  }
  d.lower = Eigen::VectorXd::Constant(P, -std::numeric_limits<double>::infinity());
  d.upper = Eigen::VectorXd::Constant(P, std::numeric_limits<double>::infinity());
  d.open_loop = stability::eigenvalue_report(d.A);
  return d;
}

void set_limits(EventLqr& d, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  const Eigen::Index P = static_cast<Eigen::Index>(d.parameter_names.size());
  if (lower.size() != 0) {
    if (lower.size() != P) throw ConfigError("Γ^β: " + std::to_string(lower.size()) + " lower limits for " + std::to_string(P) + " parameters");
    d.lower = lower;
  }
  if (upper.size() != 0) {
    if (upper.size() != P) throw ConfigError("Γ^β: " + std::to_string(upper.size()) + " upper limits for " + std::to_string(P) + " parameters");
    d.upper = upper;
  }
  for (Eigen::Index i = 0; i < P; ++i)
    if (!(d.lower[i] <= 0.0 && 0.0 <= d.upper[i]))
      throw ConfigError("Γ^β: the saturation of " + d.parameter_names[static_cast<size_t>(i)] + " must contain 0");
}

}  // namespace

EventLqr design_event_lqr(const PeriodicOrbit& orbit, const EventLqrSettings& settings) {
  EventLqr d = skeleton(orbit, settings.parameters);
  const Eigen::Index Nx = d.A.rows(), P = d.B.cols();
  const Eigen::Index N = static_cast<Eigen::Index>(orbit.coordinate_names.size());
  if (settings.Q.size() == 0) {
    d.Q = Eigen::MatrixXd::Zero(Nx, Nx);
    d.Q.topLeftCorner(N, N).setIdentity();
  } else {
    if (settings.Q.rows() != Nx || settings.Q.cols() != Nx)
      throw ConfigError("Γ^β: Q must be " + std::to_string(Nx) + " × " + std::to_string(Nx) + " (states: local coordinates" +
                        (Nx > N ? " and remembered β" : "") + ")");
    d.Q = settings.Q;
  }
  if (settings.R.size() == 0) {
    d.R = Eigen::MatrixXd::Identity(P, P);
  } else {
    if (settings.R.rows() != P || settings.R.cols() != P)
      throw ConfigError("Γ^β: R must be " + std::to_string(P) + " × " + std::to_string(P));
    d.R = settings.R;
  }
  set_limits(d, settings.lower, settings.upper);
  d.dare = stability::solve_dare(d.A, d.B, d.Q, d.R);
  d.twin = stability::solve_dare_by_iteration(d.A, d.B, d.Q, d.R);
  d.K = d.dare.K;
  const double scale = std::max(d.K.cwiseAbs().maxCoeff(), 1e-300);
  d.gain_difference = (d.K - d.twin.K).cwiseAbs().maxCoeff() / scale;
  d.closed_loop = stability::eigenvalue_report(d.A + d.B * d.K);
  return d;
}

EventLqr event_lqr_from_gain(const PeriodicOrbit& orbit, const std::vector<std::string>& state_names,
                             const std::vector<std::string>& parameter_names, const Eigen::MatrixXd& gain,
                             const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  EventLqr d = skeleton(orbit, parameter_names);
  if (state_names != d.state_names) {
    std::string expected, got;
    for (const auto& n : d.state_names) expected += (expected.empty() ? "" : ", ") + n;
    for (const auto& n : state_names) got += (got.empty() ? "" : ", ") + n;
    throw DataError("stored Γ^β gain: its states (" + got + ") are not those of the orbit (" + expected + ")");
  }
  if (gain.rows() != d.B.cols() || gain.cols() != d.A.rows())
    throw DataError("stored Γ^β gain has the wrong shape");
  d.K = gain;
  set_limits(d, lower, upper);
  d.closed_loop = stability::eigenvalue_report(d.A + d.B * d.K);
  return d;
}

GammaTerm::Side parse_gamma_side(const std::string& text) {
  if (text == "both") return GammaTerm::Side::both;
  if (text == "positive") return GammaTerm::Side::positive;
  if (text == "negative") return GammaTerm::Side::negative;
  throw ConfigError("Γ^γ: side '" + text + "' is not both, positive or negative");
}

Eigen::VectorXd GammaController::measure(const Eigen::VectorXd& x) const {
  const Eigen::Index n = position_coefficients.empty() ? 0 : position_coefficients.front().size();
  Eigen::VectorXd m(static_cast<Eigen::Index>(law.terms.size()));
  for (size_t j = 0; j < law.terms.size(); ++j)
    m[static_cast<Eigen::Index>(j)] =
        position_coefficients[j].dot(x.head(n)) + rate_coefficients[j].dot(x.segment(n, n)) + offsets[j];
  return m;
}

Eigen::VectorXd GammaController::update(const Eigen::VectorXd& x_post_impact) const {
  const Eigen::VectorXd m = measure(x_post_impact);
  Eigen::VectorXd gamma(m.size());
  for (size_t j = 0; j < law.terms.size(); ++j) {
    const auto& t = law.terms[j];
    double e = m[static_cast<Eigen::Index>(j)] - nominal[static_cast<Eigen::Index>(j)];
    if (!linearised) {
      if (t.side == GammaTerm::Side::positive) e = std::max(e, 0.0);
      if (t.side == GammaTerm::Side::negative) e = std::min(e, 0.0);
    }
    gamma[static_cast<Eigen::Index>(j)] = std::clamp(t.gain * e, t.lower, t.upper);
  }
  return gamma;
}

void GammaController::apply(const Eigen::VectorXd& gamma, Eigen::VectorXd& p) const {
  for (size_t j = 0; j < targets.size(); ++j)
    for (int i : targets[j]) p[i] += gamma[static_cast<Eigen::Index>(j)];
}

GammaController make_gamma_controller(const PeriodicOrbit& orbit, const GammaLaw& law) {
  if (!orbit.converged || !orbit.map) throw Error(ExitCode::failure, "Γ^γ: the periodic orbit did not converge");
  const PoincareMap& map = *orbit.map;
  const hzd::ClosedLoop& loop = map.closed_loop();
  const auto& robot = loop.plant().description();
  const int n = robot.num_coordinates();
  GammaController g;
  g.law = law;
  auto combination = [&](const std::string& name, const std::string& term) {
    robot::LinearCombination c{Eigen::VectorXd::Zero(n), 0.0};
    const int i = robot.coordinate_index(name);
    if (i >= 0) {
      c.coefficients[i] = 1.0;
      return c;
    }
    const auto it = robot.defined_coordinates.find(name);
    if (it == robot.defined_coordinates.end())
      throw ConfigError("Γ^γ term '" + term + "': unknown coordinate '" + name + "'");
    return it->second;
  };
  for (const auto& t : law.terms) {
    const bool rate = t.measurement.rfind("dq.", 0) == 0;
    const bool position = t.measurement.rfind("q.", 0) == 0;
    if (!rate && !position)
      throw ConfigError("Γ^γ term '" + t.name + "': measurement '" + t.measurement + "' must be q.<coordinate> or dq.<coordinate>");
    const auto c = combination(t.measurement.substr(rate ? 3 : 2), t.name);
    g.position_coefficients.push_back(position ? c.coefficients : Eigen::VectorXd::Zero(n));
    g.rate_coefficients.push_back(rate ? c.coefficients : Eigen::VectorXd::Zero(n));
    g.offsets.push_back(position ? c.offset : 0.0);
    std::vector<int> idx;
    for (const auto& name : t.targets) {
      const auto e = loop.parameter_layout().find_entry(name);
      if (!e) throw ConfigError("Γ^γ term '" + t.name + "': unknown parameter entry '" + name + "'");
      idx.push_back(*e);
    }
    if (idx.empty()) throw ConfigError("Γ^γ term '" + t.name + "' has no targets");
    g.targets.push_back(idx);
    if (!(t.lower <= 0.0 && 0.0 <= t.upper)) throw ConfigError("Γ^γ term '" + t.name + "': the saturation must contain 0");
  }
  // m* on the orbit: the post-impact state of its touchdown.
  const std::string& td = loop.description().re_origin_guard;
  const AnalysisSystem& sys = map.system();
  const Eigen::VectorXd sel = sys.selected_parameters(map.nominal_parameters());
  Eigen::VectorXd x_minus = sys.reduce(orbit.state);
  int domain = map.section_domain(), guard = map.section_guard();
  if (sys.guard_name(domain, guard) != td) {
    Eigen::VectorXd x_plus(sys.state_dim());
    sys.reset(domain, guard, x_minus, sel, x_plus);
    int td_domain = -1, td_guard = -1;
    for (int d = 0; d < sys.num_domains() && td_domain < 0; ++d)
      for (int k = 0; k < sys.num_guards(d); ++k)
        if (sys.guard_name(d, k) == td) {
          td_domain = d;
          td_guard = k;
        }
    sim::SimulationOptions o = PoincareMapOptions::default_simulation_options();
    const auto r = sim::simulate(sys, sys.transition(domain, guard).next_domain, 0.0, x_plus, sel,
                                 sim::StopCondition::at_event(td_domain, td_guard, sim::StopCondition::Side::before_reset), o);
    if (r.stop_reason != sim::StopReason::reached_stop_event)
      throw sim::SimulationError("Γ^γ: the orbit does not reach touchdown from its fixed point");
    x_minus = r.final_state;
    domain = td_domain;
    guard = td_guard;
  }
  Eigen::VectorXd x_post(sys.state_dim());
  sys.reset(domain, guard, x_minus, sel, x_post);
  g.nominal = g.measure(sys.expand(x_post));
  return g;
}

}  // namespace gait::analysis
