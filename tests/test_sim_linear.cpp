// Linear flows with linear guards and resets, and identity-reset switches where the vector field
// jumps: exact sensitivities against central differences and against closed forms.
#include <gtest/gtest.h>

#include <cmath>

#include "gait/sim/simulate.hpp"

namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::RowVectorXd;
using Eigen::VectorXd;
using gait::sim::GuardDirection;
using gait::sim::HybridSystem;
using gait::sim::SimulationOptions;
using gait::sim::StopCondition;
using gait::sim::StopReason;
using gait::sim::Transition;

// xdot = A(p) x with A = [[-a, -w, 0], [w, -a, 0], [k, 0, -b]], p = (a, w, b, k, rho, d).
// Guard x1 - d (falling, or either direction). Reset x+ = R x-, R = [[1,0,0],[0,rho,0],[0,1,1]]:
// it pumps the oscillation back up (rho > 1) and kicks x3.
class LinearOscillator : public HybridSystem {
 public:
  explicit LinearOscillator(int direction) : direction_(direction) {}
  int state_dim() const override { return 3; }
  int param_dim() const override { return 6; }
  int num_domains() const override { return 1; }

  static Matrix3d A(const VectorXd& p) {
    Matrix3d a;
    a << -p[0], -p[1], 0, p[1], -p[0], 0, p[3], 0, -p[2];
    return a;
  }
  void flow(int, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override { xdot = A(p) * x; }
  void flow_jacobians(int, double, const VectorXd& x, const VectorXd& p, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx = A(p);
    dfdp.setZero();
    dfdp.col(0) << -x[0], -x[1], 0;
    dfdp.col(1) << -x[1], x[0], 0;
    dfdp.col(2) << 0, 0, -x[2];
    dfdp.col(3) << 0, 0, x[0];
  }
  int num_guards(int) const override { return 1; }
  void guards(int, double, const VectorXd& x, const VectorXd& p, VectorXd& g) const override { g[0] = x[0] - p[5]; }
  void guard_gradients(int, int, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    dgdx << 1, 0, 0;
    dgdp << 0, 0, 0, 0, 0, -1;
  }
  int guard_direction(int, int) const override { return direction_; }
  Transition transition(int, int) const override { return Transition::to(0); }
  static Matrix3d R(const VectorXd& p) {
    Matrix3d r;
    r << 1, 0, 0, 0, p[4], 0, 0, 1, 1;
    return r;
  }
  void reset(int, int, const VectorXd& x, const VectorXd& p, VectorXd& x_plus) const override { x_plus = R(p) * x; }
  void reset_jacobians(int, int, const VectorXd& x, const VectorXd& p, MatrixXd& dx,
                       MatrixXd& dp) const override {
    dx = R(p);
    dp.setZero();
    dp(1, 4) = x[1];
  }

 private:
  int direction_;
};

// Two domains joined by the identity reset, the subphase-switch pattern: in "approach" x1 moves at
// constant speed a (x2 integrates x1) until x1 = s (rising); in "grow" x1' = b x1, x2' = -x2.
// p = (a, s, b). The state is continuous, the vector field is not: the sensitivities jump.
class SpeedSwitch : public HybridSystem {
 public:
  int state_dim() const override { return 2; }
  int param_dim() const override { return 3; }
  int num_domains() const override { return 2; }
  std::string domain_name(int d) const override { return d == 0 ? "approach" : "grow"; }
  void flow(int d, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    if (d == 0)
      xdot << p[0], x[0];
    else
      xdot << p[2] * x[0], -x[1];
  }
  void flow_jacobians(int d, double, const VectorXd& x, const VectorXd& p, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx.setZero();
    dfdp.setZero();
    if (d == 0) {
      dfdx(1, 0) = 1;
      dfdp(0, 0) = 1;
    } else {
      dfdx(0, 0) = p[2];
      dfdx(1, 1) = -1;
      dfdp(0, 2) = x[0];
    }
  }
  int num_guards(int d) const override { return d == 0 ? 1 : 0; }
  void guards(int, double, const VectorXd& x, const VectorXd& p, VectorXd& g) const override { g[0] = x[0] - p[1]; }
  void guard_gradients(int, int, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    dgdx << 1, 0;
    dgdp << 0, -1, 0;
  }
  int guard_direction(int, int) const override { return GuardDirection::rising; }
  Transition transition(int, int) const override { return Transition::to(1); }
  void reset(int, int, const VectorXd& x, const VectorXd&, VectorXd& x_plus) const override { x_plus = x; }
  void reset_jacobians(int, int, const VectorXd&, const VectorXd&, MatrixXd& dx, MatrixXd& dp) const override {
    dx.setIdentity();
    dp.setZero();
  }
};

// A switch in time: x' = alpha x until t = T_s (guard t - T_s, explicitly time-dependent), then
// x' = beta x. p = (alpha, beta, T_s). x(T) = x0 exp(alpha T_s + beta (T - T_s)) for t0 = 0.
class TimedSwitch : public HybridSystem {
 public:
  int state_dim() const override { return 1; }
  int param_dim() const override { return 3; }
  int num_domains() const override { return 2; }
  void flow(int d, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    xdot[0] = p[d] * x[0];
  }
  void flow_jacobians(int d, double, const VectorXd& x, const VectorXd& p, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx(0, 0) = p[d];
    dfdp.setZero();
    dfdp(0, d) = x[0];
  }
  int num_guards(int d) const override { return d == 0 ? 1 : 0; }
  void guards(int, double t, const VectorXd&, const VectorXd& p, VectorXd& g) const override { g[0] = t - p[2]; }
  void guard_gradients(int, int, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    dgdx.setZero();
    dgdp << 0, 0, -1;
  }
  double guard_time_partial(int, int, double, const VectorXd&, const VectorXd&) const override { return 1.0; }
  int guard_direction(int, int) const override { return GuardDirection::rising; }
  Transition transition(int, int) const override { return Transition::to(1); }
  void reset(int, int, const VectorXd& x, const VectorXd&, VectorXd& x_plus) const override { x_plus = x; }
  void reset_jacobians(int, int, const VectorXd&, const VectorXd&, MatrixXd& dx, MatrixXd& dp) const override {
    dx.setIdentity();
    dp.setZero();
  }
};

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

SimulationOptions tight() {
  SimulationOptions o;
  o.rel_tol = 1e-12;
  o.abs_tol = 1e-14;
  o.sensitivities = true;
  return o;
}

VectorXd oscillator_params() { return (VectorXd(6) << 0.1, 2.0, 0.5, 0.3, 1.1, 0.2).finished(); }
VectorXd oscillator_x0() { return (VectorXd(3) << 1.0, 0.0, 0.5).finished(); }

TEST(SimLinear, ModelDerivativesMatchFiniteDifferences) {
  const VectorXd x = (VectorXd(3) << 0.3, -0.8, 1.1).finished();
  const LinearOscillator osc(GuardDirection::falling);
  const SpeedSwitch sw;
  const TimedSwitch timed;
  struct Case {
    const HybridSystem* model;
    int domain;
    VectorXd x, p;
  };
  const VectorXd p_sw = (VectorXd(3) << 0.7, 1.3, 0.4).finished();
  const std::vector<Case> cases = {{&osc, 0, x, oscillator_params()},
                                   {&sw, 0, x.head(2), p_sw},
                                   {&sw, 1, x.head(2), p_sw},
                                   {&timed, 0, x.head(1), p_sw},
                                   {&timed, 1, x.head(1), p_sw}};
  for (const auto& c : cases) {
    const int n = c.model->state_dim(), np = c.model->param_dim();
    MatrixXd dfdx(n, n), dfdp(n, np);
    c.model->flow_jacobians(c.domain, 0.2, c.x, c.p, dfdx, dfdp);
    const auto fd = gait::sim::finite_difference_flow_jacobians(*c.model, c.domain, 0.2, c.x, c.p);
    EXPECT_LT((dfdx - fd.dfdx).norm(), 1e-8);
    EXPECT_LT((dfdp - fd.dfdp).norm(), 1e-8);
    for (int guard = 0; guard < c.model->num_guards(c.domain); ++guard) {
      RowVectorXd dgdx(n), dgdp(np);
      c.model->guard_gradients(c.domain, guard, 0.2, c.x, c.p, dgdx, dgdp);
      const auto gfd = gait::sim::finite_difference_guard_gradients(*c.model, c.domain, guard, 0.2, c.x, c.p);
      EXPECT_LT((dgdx - gfd.dgdx).norm(), 1e-8);
      EXPECT_LT((dgdp - gfd.dgdp).norm(), 1e-8);
      EXPECT_NEAR(c.model->guard_time_partial(c.domain, guard, 0.2, c.x, c.p), gfd.dgdt, 1e-8);
      MatrixXd dx(n, n), dp(n, np);
      c.model->reset_jacobians(c.domain, guard, c.x, c.p, dx, dp);
      const auto rfd = gait::sim::finite_difference_reset_jacobians(*c.model, c.domain, guard, c.x, c.p);
      EXPECT_LT((dx - rfd.dx_plus_dx).norm(), 1e-8);
      EXPECT_LT((dp - rfd.dx_plus_dp).norm(), 1e-8);
    }
  }
}

// Several events of a linear reset on a rotating flow: step maps before and after the reset, and
// the state at a time after three events, for one-sided and two-sided guards.
TEST(SimLinear, SensitivitiesMatchCentralDifferencesThroughSeveralEvents) {
  for (int direction : {int(GuardDirection::falling), int(GuardDirection::either)}) {
    const LinearOscillator model(direction);
    const std::vector<StopCondition> stops = {
        StopCondition::at_event(0, 0, StopCondition::Side::after_reset, 4),
        StopCondition::at_event(0, 0, StopCondition::Side::before_reset, 3),
        StopCondition::at_time(7.3),
    };
    for (const auto& stop : stops) {
      const auto exact = gait::sim::simulate(model, 0, 0.0, oscillator_x0(), oscillator_params(), stop, tight());
      ASSERT_TRUE(exact.reached_stop()) << exact.message;
      ASSERT_TRUE(exact.jacobians.has_value());
      EXPECT_GE(exact.num_events, 3);
      // A reset leaves g = x1 - d unchanged; it must not fire again at once: consecutive crossings
      // in one direction are a period 2 pi / w apart, in either direction about half of it.
      const double min_gap = (direction == GuardDirection::falling ? 0.9 : 0.3) * M_PI / oscillator_params()[1];
      for (size_t i = 1; i < exact.events.size(); ++i)
        EXPECT_GT(exact.events[i].time - exact.events[i - 1].time, min_gap);
      const auto fd = gait::sim::finite_difference_step_jacobians(model, 0, 0.0, oscillator_x0(),
                                                                  oscillator_params(), stop, tight(), 1e-5);
      SCOPED_TRACE("direction " + std::to_string(direction) + ", events " + std::to_string(exact.num_events));
      expect_matrix_near(dz(*exact.jacobians), dz(fd), 1e-5, 1e-7);
    }
  }
}

// Seeded sensitivities along k directions Z of z = (x0, p) are the full Jacobian times Z, through
// several events (the saltation terms with dg/dp Z_p and dDelta/dp Z_p instead of dg/dp, dDelta/dp)
// and at a fixed time; extrema carry their derivatives along Z too.
TEST(SimLinear, SeededSensitivitiesAreTheFullJacobianAlongTheSeeds) {
  const LinearOscillator model(GuardDirection::falling);
  const int n = 3, np = 6, k = 4;
  MatrixXd Z(n + np, k);
  Z << 1.0, 0.0, 0.3, -0.2,  //
      0.0, 0.5, 0.1, 0.0,    //
      0.0, 0.0, -0.7, 0.4,   //
      0.2, 0.0, 0.0, 1.0,    //
      0.0, 1.0, 0.0, -0.3,   //
      0.0, 0.0, 0.6, 0.0,    //
      -0.4, 0.0, 0.0, 0.2,   //
      0.0, 0.3, 0.0, 0.0,    //
      0.0, 0.0, 1.0, 0.5;
  SimulationOptions full = tight();
  full.extremum_rows = (MatrixXd(1, 3) << 0.0, 1.0, 0.5).finished();
  SimulationOptions seeded = full;
  seeded.sensitivity_directions = k;
  for (const auto& stop : {StopCondition::at_event(0, 0, StopCondition::Side::after_reset, 3),
                           StopCondition::at_event(0, 0, StopCondition::Side::before_reset, 2),
                           StopCondition::at_time(6.1)}) {
    const auto a = gait::sim::simulate(model, 0, 0.0, oscillator_x0(), oscillator_params(), stop, full);
    gait::sim::Simulator simulator(model, seeded);
    const auto b = simulator.run(0, 0.0, oscillator_x0(), oscillator_params(), stop, Z);
    ASSERT_TRUE(a.reached_stop() && b.reached_stop()) << a.message << b.message;
    ASSERT_TRUE(b.directional_jacobians.has_value());
    EXPECT_FALSE(b.jacobians.has_value());
    MatrixXd full_dz(n + 1, n + np);
    full_dz << a.jacobians->dxf_dx0, a.jacobians->dxf_dp, a.jacobians->dtf_dx0, a.jacobians->dtf_dp;
    MatrixXd directional(n + 1, k);
    directional << b.directional_jacobians->dxf, b.directional_jacobians->dtf;
    SCOPED_TRACE("events " + std::to_string(a.num_events));
    // Not bit for bit: the error test sees other columns, so the steps differ (tolerance 1e-11).
    expect_matrix_near(directional, full_dz * Z, 1e-6, 1e-9);
    RowVectorXd extremum(n + np);
    extremum << a.maxima[0].d_dx0, a.maxima[0].d_dp;
    expect_matrix_near(b.maxima[0].d_dseed, extremum * Z, 1e-6, 1e-9);
  }
  gait::sim::Simulator simulator(model, seeded);
  EXPECT_THROW(simulator.run(0, 0.0, oscillator_x0(), oscillator_params(), StopCondition::at_time(1.0)),
               gait::ConfigError);
  EXPECT_THROW(simulator.run(0, 0.0, oscillator_x0(), oscillator_params(), StopCondition::at_time(1.0),
                             MatrixXd::Ones(n + np, k + 1)),
               gait::ConfigError);
}

// The step map onto the section g = 0 stays on it: g(x_f(z), p) = 0 for all z, so
// dg/dx dxf/dx0 = 0 and dg/dx dxf/dp = -dg/dp (here dg/dx = e1, dg/dd = -1).
TEST(SimLinear, StepMapJacobianIsTangentToTheSection) {
  const LinearOscillator model(GuardDirection::falling);
  SimulationOptions options = tight();
  options.rel_tol = 1e-10;
  options.abs_tol = 1e-12;
  const auto r = gait::sim::simulate(model, 0, 0.0, oscillator_x0(), oscillator_params(),
                                     StopCondition::at_event(0, 0, StopCondition::Side::before_reset, 2), options);
  ASSERT_EQ(r.stop_reason, StopReason::reached_stop_event);
  const auto& j = *r.jacobians;
  const double scale = j.dxf_dx0.cwiseAbs().maxCoeff();
  EXPECT_LT(j.dxf_dx0.row(0).cwiseAbs().maxCoeff(), 1e-12 * scale);
  RowVectorXd expected = RowVectorXd::Zero(6);
  expected[5] = 1.0;
  EXPECT_LT((j.dxf_dp.row(0) - expected).cwiseAbs().maxCoeff(), 1e-12 * scale);
  // ... while the other rows are not degenerate.
  EXPECT_GT(j.dxf_dx0.bottomRows(2).cwiseAbs().maxCoeff(), 0.1);
}

// Tightening the tolerances 100x changes the step map (state and time at the 4th event, about
// 20 rad of rotation after the start) by less than K rel_tol * |step map|. The global error grows
// with the integration length: measured up to 7.6 rel_tol (BDF) and 0.95 rel_tol (Adams) for
// rel_tol in 1e-10 .. 1e-4, so K = 40 leaves a margin of 5.
TEST(SimLinear, TighterTolerancesChangeStepMapWithinToleranceBound) {
  const LinearOscillator model(GuardDirection::falling);
  const auto stop = StopCondition::at_event(0, 0, StopCondition::Side::after_reset, 4);
  for (auto method : {SimulationOptions::Method::cvodes_bdf, SimulationOptions::Method::cvodes_adams}) {
    auto step_map = [&](double rel_tol) {
      SimulationOptions o;
      o.method = method;
      o.rel_tol = rel_tol;
      o.abs_tol = rel_tol * 1e-2;
      const auto r = gait::sim::simulate(model, 0, 0.0, oscillator_x0(), oscillator_params(), stop, o);
      EXPECT_EQ(r.stop_reason, StopReason::reached_stop_event);
      VectorXd out(4);
      out << r.final_state, r.final_time;
      return out;
    };
    for (double loose_tol : {1e-5, 1e-8}) {
      const VectorXd loose = step_map(loose_tol), tighter = step_map(loose_tol / 100);
      EXPECT_LT((loose - tighter).cwiseAbs().maxCoeff(), 40 * loose_tol * tighter.cwiseAbs().maxCoeff());
    }
  }
}

TEST(SimLinear, IdentityResetSwitchJumpsSensitivitiesAsClosedForm) {
  const SpeedSwitch model;
  const double a = 0.7, s = 1.3, b = 0.4, T = 3.0;
  const VectorXd p = (VectorXd(3) << a, s, b).finished();
  const VectorXd x0 = (VectorXd(2) << 0.2, -0.1).finished();
  const auto result = gait::sim::simulate(model, 0, 0.0, x0, p, StopCondition::at_time(T), tight());
  ASSERT_EQ(result.stop_reason, StopReason::reached_stop_time) << result.message;
  ASSERT_EQ(result.events.size(), 1u);
  EXPECT_EQ(result.events[0].x_plus, result.events[0].x_minus);  // the state is continuous
  EXPECT_EQ(result.final_domain, 1);

  // Closed form, z = (x1_0, x2_0, a, s, b).
  const double tau = (s - x0[0]) / a, u = T - tau;
  const RowVectorXd dtau = (RowVectorXd(5) << -1 / a, 0, -tau / a, 1 / a, 0).finished();
  const RowVectorXd du = -dtau;
  const double x2_switch = x0[1] + x0[0] * tau + 0.5 * a * tau * tau;
  RowVectorXd dx2_switch = s * dtau;  // d/dtau of x2 at the switch is x1 = s
  dx2_switch[0] += tau;
  dx2_switch[1] += 1;
  dx2_switch[2] += 0.5 * tau * tau;
  const double x1_T = s * std::exp(b * u), x2_T = x2_switch * std::exp(-u);
  RowVectorXd dx1_T = x1_T * b * du;
  dx1_T[3] += std::exp(b * u);
  dx1_T[4] += x1_T * u;
  const RowVectorXd dx2_T = std::exp(-u) * dx2_switch - x2_T * du;

  EXPECT_NEAR(result.events[0].time, tau, 1e-10);
  EXPECT_NEAR(result.final_state[0], x1_T, 1e-9);
  EXPECT_NEAR(result.final_state[1], x2_T, 1e-9);
  MatrixXd expected(3, 5);
  expected << dx1_T, dx2_T, RowVectorXd::Zero(5);
  expect_matrix_near(dz(*result.jacobians), expected, 1e-6, 1e-9);

  // Same against central differences, and the step map at the switch itself.
  const auto fd = gait::sim::finite_difference_step_jacobians(model, 0, 0.0, x0, p, StopCondition::at_time(T),
                                                              tight(), 1e-5);
  expect_matrix_near(dz(*result.jacobians), dz(fd), 1e-5, 1e-7);
  const auto at_switch = StopCondition::at_event(0, 0, StopCondition::Side::after_reset);
  const auto step = gait::sim::simulate(model, 0, 0.0, x0, p, at_switch, tight());
  ASSERT_EQ(step.stop_reason, StopReason::reached_stop_event);
  EXPECT_NEAR(step.jacobians->dtf_dx0[0], dtau[0], 1e-9);
  EXPECT_NEAR(step.jacobians->dtf_dp[0], dtau[2], 1e-9);
  EXPECT_NEAR(step.jacobians->dxf_dp(1, 0), dx2_switch[2], 1e-8);
}

TEST(SimLinear, TimeDependentGuardUsesItsTimePartial) {
  const TimedSwitch model;
  const double alpha = -0.4, beta = 0.9, Ts = 1.2, T = 2.5, x0 = 1.7;
  const VectorXd p = (VectorXd(3) << alpha, beta, Ts).finished();
  const auto result =
      gait::sim::simulate(model, 0, 0.0, VectorXd::Constant(1, x0), p, StopCondition::at_time(T), tight());
  ASSERT_EQ(result.stop_reason, StopReason::reached_stop_time) << result.message;
  ASSERT_EQ(result.num_events, 1);
  EXPECT_NEAR(result.events[0].time, Ts, 1e-12);
  const double xT = x0 * std::exp(alpha * Ts + beta * (T - Ts));
  EXPECT_NEAR(result.final_state[0], xT, 1e-9 * xT);
  MatrixXd expected(2, 4);
  expected << xT / x0, xT * Ts, xT * (T - Ts), xT * (alpha - beta), 0, 0, 0, 0;
  expect_matrix_near(dz(*result.jacobians), expected, 1e-6, 1e-8);
  // The step map at the switch: tf = T_s exactly, so dtf/dT_s = 1 and dtf/dx0 = 0.
  const auto step = gait::sim::simulate(model, 0, 0.0, VectorXd::Constant(1, x0), p,
                                        StopCondition::at_event(0, 0), tight());
  EXPECT_NEAR(step.jacobians->dtf_dp[2], 1.0, 1e-12);
  EXPECT_NEAR(step.jacobians->dtf_dx0[0], 0.0, 1e-12);
  EXPECT_NEAR(step.jacobians->dxf_dp(0, 2), alpha * x0 * std::exp(alpha * Ts), 1e-8);
}

}  // namespace
