#include "gait/numerics/finite_difference.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::sim {

namespace {

// Runs after which exact sensitivities exist; finite differences accept the same ones.
bool has_step_map(StopReason reason) {
  return reason != StopReason::integrator_failure && reason != StopReason::grazing_event;
}

std::string describe(const SimulationResult& r) {
  std::string text = to_string(r.stop_reason) + " after " + std::to_string(r.num_events) + " events in domain " +
                     std::to_string(r.final_domain);
  if (!r.message.empty()) text += " (" + r.message + ")";
  return text;
}

SimulationOptions without_sensitivities(const SimulationOptions& options) {
  SimulationOptions plain = options;
  plain.sensitivities = false;
  plain.record_trajectory = false;
  plain.record_events = false;
  return plain;
}

// Central differences of (xf, tf) over z = (x0, p); every perturbed run must end like the nominal one.
StepJacobians central_differences(Simulator& simulator, const SimulationResult& nominal, int initial_domain,
                                  double t0, const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                                  const StopCondition& stop, double relative_step) {
  if (!(relative_step > 0.0)) throw ConfigError("finite-difference relative step must be positive");
  const Eigen::Index n = x0.size();
  const Eigen::Index np = p.size();
  Eigen::VectorXd z(n + np);
  z << x0, p;
  const auto final_state_and_time = [&](const Eigen::VectorXd& zs, Eigen::VectorXd& out) {
    const SimulationResult r = simulator.run(initial_domain, t0, zs.head(n), zs.tail(np), stop);
    if (r.stop_reason != nominal.stop_reason || r.num_events != nominal.num_events ||
        r.final_domain != nominal.final_domain)
      throw SimulationError("finite-difference step Jacobians: a perturbed run ended by " + describe(r) +
                            " but the nominal one by " + describe(nominal) +
                            "; the step map is not smooth at this step size");
    out.head(n) = r.final_state;
    out[n] = r.final_time;
  };
  const Eigen::MatrixXd jacobian =
      numerics::central_difference_jacobian(final_state_and_time, z, n + 1, relative_step);

  StepJacobians out;
  out.dxf_dx0 = jacobian.topLeftCorner(n, n);
  out.dxf_dp = jacobian.topRightCorner(n, np);
  out.dtf_dx0 = jacobian.bottomLeftCorner(1, n);
  out.dtf_dp = jacobian.bottomRightCorner(1, np);
  return out;
}

}  // namespace

StepJacobians finite_difference_step_jacobians(const HybridSystem& system, int initial_domain, double t0,
                                               const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                                               const StopCondition& stop, const SimulationOptions& options,
                                               double relative_step) {
  Simulator simulator(system, without_sensitivities(options));
  const SimulationResult nominal = simulator.run(initial_domain, t0, x0, p, stop);
  if (!has_step_map(nominal.stop_reason))
    throw SimulationError("finite-difference step Jacobians: the nominal run ended by " + describe(nominal));
  return central_differences(simulator, nominal, initial_domain, t0, x0, p, stop, relative_step);
}

StepJacobians step_jacobians(const HybridSystem& system, int initial_domain, double t0, const Eigen::VectorXd& x0,
                             const Eigen::VectorXd& p, const StopCondition& stop, const SimulationOptions& options,
                             JacobianMethod method, double fd_relative_step) {
  if (method == JacobianMethod::central_differences) {
    Simulator simulator(system, without_sensitivities(options));
    const SimulationResult nominal = simulator.run(initial_domain, t0, x0, p, stop);
    if (!nominal.reached_stop())
      throw SimulationError("step Jacobians: the run did not reach its stop condition: " + describe(nominal));
    return central_differences(simulator, nominal, initial_domain, t0, x0, p, stop, fd_relative_step);
  }
  SimulationOptions exact = without_sensitivities(options);
  exact.sensitivities = true;
  const SimulationResult result = simulate(system, initial_domain, t0, x0, p, stop, exact);
  if (!result.reached_stop() || !result.jacobians)
    throw SimulationError("step Jacobians: the run did not reach its stop condition: " + describe(result));
  return *result.jacobians;
}

}  // namespace gait::sim
