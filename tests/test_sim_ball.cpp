// The bouncing ball: every quantity of the simulated hybrid trajectory and of its exact
// sensitivities has a closed form, so the simulator is checked against physics, not against itself.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "gait/numerics/finite_difference.hpp"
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

// State x = (height h, velocity v), parameters p = (restitution e, gravity g).
// Flight: hdot = v, vdot = -g. Impact guard h = 0 (falling), reset v+ = -e v-.
// Optional apex guard v = 0 (falling) with the identity reset: an event that must not change the flow.
class BouncingBall : public HybridSystem {
 public:
  enum Guard { impact = 0, apex = 1 };
  explicit BouncingBall(bool with_apex) : with_apex_(with_apex) {}

  int state_dim() const override { return 2; }
  int param_dim() const override { return 2; }
  int num_domains() const override { return 1; }
  std::string domain_name(int) const override { return "flight"; }

  void flow(int, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    xdot << x[1], -p[1];
  }
  void flow_jacobians(int, double, const VectorXd&, const VectorXd&, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx << 0, 1, 0, 0;
    dfdp << 0, 0, 0, -1;
  }
  int num_guards(int) const override { return with_apex_ ? 2 : 1; }
  void guards(int, double, const VectorXd& x, const VectorXd&, VectorXd& g) const override {
    g[impact] = x[0];
    if (with_apex_) g[apex] = x[1];
  }
  void guard_gradients(int, int guard, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    dgdx << (guard == impact ? 1.0 : 0.0), (guard == apex ? 1.0 : 0.0);
    dgdp.setZero();
  }
  int guard_direction(int, int) const override { return GuardDirection::falling; }
  Transition transition(int, int) const override { return Transition::to(0); }
  void reset(int, int guard, const VectorXd& x, const VectorXd& p, VectorXd& x_plus) const override {
    x_plus = x;
    if (guard == impact) x_plus[1] = -p[0] * x[1];
  }
  void reset_jacobians(int, int guard, const VectorXd& x, const VectorXd& p, MatrixXd& dx,
                       MatrixXd& dp) const override {
    dx.setIdentity();
    dp.setZero();
    if (guard == impact) {
      dx(1, 1) = -p[0];
      dp(1, 0) = -x[1];
    }
  }
  std::vector<std::string> output_names(int) const override { return {"height", "energy"}; }
  void outputs(int, double, const VectorXd& x, const VectorXd& p, VectorXd& y) const override {
    y << x[0], 0.5 * x[1] * x[1] + p[1] * x[0];  // energy per unit mass
  }

 private:
  bool with_apex_;
};

// Closed form of the ball launched from (h0, v0): impact speed w = sqrt(v0^2 + 2 g h0), the k-th
// impact at t_k = (v0 + w (1 + 2 sum_{j=1}^{k-1} e^j)) / g, rebound speed e^k w.
// Derivatives are with respect to z = (h0, v0, e, g).
struct BallClosedForm {
  double h0, v0, e, g;

  double w() const { return std::sqrt(v0 * v0 + 2 * g * h0); }
  RowVectorXd dw() const { return (RowVectorXd(4) << g / w(), v0 / w(), 0.0, h0 / w()).finished(); }
  double geometric_sum(int k) const {  // sum_{j=1}^{k-1} e^j
    double s = 0;
    for (int j = 1; j < k; ++j) s += std::pow(e, j);
    return s;
  }
  double geometric_sum_de(int k) const {
    double s = 0;
    for (int j = 1; j < k; ++j) s += j * std::pow(e, j - 1);
    return s;
  }
  double impact_time(int k) const { return (v0 + w() * (1 + 2 * geometric_sum(k))) / g; }
  RowVectorXd impact_time_dz(int k) const {
    const double s = 1 + 2 * geometric_sum(k);
    RowVectorXd d = dw() * s / g;
    d[1] += 1 / g;
    d[2] += 2 * w() * geometric_sum_de(k) / g;
    d[3] += -impact_time(k) / g;
    return d;
  }
  // Velocity just after the k-th impact (k >= 0; k = 0 means the launch speed from the ground).
  double rebound_speed(int k) const { return std::pow(e, k) * w(); }
  RowVectorXd rebound_speed_dz(int k) const {
    RowVectorXd d = std::pow(e, k) * dw();
    d[2] += k * std::pow(e, k - 1) * w();
    return d;
  }
  double apex_height_after(int k) const { return std::pow(rebound_speed(k), 2) / (2 * g); }
  double apex_time_after(int k) const { return (k == 0 ? v0 / g : impact_time(k) + rebound_speed(k) / g); }

