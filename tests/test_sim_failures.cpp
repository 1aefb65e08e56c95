// How a simulation ends when it does not end as asked: terminal guards (falls), integrator
// failures, safety limits, grazing events, exceptions from the model, bad options. All but the
// last two are results, never exceptions.
#include <gtest/gtest.h>

#include <cmath>

#include "gait/errors.hpp"
#include "gait/sim/simulate.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::RowVectorXd;
using Eigen::Vector2d;
using Eigen::VectorXd;
using gait::sim::GuardDirection;
using gait::sim::HybridSystem;
using gait::sim::SimulationOptions;
using gait::sim::StopCondition;
using gait::sim::StopReason;
using gait::sim::Transition;

// A point mass falling under gravity p = (g, h_floor); reaching the floor is a fall (terminal).
// A second guard, v = 0 falling (the apex), is an ordinary identity-reset event.
class FallingMass : public HybridSystem {
 public:
  int state_dim() const override { return 2; }
  int param_dim() const override { return 2; }
  int num_domains() const override { return 1; }
  void flow(int, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    xdot << x[1], -p[0];
  }
  void flow_jacobians(int, double, const VectorXd&, const VectorXd&, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx << 0, 1, 0, 0;
    dfdp << 0, 0, -1, 0;
  }
  int num_guards(int) const override { return 2; }
  std::string guard_name(int, int guard) const override { return guard == 0 ? "floor" : "apex"; }
  void guards(int, double, const VectorXd& x, const VectorXd& p, VectorXd& g) const override {
    g << x[0] - p[1], x[1];
  }
  void guard_gradients(int, int guard, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    if (guard == 0) {
      dgdx << 1, 0;
      dgdp << 0, -1;
    } else {
      dgdx << 0, 1;
      dgdp << 0, 0;
    }
  }
  int guard_direction(int, int) const override { return GuardDirection::falling; }
  Transition transition(int, int guard) const override {
    return guard == 0 ? Transition::terminal("fall: the mass reached the floor") : Transition::to(0);
  }
  void reset(int, int, const VectorXd& x, const VectorXd&, VectorXd& x_plus) const override { x_plus = x; }
  void reset_jacobians(int, int, const VectorXd&, const VectorXd&, MatrixXd& dx, MatrixXd& dp) const override {
    dx.setIdentity();
    dp.setZero();
  }
};

// xdot = x^2 blows up at t = 1 / x0.
class BlowUp : public HybridSystem {
 public:
  int state_dim() const override { return 1; }
  int param_dim() const override { return 0; }
  int num_domains() const override { return 1; }
  void flow(int, double, const VectorXd& x, const VectorXd&, VectorXd& xdot) const override { xdot[0] = x[0] * x[0]; }
  void flow_jacobians(int, double, const VectorXd& x, const VectorXd&, MatrixXd& dfdx, MatrixXd&) const override {
    dfdx(0, 0) = 2 * x[0];
  }
  int num_guards(int) const override { return 0; }
  void guards(int, double, const VectorXd&, const VectorXd&, VectorXd&) const override {}
  void guard_gradients(int, int, double, const VectorXd&, const VectorXd&, RowVectorXd&,
                       RowVectorXd&) const override {}
  int guard_direction(int, int) const override { return GuardDirection::either; }
  Transition transition(int, int) const override { return Transition::to(0); }
  void reset(int, int, const VectorXd& x, const VectorXd&, VectorXd& x_plus) const override { x_plus = x; }
  void reset_jacobians(int, int, const VectorXd&, const VectorXd&, MatrixXd& dx, MatrixXd& dp) const override {
    dx.setIdentity();
    dp.setZero();
  }
};

