#include "gait/analysis/periodic_orbit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "gait/errors.hpp"
#include "gait/numerics/finite_difference.hpp"

namespace gait::analysis {

stability::FixedPointOptions OrbitOptions::default_newton_options() {
  stability::FixedPointOptions o;
  o.tolerance = 1e-9;
  o.max_iterations = 20;
  o.min_step = 1.0 / 1024;  // below that the line search only chases the map's integration noise
  o.jacobian_source = stability::JacobianSource::provided;
  o.jacobian_at_solution = false;  // the analysis evaluates the Jacobian at z* itself
  return o;
}

double relative_difference(const Eigen::MatrixXd& sensitivity, const Eigen::MatrixXd& finite_difference) {
  if (finite_difference.size() == 0 || sensitivity.size() == 0) return 0.0;
  const double scale = finite_difference.cwiseAbs().maxCoeff();
  if (scale == 0.0) return (sensitivity - finite_difference).cwiseAbs().maxCoeff();
  return (sensitivity - finite_difference).cwiseAbs().maxCoeff() / scale;
}

namespace {

CheckedJacobian checked(const Eigen::MatrixXd& sensitivity, const Eigen::MatrixXd& fd) {
  CheckedJacobian c;
  c.sensitivity = sensitivity;
  c.finite_difference = fd;
  if (fd.size() > 0 && sensitivity.size() > 0) {
    c.relative_difference = relative_difference(sensitivity, fd);
    c.entrywise_relative_difference = numerics::max_relative_error(sensitivity, fd, 1e-4);
  }
  return c;
}

stability::FixedPointReport newton(PoincareMap& map, const Eigen::VectorXd& z0, const stability::FixedPointOptions& o) {
  const int N = map.dimension();
  stability::FixedPointMap f = [&map, N](const Eigen::VectorXd& z, Eigen::VectorXd& value, Eigen::MatrixXd* jacobian) {
    const PoincareStep s = map.step(z, {}, jacobian ? JacobianMode::sensitivities : JacobianMode::none);
    if (!s.returned) {
      // A fall is not a point of the map: NaN makes the line search back off (and is reported
      // as non_finite_map at the start).
      value = Eigen::VectorXd::Constant(N, std::numeric_limits<double>::quiet_NaN());
      if (jacobian) *jacobian = Eigen::MatrixXd::Identity(N, N);
      return;
    }
    value = s.z_next;
    if (jacobian) *jacobian = s.A;
  };
  return stability::find_fixed_point(f, z0, o);
}

}  // namespace

PeriodicOrbit find_periodic_orbit(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                                  const std::string& section, const Eigen::VectorXd& reference,
                                  const OrbitOptions& options) {
  PeriodicOrbit orbit;
  PoincareMapOptions map_options = options.map;
  Eigen::VectorXd ref = reference;
  const auto& layout = closed_loop->state_layout();
  std::shared_ptr<PoincareMap> map;
  PoincareStep at_solution;
  double scale = 1.0;
  if (options.settle_steps > 0) {
    PoincareMapOptions coarse = map_options;
    coarse.simulation.rel_tol = options.settle_rel_tol;
    coarse.simulation.abs_tol = 0.1 * options.settle_rel_tol;
    PoincareMap settle(closed_loop, p, section, ref, coarse);
    Eigen::VectorXd z = settle.start_point();
    for (int k = 0; k < options.settle_steps; ++k) {
      const PoincareStep s = settle.step(z);
      if (!s.returned) break;
      orbit.settle_steps = k + 1;
      orbit.settle_change =
          ((s.z_next - z).cwiseAbs().array() / z.cwiseAbs().cwiseMax(1.0).array()).maxCoeff();
      z = s.z_next;
      if (orbit.settle_change < options.settle_tolerance) break;
    }
    ref = settle.embed(z);
  }
  for (int round = 0; round < 3; ++round) {
    map = std::make_shared<PoincareMap>(closed_loop, p, section, ref, map_options);
    const Eigen::VectorXd z0 = map->start_point();
    // The map's integration noise grows with the size of the state (MABEL's motor angles are ~20
    // rad): tolerances are relative to max(1, ‖z‖₂).
    scale = std::max(1.0, z0.norm());
    stability::FixedPointOptions newton_options = options.newton;
    newton_options.tolerance *= scale;
    const stability::FixedPointReport report = newton(*map, z0, newton_options);
    orbit.newton_runs.push_back(report);
    orbit.newton = report;
    const bool at_noise_floor = (report.status == stability::FixedPointStatus::no_decrease ||
                                 report.status == stability::FixedPointStatus::iterations_exhausted) &&
                                report.residual_norm <= options.noise_floor * scale;
    if (!report.converged() && !at_noise_floor) break;
    at_solution = map->step(report.x, {}, JacobianMode::sensitivities);
    if (!at_solution.returned) break;
    // Live memory entries not yet among the coordinates.
    std::vector<std::string> live;
    const double scale = std::max(at_solution.A.cwiseAbs().maxCoeff(), 1e-300);
    for (int j = layout.memory_offset; j < layout.memory_offset + layout.num_memory; ++j) {
      const std::string& name = layout.names[static_cast<size_t>(j)];
      if (std::find(map_options.memory_coordinates.begin(), map_options.memory_coordinates.end(), name) !=
          map_options.memory_coordinates.end())
        continue;
      double influence = 0.0;
      for (int k : map->coordinate_indices()) influence = std::max(influence, std::abs(at_solution.state_jacobian(k, j)));
      if (influence > options.live_memory_tolerance * scale) live.push_back(name);
    }
    if (live.empty()) break;
    for (auto& name : live) map_options.memory_coordinates.push_back(name);
    ref = map->embed(report.x);
  }
  orbit.map = map;
  orbit.section = map->section();
  orbit.coordinate_names = map->coordinate_names();
  orbit.memory_coordinates = map_options.memory_coordinates;
  orbit.parameter_names = map->parameter_names();
  orbit.section_moving_parameters = map->section_moving_parameters();
  orbit.converged = (orbit.newton.converged() || orbit.newton.residual_norm <= options.noise_floor * scale) &&
                    at_solution.returned && at_solution.z_next.size() == orbit.newton.x.size();
  orbit.fixed_point = orbit.newton.x;
  if (!orbit.converged) return orbit;

  const Eigen::VectorXd& z = orbit.fixed_point;
  orbit.state = at_solution.x_start;
  orbit.state_next = at_solution.x_next;
  orbit.fixed_point_residual = (at_solution.z_next - z).cwiseAbs().maxCoeff();
  orbit.period = at_solution.return_time;
  orbit.step_length = at_solution.x_next[layout.memory_step_length];
  orbit.speed = orbit.period > 0 ? orbit.step_length / orbit.period : 0.0;
  {
    const PoincareStep with_integrals = map->step_accumulating(z);
    if (with_integrals.returned && orbit.step_length != 0.0)
      orbit.effort_per_length = with_integrals.x_next[layout.acc_effort] / orbit.step_length;
  }

  PoincareStep fd;
  if (options.finite_differences) fd = map->step(z, {}, JacobianMode::central_differences);
  orbit.A = checked(at_solution.A, fd.A);
  orbit.B = checked(at_solution.B, fd.B);
  orbit.C = checked(at_solution.C, fd.C);
  orbit.eigen = stability::eigenvalue_report(at_solution.A);

  if (options.restricted_map && map->has_restricted_map()) {
    RestrictedMap rm;
    rm.coordinate_names = map->restricted_coordinate_names();
    const Eigen::VectorXd zr = map->restricted_local(orbit.state);
    rm.fixed_point = zr;
    const hzd::ClosedLoop& loop = *closed_loop;
    rm.off_manifold = loop.evaluate(map->section_domain(), orbit.state, p).nominal_error.norm();
    const int Nr = static_cast<int>(zr.size());
    // ∂x/∂z_r by central differences of the (Newton) embedding; the map itself by sensitivities.
    auto embed_local = [&](const Eigen::VectorXd& v, Eigen::VectorXd& out) { out = map->local(map->restricted_embed(v)); };
    const Eigen::MatrixXd Tr_local =
        numerics::central_difference_jacobian(embed_local, zr, map->dimension(), options.restricted_embedding_step);
    // Chain through the local map: z_r' = E_r x(z'), z' = P(z); ∂z_r'/∂z' from the embedding too.
    const Eigen::MatrixXd Er = map->restricted_projection();
    const Eigen::MatrixXd T_next = map->embedding_jacobian(orbit.state_next);
    const Eigen::MatrixXd sensitivity = Er * T_next * at_solution.A * Tr_local;
    Eigen::MatrixXd fd_r;
    if (options.finite_differences) {
      fd_r.resize(Nr, Nr);
      for (int k = 0; k < Nr; ++k) {
        const double h = numerics::fd_step(zr[k], map_options.fd_relative_step);
        Eigen::VectorXd plus = zr, minus = zr;
        plus[k] += h;
        minus[k] -= h;
        const PoincareStep sp = map->step(map->local(map->restricted_embed(plus)));
        const PoincareStep sm = map->step(map->local(map->restricted_embed(minus)));
        if (!sp.returned || !sm.returned)
          throw sim::SimulationError("restricted map: a perturbed step did not return to the section");
        fd_r.col(k) = (map->restricted_local(sp.x_next) - map->restricted_local(sm.x_next)) / (2.0 * h);
      }
    }
    rm.jacobian = checked(sensitivity, fd_r);
    rm.eigen = stability::eigenvalue_report(sensitivity);
    orbit.restricted = rm;
  }
  return orbit;
}

TunedGait tune_periodic_orbit(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                              const std::string& section, const Eigen::VectorXd& reference,
                              const std::string& parameter, const std::string& coordinate, double target,
                              const OrbitOptions& options) {
  PoincareMapOptions map_options = options.map;
  map_options.parameters = {parameter};
  PoincareMap map(closed_loop, p, section, reference, map_options);
  const auto& names = map.coordinate_names();
  const auto it = std::find(names.begin(), names.end(), coordinate);
  if (it == names.end()) throw ConfigError("tune: '" + coordinate + "' is not a local coordinate of section " + map.section());
  const int c = static_cast<int>(it - names.begin());
  const int N = map.dimension();
  // Q(z, δπ) = (P(z; π₀ + δπ), δπ + z_c − target): its fixed points are the tuned orbits.
  stability::FixedPointMap q = [&](const Eigen::VectorXd& w, Eigen::VectorXd& value, Eigen::MatrixXd* jacobian) {
    const Eigen::VectorXd z = w.head(N);
    const Eigen::VectorXd dpi = w.tail(1);
    const PoincareStep s = map.step(z, dpi, jacobian ? JacobianMode::sensitivities : JacobianMode::none);
    value.resize(N + 1);
    if (!s.returned) {
      value.setConstant(std::numeric_limits<double>::quiet_NaN());
      if (jacobian) *jacobian = Eigen::MatrixXd::Identity(N + 1, N + 1);
      return;
    }
    value.head(N) = s.z_next;
    value[N] = dpi[0] + z[c] - target;
    if (jacobian) {
      jacobian->setZero(N + 1, N + 1);
      jacobian->topLeftCorner(N, N) = s.A;
      jacobian->topRightCorner(N, 1) = s.B;
      (*jacobian)(N, c) = 1.0;
      (*jacobian)(N, N) = 1.0;
    }
  };
  Eigen::VectorXd w0(N + 1);
  w0.head(N) = map.start_point();
  w0[c] = target;
  w0[N] = 0.0;
  TunedGait out;
  out.newton = stability::find_fixed_point(q, w0, options.newton);
  out.parameters = p;
  out.parameter_change = out.newton.x[N];
  out.parameters[closed_loop->parameter_layout().entry(parameter)] += out.parameter_change;
  return out;
}

}  // namespace gait::analysis