  // Flight state at time T after the k-th impact (before the next one) and its z-derivative.
  Vector2d state_at(double T, int k) const {
    const double tau = T - impact_time(k), vk = rebound_speed(k);
    return {vk * tau - 0.5 * g * tau * tau, vk - g * tau};
  }
  MatrixXd state_at_dz(double T, int k) const {
    const double tau = T - impact_time(k), vk = rebound_speed(k);
    const RowVectorXd dtk = impact_time_dz(k), dvk = rebound_speed_dz(k);
    RowVectorXd dg = RowVectorXd::Zero(4);
    dg[3] = 1;
    MatrixXd d(2, 4);
    d.row(0) = dvk * tau - (vk - g * tau) * dtk - 0.5 * tau * tau * dg;
    d.row(1) = dvk + g * dtk - tau * dg;
    return d;
  }
};

constexpr double h0 = 1.0, v0 = 0.5, restitution = 0.8, gravity = 9.81;
const BallClosedForm ball{h0, v0, restitution, gravity};
VectorXd x0() { return Vector2d(h0, v0); }
VectorXd params() { return Vector2d(restitution, gravity); }

SimulationOptions tight() {
  SimulationOptions o;
  o.rel_tol = 1e-11;
  o.abs_tol = 1e-13;
  o.sensitivities = true;
  return o;
}

MatrixXd dz(const gait::sim::StepJacobians& j) {
  MatrixXd out(j.dxf_dx0.rows() + 1, j.dxf_dx0.cols() + j.dxf_dp.cols());
  out << j.dxf_dx0, j.dxf_dp, j.dtf_dx0, j.dtf_dp;
  return out;
}

// Relative error below `rel` on entries that are not negligible, absolute error below
// abs_floor * (largest entry) on the negligible ones (those that are zero in exact arithmetic or
// below the finite-difference noise). The two criteria meet at |entry| = (abs_floor / rel) * largest.
void expect_matrix_near(const MatrixXd& actual, const MatrixXd& reference, double rel, double abs_floor) {
  ASSERT_EQ(actual.rows(), reference.rows());
  ASSERT_EQ(actual.cols(), reference.cols());
  const double scale = reference.cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < reference.rows(); ++i)
    for (Eigen::Index j = 0; j < reference.cols(); ++j) {
      const double err = std::abs(actual(i, j) - reference(i, j));
      if (rel * std::abs(reference(i, j)) >= abs_floor * scale)
        EXPECT_LT(err / std::abs(reference(i, j)), rel) << "entry (" << i << "," << j << "): " << actual(i, j)
                                                        << " vs " << reference(i, j);
      else
        EXPECT_LT(err, abs_floor * scale) << "entry (" << i << "," << j << "): " << actual(i, j) << " vs "
                                          << reference(i, j);
    }
}

TEST(SimBall, ModelDerivativesMatchFiniteDifferences) {
  const BouncingBall model(true);
  const VectorXd x = Vector2d(0.3, -1.7), p = params();
  MatrixXd dfdx(2, 2), dfdp(2, 2), dx(2, 2), dp(2, 2);
  model.flow_jacobians(0, 0.0, x, p, dfdx, dfdp);
  const auto flow_fd = gait::sim::finite_difference_flow_jacobians(model, 0, 0.0, x, p);
  EXPECT_LT((dfdx - flow_fd.dfdx).norm(), 1e-8);
  EXPECT_LT((dfdp - flow_fd.dfdp).norm(), 1e-8);
  for (int guard : {0, 1}) {
    RowVectorXd dgdx(2), dgdp(2);
    model.guard_gradients(0, guard, 0.0, x, p, dgdx, dgdp);
    const auto guard_fd = gait::sim::finite_difference_guard_gradients(model, 0, guard, 0.0, x, p);
    EXPECT_LT((dgdx - guard_fd.dgdx).norm(), 1e-8);
    EXPECT_LT((dgdp - guard_fd.dgdp).norm(), 1e-8);
    EXPECT_NEAR(guard_fd.dgdt, 0.0, 1e-8);
    model.reset_jacobians(0, guard, x, p, dx, dp);
    const auto reset_fd = gait::sim::finite_difference_reset_jacobians(model, 0, guard, x, p);
    EXPECT_LT((dx - reset_fd.dx_plus_dx).norm(), 1e-8);
    EXPECT_LT((dp - reset_fd.dx_plus_dp).norm(), 1e-8);
  }
}

