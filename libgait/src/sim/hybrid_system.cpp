#include "gait/sim/hybrid_system.hpp"

#include "gait/numerics/finite_difference.hpp"

namespace gait::sim {

using Eigen::VectorXd;

FlowJacobians finite_difference_flow_jacobians(const HybridSystem& system, int domain, double t,
                                               const VectorXd& x, const VectorXd& p, double relative_step) {
  const Eigen::Index n = system.state_dim();
  FlowJacobians out;
  out.dfdx = numerics::central_difference_jacobian(
      [&](const VectorXd& xs, VectorXd& f) { system.flow(domain, t, xs, p, f); }, x, n, relative_step);
  out.dfdp = numerics::central_difference_jacobian(
      [&](const VectorXd& ps, VectorXd& f) { system.flow(domain, t, x, ps, f); }, p, n, relative_step);
  return out;
}

GuardGradients finite_difference_guard_gradients(const HybridSystem& system, int domain, int guard, double t,
                                                 const VectorXd& x, const VectorXd& p, double relative_step) {
  VectorXd all(system.num_guards(domain));
  auto one_guard = [&](double ts, const VectorXd& xs, const VectorXd& ps, VectorXd& g) {
    system.guards(domain, ts, xs, ps, all);
    g.resize(1);
    g[0] = all[guard];
  };
  GuardGradients out;
  out.dgdx = numerics::central_difference_jacobian(
                 [&](const VectorXd& xs, VectorXd& g) { one_guard(t, xs, p, g); }, x, 1, relative_step)
                 .row(0);
  out.dgdp = numerics::central_difference_jacobian(
                 [&](const VectorXd& ps, VectorXd& g) { one_guard(t, x, ps, g); }, p, 1, relative_step)
                 .row(0);
  const VectorXd time = VectorXd::Constant(1, t);
  out.dgdt = numerics::central_difference_jacobian(
      [&](const VectorXd& ts, VectorXd& g) { one_guard(ts[0], x, p, g); }, time, 1, relative_step)(0, 0);
  return out;
}

ResetJacobians finite_difference_reset_jacobians(const HybridSystem& system, int domain, int guard,
                                                 const VectorXd& x_minus, const VectorXd& p, double relative_step) {
  const Eigen::Index n = system.state_dim();
  ResetJacobians out;
  out.dx_plus_dx = numerics::central_difference_jacobian(
      [&](const VectorXd& xs, VectorXd& xp) { system.reset(domain, guard, xs, p, xp); }, x_minus, n, relative_step);
  out.dx_plus_dp = numerics::central_difference_jacobian(
      [&](const VectorXd& ps, VectorXd& xp) { system.reset(domain, guard, x_minus, ps, xp); }, p, n, relative_step);
  return out;
}

}  // namespace gait::sim