// x' = 1, y' = 0 with the guard y + (x - c)^3: along the flow it changes sign with zero rate at
// x = c, so the event time is not differentiable in y0 (tau = c - x0 + cbrt(-y0)).
class Grazing : public BlowUp {
 public:
  int state_dim() const override { return 2; }
  int param_dim() const override { return 1; }
  void flow(int, double, const VectorXd&, const VectorXd&, VectorXd& xdot) const override { xdot << 1, 0; }
  void flow_jacobians(int, double, const VectorXd&, const VectorXd&, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx.setZero();
    dfdp.setZero();
  }
  int num_guards(int) const override { return 1; }
  void guards(int, double, const VectorXd& x, const VectorXd& p, VectorXd& g) const override {
    g[0] = x[1] + std::pow(x[0] - p[0], 3);
  }
  void guard_gradients(int, int, double, const VectorXd& x, const VectorXd& p, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    const double q = 3 * std::pow(x[0] - p[0], 2);
    dgdx << q, 1;
    dgdp << -q;
  }
};

// Throws from the flow once t exceeds p[0]: the exception must come out of simulate(), not abort.
class ThrowsLate : public BlowUp {
 public:
  int param_dim() const override { return 1; }
  void flow(int, double t, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    if (t > p[0]) throw gait::DataError("flow evaluated past its valid time range");
    xdot[0] = -x[0];
  }
  void flow_jacobians(int, double t, const VectorXd&, const VectorXd& p, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    if (t > p[0]) throw gait::DataError("jacobian evaluated past its valid time range");
    dfdx(0, 0) = -1;
    dfdp.setZero();
  }
};

const double g_earth = 9.81;

TEST(SimFailures, TerminalGuardIsAResultWithItsReason) {
  const FallingMass model;
  const double h0 = 2.0, v0 = 1.0, floor = 0.5;
  const VectorXd p = Vector2d(g_earth, floor);
  SimulationOptions options;
  options.sensitivities = true;
  options.rel_tol = 1e-10;
  options.abs_tol = 1e-12;
  gait::sim::SimulationResult result;
  ASSERT_NO_THROW(result = gait::sim::simulate(model, 0, 0.0, Vector2d(h0, v0), p, StopCondition::at_time(10.0),
                                               options));
  ASSERT_EQ(result.stop_reason, StopReason::terminal_guard);
  EXPECT_FALSE(result.reached_stop());
  EXPECT_EQ(result.terminal_reason, "fall: the mass reached the floor");
  EXPECT_NE(result.message.find("floor"), std::string::npos);
  // Ballistic closed form: the floor is reached at t = (v0 + w) / g with w = sqrt(v0^2 + 2 g (h0 - floor)).
  const double w = std::sqrt(v0 * v0 + 2 * g_earth * (h0 - floor));
  EXPECT_NEAR(result.final_time, (v0 + w) / g_earth, 1e-9);
  EXPECT_NEAR(result.final_state[1], -w, 1e-8);
  ASSERT_EQ(result.events.size(), 2u);  // the apex, then the fall
  EXPECT_EQ(result.events.back().domain_after, -1);
  // The fall time is differentiable too: dt/dh0 = 1 / w, dt/dfloor = -1 / w.
  ASSERT_TRUE(result.jacobians.has_value());
  EXPECT_NEAR(result.jacobians->dtf_dx0[0], 1 / w, 1e-7);
  EXPECT_NEAR(result.jacobians->dtf_dp[1], -1 / w, 1e-7);
}

TEST(SimFailures, BlowUpIsReportedWithItsCvodesFlag) {
  const BlowUp model;
  for (bool record : {false, true}) {
    SimulationOptions options;
    options.record_trajectory = record;
    gait::sim::SimulationResult result;
    ASSERT_NO_THROW(result = gait::sim::simulate(model, 0, 0.0, VectorXd::Constant(1, 1.0), VectorXd(0),
                                                 StopCondition::at_time(2.0), options));
    ASSERT_EQ(result.stop_reason, StopReason::integrator_failure);
    EXPECT_LT(result.cvodes_flag, 0);
    EXPECT_EQ(result.cvodes_flag_name.rfind("CV_", 0), 0u) << result.cvodes_flag_name;
    EXPECT_FALSE(result.message.empty());
    // The solution exists only on [0, 1): the integrator stops before the singularity.
    EXPECT_LE(result.final_time, 1.0);
    EXPECT_GT(result.final_time, 0.9);
    EXPECT_FALSE(result.jacobians.has_value());
  }
}