TEST(SimBall, EventTimesAndApexHeightsMatchClosedForm) {
  const BouncingBall model(true);
  SimulationOptions options;
  options.rel_tol = 1e-10;
  options.abs_tol = 1e-12;
  const int bounces = 4;
  const auto result = gait::sim::simulate(model, 0, 0.0, x0(), params(),
                                          StopCondition::at_event(0, BouncingBall::impact,
                                                                  StopCondition::Side::after_reset, bounces),
                                          options);
  ASSERT_EQ(result.stop_reason, StopReason::reached_stop_event) << result.message;
  // Launched upwards: apex, impact, apex, impact, ... ending on the 4th impact.
  ASSERT_EQ(result.num_events, 2 * bounces);
  ASSERT_EQ(result.events.size(), static_cast<size_t>(2 * bounces));
  for (int k = 0; k < bounces; ++k) {
    const auto& apex = result.events[2 * k];
    const auto& impact = result.events[2 * k + 1];
    EXPECT_EQ(apex.guard, BouncingBall::apex);
    EXPECT_EQ(impact.guard, BouncingBall::impact);
    EXPECT_NEAR(apex.time, ball.apex_time_after(k), 1e-8);
    EXPECT_NEAR(apex.x_minus[0], ball.apex_height_after(k), 1e-8);
    EXPECT_EQ(apex.x_plus, apex.x_minus);  // identity reset
    EXPECT_NEAR(impact.time, ball.impact_time(k + 1), 1e-8);
    EXPECT_NEAR(impact.x_minus[1], -ball.rebound_speed(k), 1e-8);
    EXPECT_NEAR(impact.x_plus[1], ball.rebound_speed(k + 1), 1e-8);
    EXPECT_NEAR(impact.x_minus[0], 0.0, 1e-10);
  }
  EXPECT_NEAR(result.final_time, ball.impact_time(bounces), 1e-8);
  EXPECT_NEAR(result.final_state[1], ball.rebound_speed(bounces), 1e-8);
}

// The step map "state at the k-th impact": with and without the identity-reset apex events, which
// must leave the derivatives untouched because the vector field does not jump there.
TEST(SimBall, StepMapSensitivitiesMatchClosedForm) {
  for (bool with_apex : {false, true}) {
    const BouncingBall model(with_apex);
    const int k = 3;
    for (auto side : {StopCondition::Side::after_reset, StopCondition::Side::before_reset}) {
      const auto result = gait::sim::simulate(
          model, 0, 0.0, x0(), params(), StopCondition::at_event(0, BouncingBall::impact, side, k), tight());
      ASSERT_EQ(result.stop_reason, StopReason::reached_stop_event) << result.message;
      ASSERT_TRUE(result.jacobians.has_value());
      // Rows: h (identically zero at the impact), v, t.
      MatrixXd expected = MatrixXd::Zero(3, 4);
      if (side == StopCondition::Side::after_reset) {
        expected.row(1) = ball.rebound_speed_dz(k);
      } else {
        expected.row(1) = -ball.rebound_speed_dz(k - 1);
      }
      expected.row(2) = ball.impact_time_dz(k);
      SCOPED_TRACE(with_apex ? "with apex events" : "impacts only");
      expect_matrix_near(dz(*result.jacobians), expected, 1e-6, 1e-9);
    }
  }
}

// The state at a fixed time between impacts: this is S+ itself, so it checks the saltation jump
// S+ = dDelta (S- + f- dtau) + dDelta/dp - f+ dtau and the flow sensitivities after it.
TEST(SimBall, FixedTimeSensitivitiesMatchClosedForm) {
  const BouncingBall model(false);
  const int k = 2;
  const double T = 0.5 * (ball.impact_time(k) + ball.impact_time(k + 1)) + 0.01;
  const auto result = gait::sim::simulate(model, 0, 0.0, x0(), params(), StopCondition::at_time(T), tight());
  ASSERT_EQ(result.stop_reason, StopReason::reached_stop_time) << result.message;
  ASSERT_EQ(result.num_events, k);
  EXPECT_NEAR(result.final_time, T, 1e-14);
  EXPECT_LT((result.final_state - ball.state_at(T, k)).norm(), 1e-8);
  ASSERT_TRUE(result.jacobians.has_value());
  MatrixXd expected(3, 4);
  expected << ball.state_at_dz(T, k), RowVectorXd::Zero(4);
  expect_matrix_near(dz(*result.jacobians), expected, 1e-6, 1e-9);
}

TEST(SimBall, ExactSensitivitiesMatchCentralDifferences) {
  const BouncingBall model(true);
  SimulationOptions options = tight();
  options.rel_tol = 1e-12;
  options.abs_tol = 1e-14;
  const auto stop = StopCondition::at_event(0, BouncingBall::impact, StopCondition::Side::after_reset, 3);
  const auto exact = gait::sim::simulate(model, 0, 0.0, x0(), params(), stop, options);
  ASSERT_TRUE(exact.jacobians.has_value()) << exact.message;
  const auto fd = gait::sim::finite_difference_step_jacobians(model, 0, 0.0, x0(), params(), stop, options, 1e-5);
  expect_matrix_near(dz(*exact.jacobians), dz(fd), 1e-5, 1e-7);
  // Both selectable through the same entry point.
  const auto by_fd = gait::sim::step_jacobians(model, 0, 0.0, x0(), params(), stop, options,
                                               gait::sim::JacobianMethod::central_differences, 1e-5);
  const auto by_sens = gait::sim::step_jacobians(model, 0, 0.0, x0(), params(), stop, options,
                                                 gait::sim::JacobianMethod::exact_sensitivities);
  expect_matrix_near(dz(by_sens), dz(by_fd), 1e-5, 1e-7);
}

TEST(SimBall, SampledSegmentsConserveEnergyAndLoseEsquaredAtImpacts) {
  const BouncingBall model(false);
  SimulationOptions options;
  options.sample_dt = 0.01;
  const double T = ball.impact_time(3) + 0.05;
  const auto result = gait::sim::simulate(model, 0, 0.0, x0(), params(), StopCondition::at_time(T), options);
  ASSERT_EQ(result.stop_reason, StopReason::reached_stop_time);
  ASSERT_EQ(result.segments.size(), 4u);
  double previous_energy = 0;
  for (size_t s = 0; s < result.segments.size(); ++s) {
    const auto& seg = result.segments[s];
    ASSERT_EQ(seg.output_names, (std::vector<std::string>{"height", "energy"}));
    EXPECT_EQ(seg.domain_name, "flight");
    ASSERT_GE(seg.size(), 3);
    const auto energy = seg.outputs().row(1);
    // Flight is conservative: energy is constant to the integration tolerance.
    EXPECT_LT((energy.array() - energy[0]).abs().maxCoeff(), 1e-6 * energy[0]);
    // The height channel is the state's first coordinate; channels are found by name.
    EXPECT_LT((seg.outputs().row(0) - seg.states().row(0)).norm(), 1e-15);
    EXPECT_EQ((seg.output("energy") - energy).norm(), 0.0);
    EXPECT_EQ(seg.output("height")[seg.size() - 1], seg.states()(0, seg.size() - 1));
    EXPECT_THROW(seg.output("torque"), gait::ConfigError);
    // Interior samples lie on the global grid k * sample_dt.
    for (Eigen::Index i = 1; i + 1 < seg.size(); ++i) {
      const double k = seg.time[i] / options.sample_dt;
      EXPECT_NEAR(k, std::round(k), 1e-9);
    }
    if (s > 0) {
      // Each segment starts where the previous one ended, at the impact, with energy e^2 times lower.
      EXPECT_DOUBLE_EQ(seg.time.front(), result.segments[s - 1].time.back());
      EXPECT_NEAR(seg.time.front(), ball.impact_time(static_cast<int>(s)), 1e-6);
      EXPECT_NEAR(energy[0] / previous_energy, restitution * restitution, 1e-6);
    }
    previous_energy = energy[0];
  }
  EXPECT_NEAR(previous_energy, 0.5 * ball.w() * ball.w() * std::pow(restitution, 6), 1e-6);
}