TEST(SimFailures, TooFewStepsIsTooMuchWork) {
  const FallingMass model;
  for (bool record : {false, true}) {
    SimulationOptions options;
    options.max_num_steps = 5;
    options.record_trajectory = record;
    const auto result = gait::sim::simulate(model, 0, 0.0, Vector2d(100.0, 0.0), Vector2d(g_earth, 0.0),
                                            StopCondition::at_time(3.0), options);
    ASSERT_EQ(result.stop_reason, StopReason::integrator_failure);
    EXPECT_EQ(result.cvodes_flag_name, "CV_TOO_MUCH_WORK");
    EXPECT_LT(result.final_time, 3.0);
  }
}

TEST(SimFailures, GrazingCrossingStopsSensitivitiesOnly) {
  const Grazing model;
  const VectorXd p = VectorXd::Constant(1, 1.0);
  SimulationOptions options;
  const auto stop = StopCondition::at_event(0, 0);
  const auto plain = gait::sim::simulate(model, 0, 0.0, Vector2d(0.0, 0.0), p, stop, options);
  ASSERT_EQ(plain.stop_reason, StopReason::reached_stop_event);
  EXPECT_NEAR(plain.final_time, 1.0, 1e-4);
  options.sensitivities = true;
  const auto with_sens = gait::sim::simulate(model, 0, 0.0, Vector2d(0.0, 0.0), p, stop, options);
  EXPECT_EQ(with_sens.stop_reason, StopReason::grazing_event);
  EXPECT_FALSE(with_sens.jacobians.has_value());
  EXPECT_THROW(gait::sim::step_jacobians(model, 0, 0.0, Vector2d(0.0, 0.0), p, stop, options,
                                         gait::sim::JacobianMethod::exact_sensitivities),
               gait::sim::SimulationError);
  // A transversal crossing of the same guard is fine: y0 = -1 puts the root at x = c + 1.
  const auto transversal = gait::sim::simulate(model, 0, 0.0, Vector2d(0.0, -1.0), p, stop, options);
  ASSERT_EQ(transversal.stop_reason, StopReason::reached_stop_event);
  EXPECT_NEAR(transversal.final_time, 2.0, 1e-6);
  // tau = c - x0 + cbrt(-y0): dtau/dy0 = -1 / (3 (tau - c + x0)^2) = -1/3 at y0 = -1.
  EXPECT_NEAR(transversal.jacobians->dtf_dx0[1], -1.0 / 3.0, 1e-6);
}

TEST(SimFailures, ExceptionsFromTheModelAreRethrownAndTheSimulatorSurvives) {
  const ThrowsLate model;
  for (bool sensitivities : {false, true}) {
    SimulationOptions options;
    options.sensitivities = sensitivities;
    gait::sim::Simulator simulator(model, options);
    EXPECT_THROW(simulator.run(0, 0.0, VectorXd::Constant(1, 1.0), VectorXd::Constant(1, 0.5),
                               StopCondition::at_time(1.0)),
                 gait::DataError);
    const auto again =
        simulator.run(0, 0.0, VectorXd::Constant(1, 1.0), VectorXd::Constant(1, 10.0), StopCondition::at_time(1.0));
    ASSERT_EQ(again.stop_reason, StopReason::reached_stop_time);
    EXPECT_NEAR(again.final_state[0], std::exp(-1.0), 1e-7);
  }
}

TEST(SimFailures, SafetyLimitsEndTheRun) {
  const FallingMass model;
  const VectorXd p = Vector2d(g_earth, -1e9);  // the floor is out of reach
  {
    SimulationOptions options;
    options.t_max = 0.25;
    const auto r = gait::sim::simulate(model, 0, 1.0, Vector2d(0.0, 0.0), p, StopCondition::at_time(5.0), options);
    EXPECT_EQ(r.stop_reason, StopReason::t_max);
    EXPECT_DOUBLE_EQ(r.final_time, 1.25);
    EXPECT_NEAR(r.final_state[0], -0.5 * g_earth * 0.25 * 0.25, 1e-8);
  }
  {
    // Thrown up from 0 with 1 m/s: the apex at t = 1/g is the only event.
    SimulationOptions options;
    options.max_events = 1;
    const auto r = gait::sim::simulate(model, 0, 0.0, Vector2d(0.0, 1.0), p, StopCondition::at_time(5.0), options);
    EXPECT_EQ(r.stop_reason, StopReason::max_events);
    EXPECT_NEAR(r.final_time, 1.0 / g_earth, 1e-9);
    const auto by_count = gait::sim::simulate(model, 0, 0.0, Vector2d(0.0, 1.0), p,
                                              StopCondition::after_events(1), SimulationOptions{});
    EXPECT_EQ(by_count.stop_reason, StopReason::reached_event_count);
    EXPECT_NEAR(by_count.final_time, 1.0 / g_earth, 1e-9);
  }
}

// Starting exactly on a guard (released from rest: the apex guard v = 0 holds at t0) is not an
// event; the next apex would be the first one.
TEST(SimFailures, GuardAtZeroWhenASegmentStartsDoesNotFire) {
  const FallingMass model;
  const auto r = gait::sim::simulate(model, 0, 0.0, Vector2d(0.0, 0.0), Vector2d(g_earth, -1e9),
                                     StopCondition::at_time(1.0));
  EXPECT_EQ(r.stop_reason, StopReason::reached_stop_time);
  EXPECT_EQ(r.num_events, 0);
}

TEST(SimFailures, BadOptionsAndInputsAreConfigErrors) {
  const FallingMass model;
  const VectorXd x0 = Vector2d(1.0, 0.0), p = Vector2d(g_earth, 0.0);
  auto with = [](auto change) {
    SimulationOptions o;
    change(o);
    return o;
  };
  const std::vector<SimulationOptions> bad = {
      with([](SimulationOptions& o) { o.rel_tol = 0.0; }),
      with([](SimulationOptions& o) { o.abs_tol = -1.0; }),
      with([](SimulationOptions& o) { o.max_step = -0.1; }),
      with([](SimulationOptions& o) { o.max_num_steps = 0; }),
      with([](SimulationOptions& o) { o.max_events = 0; }),
      with([](SimulationOptions& o) { o.t_max = std::nan(""); }),
      with([](SimulationOptions& o) { o.sample_dt = -1.0; }),
      with([](SimulationOptions& o) { o.max_order = 6; }),
  };
  for (const auto& options : bad)
    EXPECT_THROW(gait::sim::simulate(model, 0, 0.0, x0, p, StopCondition::at_time(1.0), options), gait::ConfigError);
  const auto stop = StopCondition::at_time(1.0);
  EXPECT_THROW(gait::sim::simulate(model, 1, 0.0, x0, p, stop), gait::ConfigError);
  EXPECT_THROW(gait::sim::simulate(model, 0, 0.0, VectorXd::Zero(3), p, stop), gait::ConfigError);
  EXPECT_THROW(gait::sim::simulate(model, 0, 0.0, x0, VectorXd::Zero(1), stop), gait::ConfigError);
  EXPECT_THROW(gait::sim::simulate(model, 0, 2.0, x0, p, stop), gait::ConfigError);
  EXPECT_THROW(gait::sim::simulate(model, 0, 0.0, x0, p, StopCondition::at_event(0, 2)), gait::ConfigError);
  EXPECT_THROW(gait::sim::simulate(model, 0, 0.0, x0, p, StopCondition::at_event(0, 0, {}, 0)), gait::ConfigError);
  EXPECT_THROW(gait::sim::simulate(model, 0, 0.0, x0, p, StopCondition::after_events(0)), gait::ConfigError);
  // A ConfigError maps to the documented exit code.
  try {
    gait::sim::simulate(model, 0, 0.0, x0, p, StopCondition::after_events(0));
  } catch (const gait::Error& e) {
    EXPECT_EQ(e.code(), gait::ExitCode::config_error);
  }
}

}  // namespace