TEST(SimBall, EveryStepRecordingSpansEachSegment) {
  const BouncingBall model(false);
  const auto result = gait::sim::simulate(model, 0, 0.0, x0(), params(),
                                          StopCondition::at_event(0, BouncingBall::impact,
                                                                  StopCondition::Side::before_reset, 2));
  ASSERT_EQ(result.segments.size(), 2u);
  for (const auto& seg : result.segments) {
    ASSERT_GE(seg.size(), 3);
    for (Eigen::Index i = 1; i < seg.size(); ++i) EXPECT_GT(seg.time[i], seg.time[i - 1]);
  }
  EXPECT_EQ(result.segments[0].time.front(), 0.0);
  EXPECT_NEAR(result.segments[0].time.back(), ball.impact_time(1), 1e-7);
  EXPECT_NEAR(result.segments[1].time.back(), ball.impact_time(2), 1e-7);
  // Stopped before the second reset: the final state is the falling one.
  EXPECT_LT(result.final_state[1], 0.0);
}

// Tightening the tolerances 100x must move the step map by no more than a bound derived from the
// loose tolerance: K rel_tol * |step map|. CVODES keeps the local error per step near rel_tol; on
// this short, polynomial flow the global error stays near 1.5 rel_tol (measured for 1e-10 ..
// 1e-4 with BDF), so K = 10. The closed form confirms that the difference is the loose run's error.
TEST(SimBall, TighterTolerancesChangeStepMapWithinToleranceBound) {
  const BouncingBall model(false);
  const auto stop = StopCondition::at_event(0, BouncingBall::impact, StopCondition::Side::after_reset, 3);
  const VectorXd truth = Vector2d(ball.rebound_speed(3), ball.impact_time(3));
  for (auto method : {SimulationOptions::Method::cvodes_bdf, SimulationOptions::Method::cvodes_adams}) {
    auto step_map = [&](double rel_tol) {
      SimulationOptions o;
      o.method = method;
      o.rel_tol = rel_tol;
      o.abs_tol = rel_tol * 1e-2;
      const auto r = gait::sim::simulate(model, 0, 0.0, x0(), params(), stop, o);
      EXPECT_EQ(r.stop_reason, StopReason::reached_stop_event);
      return VectorXd((VectorXd(2) << r.final_state[1], r.final_time).finished());
    };
    for (double loose_tol : {1e-5, 1e-7}) {
      const VectorXd loose = step_map(loose_tol), tighter = step_map(loose_tol / 100);
      const double bound = 10 * loose_tol * truth.cwiseAbs().maxCoeff();
      EXPECT_LT((loose - tighter).cwiseAbs().maxCoeff(), bound);
      EXPECT_LT((loose - truth).cwiseAbs().maxCoeff(), bound);
      EXPECT_LT((tighter - truth).cwiseAbs().maxCoeff(), bound / 100);
    }
  }
}

TEST(SimBall, AdamsMethodMatchesClosedForm) {
  const BouncingBall model(false);
  SimulationOptions options = tight();
  options.method = SimulationOptions::Method::cvodes_adams;
  const int k = 2;
  const auto result = gait::sim::simulate(
      model, 0, 0.0, x0(), params(),
      StopCondition::at_event(0, BouncingBall::impact, StopCondition::Side::after_reset, k), options);
  ASSERT_EQ(result.stop_reason, StopReason::reached_stop_event) << result.message;
  EXPECT_NEAR(result.final_time, ball.impact_time(k), 1e-8);
  MatrixXd expected = MatrixXd::Zero(3, 4);
  expected.row(1) = ball.rebound_speed_dz(k);
  expected.row(2) = ball.impact_time_dz(k);
  expect_matrix_near(dz(*result.jacobians), expected, 1e-6, 1e-9);
}

TEST(SimBall, SimulatorIsReusableAcrossRuns) {
  const BouncingBall model(false);
  gait::sim::Simulator simulator(model, tight());
  const auto stop = StopCondition::at_event(0, BouncingBall::impact, StopCondition::Side::after_reset, 1);
  for (double launch : {0.5, -0.3, 1.2}) {
    const BallClosedForm cf{h0, launch, restitution, gravity};
    const auto r = simulator.run(0, 0.0, Vector2d(h0, launch), params(), stop);
    ASSERT_EQ(r.stop_reason, StopReason::reached_stop_event);
    EXPECT_NEAR(r.final_time, cf.impact_time(1), 1e-9);
    EXPECT_NEAR(r.jacobians->dtf_dx0[1], cf.impact_time_dz(1)[1], 1e-7);
  }
}

// Extremum rows h and v over three bounces: the highest point is the first apex, an interior
// extremum found on the interpolant (h = h0 + v0^2/(2g) at t = v0/g); the fastest and slowest
// states are event states, the rebound after the first impact and the arrival at it, whose
// derivatives are total ones (the impact time moves with z). Closed forms, not the code.
TEST(SimBall, ExtremaOverARunMatchClosedFormWithTheirDerivatives) {
  const BouncingBall model(false);
  SimulationOptions options = tight();
  options.extremum_rows = (MatrixXd(2, 2) << 1, 0, 0, 1).finished();
  const auto r = gait::sim::simulate(model, 0, 0.0, x0(), params(),
                                     StopCondition::at_event(0, BouncingBall::impact, StopCondition::Side::after_reset, 3),
                                     options);
  ASSERT_EQ(r.stop_reason, StopReason::reached_stop_event) << r.message;
  ASSERT_EQ(r.maxima.size(), 2u);
  ASSERT_EQ(r.minima.size(), 2u);
  const auto joined = [](const gait::sim::StateExtremum& e) {
    RowVectorXd d(4);
    d << e.d_dx0, e.d_dp;
    return MatrixXd(d);
  };

  const auto& apex = r.maxima[0];
  EXPECT_NEAR(apex.value, ball.apex_height_after(0), 1e-9);
  EXPECT_NEAR(apex.time, v0 / gravity, 1e-7);
  const RowVectorXd apex_dz = (RowVectorXd(4) << 1.0, v0 / gravity, 0.0, -v0 * v0 / (2 * gravity * gravity)).finished();
  expect_matrix_near(joined(apex), apex_dz, 1e-6, 1e-9);

  const auto& fastest_up = r.maxima[1];
  EXPECT_NEAR(fastest_up.value, ball.rebound_speed(1), 1e-9);
  EXPECT_NEAR(fastest_up.time, ball.impact_time(1), 1e-8);
  expect_matrix_near(joined(fastest_up), ball.rebound_speed_dz(1), 1e-6, 1e-9);

  const auto& fastest_down = r.minima[1];
  EXPECT_NEAR(fastest_down.value, -ball.rebound_speed(0), 1e-9);
  expect_matrix_near(joined(fastest_down), -ball.rebound_speed_dz(0), 1e-6, 1e-9);

  EXPECT_NEAR(r.minima[0].value, 0.0, 1e-10);  // the impacts
}

// Scanning for extrema makes CVODES return after every step; the steps themselves, and so the
// run, must be the same as without it, to the last bit.
TEST(SimBall, ScanningForExtremaLeavesTheRunUnchanged) {
  const BouncingBall model(true);
  SimulationOptions plain = tight();
  plain.record_trajectory = false;
  SimulationOptions scanned = plain;
  scanned.extremum_rows = (MatrixXd(1, 2) << 1, 0.5).finished();
  const auto stop = StopCondition::at_event(0, BouncingBall::impact, StopCondition::Side::before_reset, 2);
  const auto a = gait::sim::simulate(model, 0, 0.0, x0(), params(), stop, plain);
  const auto b = gait::sim::simulate(model, 0, 0.0, x0(), params(), stop, scanned);
  ASSERT_EQ(a.stop_reason, StopReason::reached_stop_event);
  ASSERT_EQ(b.stop_reason, StopReason::reached_stop_event);
  EXPECT_EQ(a.final_time, b.final_time);
  EXPECT_EQ(a.final_state, b.final_state);
  EXPECT_EQ(a.jacobians->dxf_dx0, b.jacobians->dxf_dx0);
  EXPECT_EQ(a.jacobians->dxf_dp, b.jacobians->dxf_dp);
  EXPECT_EQ(a.stats.steps, b.stats.steps);
  EXPECT_TRUE(a.maxima.empty());
  EXPECT_EQ(b.maxima.size(), 1u);
}

TEST(SimBall, ExtremumRowsOfTheWrongWidthOrWithSampledTrajectoriesAreRejected) {
  const BouncingBall model(false);
  SimulationOptions options;
  options.extremum_rows = MatrixXd::Ones(1, 3);
  EXPECT_THROW(gait::sim::Simulator(model, options), gait::ConfigError);
  options.extremum_rows = MatrixXd::Ones(1, 2);
  options.sample_dt = 0.01;
  EXPECT_THROW(gait::sim::Simulator(model, options), gait::ConfigError);
}

}  // namespace
