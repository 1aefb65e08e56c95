// Virtual constraints with correction polynomials (gait/hzd/virtual_constraints.hpp) and the
// controllers (gait/hzd/controller.hpp), without a robot: every derivative is checked against
// finite differences or an independent formula.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gait/control/bezier.hpp"
#include "gait/errors.hpp"
#include "gait/hzd/controller.hpp"
#include "gait/hzd/virtual_constraints.hpp"
#include "gait/numerics/finite_difference.hpp"

namespace {

using gait::hzd::CorrectionMemory;
using gait::hzd::VirtualConstraintEvaluation;
using gait::hzd::VirtualConstraintParameters;
using gait::hzd::VirtualConstraintStructure;

/// A structure on 5 coordinates: 3 outputs, phase θ = 0.7 q0 − q3 + 0.2, degree 4.
VirtualConstraintStructure make_structure() {
  VirtualConstraintStructure s;
  s.output_matrix = Eigen::MatrixXd::Zero(3, 5);
  s.output_matrix(0, 1) = 1.0;
  s.output_matrix(1, 2) = 1.0;
  s.output_matrix(1, 4) = 0.5;
  s.output_matrix(2, 0) = -1.0;
  s.output_matrix(2, 4) = 1.0;
  s.output_offset = Eigen::Vector3d(0.1, -0.2, 0.0);
  s.phase_gradient = Eigen::VectorXd::Zero(5);
  s.phase_gradient[0] = 0.7;
  s.phase_gradient[3] = -1.0;
  s.phase_offset = 0.2;
  s.degree = 4;
  return s;
}

VirtualConstraintParameters<double> make_parameters() {
  VirtualConstraintParameters<double> p;
  p.alpha.resize(3, 5);
  p.alpha << 0.3, 0.1, -0.2, 0.4, 0.5,  //
      -0.1, 0.2, 0.6, 0.1, 0.0,          //
      0.5, 0.4, 0.2, -0.3, -0.1;
  p.theta_plus = 0.4;
  p.theta_minus = -0.3;
  return p;
}

Eigen::VectorXd configuration_at_phase(const VirtualConstraintStructure& s, double theta) {
  Eigen::VectorXd q(5);
  q << 0.2, -0.3, 0.4, 0.0, 0.25;
  q[3] = (0.7 * q[0] + s.phase_offset - theta);  // θ = 0.7 q0 − q3 + 0.2
  return q;
}

VirtualConstraintEvaluation<double> evaluate(const VirtualConstraintStructure& s, const VirtualConstraintParameters<double>& p,
                                             const CorrectionMemory<double>& c, const Eigen::VectorXd& q,
                                             const Eigen::VectorXd& dq) {
  VirtualConstraintEvaluation<double> e;
  gait::hzd::evaluate_virtual_constraints<double>(s, p, c, q, dq, e);
  return e;
}

TEST(HzdVirtualConstraints, OutputsMatchTheBezierDefinition) {
  const auto s = make_structure();
  const auto p = make_parameters();
  const Eigen::VectorXd q = configuration_at_phase(s, 0.1);
  Eigen::VectorXd dq(5);
  dq << 0.3, -0.2, 0.5, 0.9, -0.4;
  const auto e = evaluate(s, p, {}, q, dq);
  // Independent evaluation: s from θ, h_d by de Casteljau.
  const double theta = 0.7 * q[0] - q[3] + 0.2;
  EXPECT_NEAR(e.theta, theta, 1e-15);
  const double sv = (theta - 0.4) / (-0.3 - 0.4);
  EXPECT_NEAR(e.s, sv, 1e-15);
  for (int i = 0; i < 3; ++i) {
    Eigen::VectorXd c = p.alpha.row(i).transpose();
    for (int r = 1; r <= 4; ++r)
      for (int k = 0; k + r <= 4; ++k) c[k] = (1 - sv) * c[k] + sv * c[k + 1];
    const double hq = s.output_matrix.row(i).dot(q) + s.output_offset[i];
    EXPECT_NEAR(e.y[i], hq - c[0], 1e-14) << "output " << i;
  }
}

TEST(HzdVirtualConstraints, JacobianVelocityAndAccelerationMatchFiniteDifferences) {
  const auto s = make_structure();
  const auto p = make_parameters();
  Eigen::VectorXd q = configuration_at_phase(s, 0.05);
  Eigen::VectorXd dq(5), ddq(5);
  dq << 0.3, -0.2, 0.5, 0.9, -0.4;
  ddq << -1.0, 0.4, 2.0, -0.3, 0.8;
  // A correction memory that is active here (s_e below the current s, within the blend).
  CorrectionMemory<double> c;
  c.active = true;
  c.error = Eigen::Vector3d(0.05, -0.02, 0.1);
  c.error_slope = Eigen::Vector3d(0.3, 0.1, -0.2);
  c.s_entry = 0.3;
  c.width = 0.5;
  c.degree = 4;
  for (const bool corrected : {false, true}) {
    CorrectionMemory<double> used = corrected ? c : CorrectionMemory<double>{};
    const auto e = evaluate(s, p, used, q, dq);
    ASSERT_GT(e.s, 0.3);
    ASSERT_LT(e.s, 0.8);
    // J_y = ∂y/∂q.
    const Eigen::MatrixXd J = gait::numerics::central_difference_jacobian(
        [&](const Eigen::VectorXd& qq, Eigen::VectorXd& y) { y = evaluate(s, p, used, qq, dq).y; }, q, 3, 1e-6);
    EXPECT_LT(gait::numerics::max_relative_error(e.jacobian, J, 1e-6), 1e-7) << "corrected " << corrected;
    // ẏ = d/dt y(q + t q̇) and ÿ = d²/dt² y(q + t q̇ + t² q̈/2) = J q̈ + v.
    const double h = 1e-4;
    auto y_at = [&](double t) { return evaluate(s, p, used, q + t * dq + 0.5 * t * t * ddq, dq).y; };
    const Eigen::VectorXd ydot_fd = (y_at(h) - y_at(-h)) / (2 * h);
    const Eigen::VectorXd yddot_fd = (y_at(h) - 2 * y_at(0) + y_at(-h)) / (h * h);
    EXPECT_LT((e.y_dot - ydot_fd).norm(), 1e-7);
    EXPECT_LT((e.jacobian * ddq + e.velocity_term - yddot_fd).norm(), 1e-5);
  }
}

TEST(HzdVirtualConstraints, CorrectionMemoryCancelsTheErrorAtEntryAndVanishesAfterTheBlend) {
  const auto s = make_structure();
  const auto p = make_parameters();
  const Eigen::VectorXd q = configuration_at_phase(s, 0.3);
  Eigen::VectorXd dq(5);
  dq << 0.3, -0.2, 0.5, -0.9, -0.4;  // θ̇ = 0.21 + 0.9 > 0 while θ⁻ < θ⁺: s decreases; flip it
  dq[3] = 1.5;                        // θ̇ = 0.21 − 1.5 < 0, s increases
  Eigen::VectorXd error, slope;
  double s_entry = 0.0;
  gait::hzd::correction_memory<double>(s, p, q, dq, 1e-3, error, slope, s_entry);
  const auto nominal = evaluate(s, p, {}, q, dq);
  EXPECT_GT(nominal.y.norm(), 1e-2);  // the state is off the nominal constraint
  CorrectionMemory<double> c;
  c.active = true;
  c.error = error;
  c.error_slope = slope;
  c.s_entry = s_entry;
  c.width = 0.4;
  c.degree = 4;
  const auto corrected = evaluate(s, p, c, q, dq);
  EXPECT_LT(corrected.y.norm(), 1e-14);
  EXPECT_LT(corrected.y_dot.norm(), 1e-13);
  // From s_e + w on the corrected outputs equal the nominal ones.
  const Eigen::VectorXd q_late = configuration_at_phase(s, 0.4 + (s_entry + c.width + 0.01) * (-0.7));
  const auto late = evaluate(s, p, c, q_late, dq);
  const auto late_nominal = evaluate(s, p, {}, q_late, dq);
  ASSERT_GT(late.s, s_entry + c.width);
  EXPECT_EQ((late.y - late_nominal.y).norm(), 0.0);
  // Just before the blend ends the correction is small but not zero: C² (degree 4) decay.
  const Eigen::VectorXd q_before = configuration_at_phase(s, 0.4 + (s_entry + 0.95 * c.width) * (-0.7));
  const auto before = evaluate(s, p, c, q_before, dq);
  const auto before_nominal = evaluate(s, p, {}, q_before, dq);
  const double gap = (before.y - before_nominal.y).norm();
  EXPECT_GT(gap, 0.0);
  EXPECT_LT(gap, 1e-2 * error.norm());
}

TEST(HzdVirtualConstraints, OutsideThePhaseRangeTheConstraintFollowsItsSecondOrderExpansion) {
  const auto s = make_structure();
  const auto p = make_parameters();
  const Eigen::VectorXd dq = Eigen::VectorXd::Zero(5);
  const double span = p.theta_minus - p.theta_plus;
  const gait::control::Bezier<double> curve(p.alpha);
  for (const double end : {0.0, 1.0}) {
    const double ds = end == 1.0 ? 0.2 : -0.15;
    const Eigen::VectorXd q_end = configuration_at_phase(s, p.theta_plus + end * span);
    const Eigen::VectorXd q_out = configuration_at_phase(s, p.theta_plus + (end + ds) * span);
    const auto at_end = evaluate(s, p, {}, q_end, dq);
    const auto outside = evaluate(s, p, {}, q_out, dq);
    ASSERT_NEAR(outside.s, end + ds, 1e-14);
    // y(s) − y(end) = H Δq − (h'(end) Δs + h''(end) Δs²/2).
    const Eigen::VectorXd expected = s.output_matrix * (q_out - q_end) -
                                     (curve.d_ds(end) * ds + 0.5 * curve.d2_ds2(end) * ds * ds);
    EXPECT_LT((outside.y - at_end.y - expected).norm(), 1e-12) << "end " << end;
    // Continuity of h'' across the end: the velocity term just inside and just outside agree.
    Eigen::VectorXd moving(5);
    moving << 0.0, 0.0, 0.0, -1.0, 0.0;  // θ̇ = 1
    const auto inside = evaluate(s, p, {}, configuration_at_phase(s, p.theta_plus + (end - 1e-9 * (ds > 0 ? 1 : -1)) * span), moving);
    const auto beyond = evaluate(s, p, {}, configuration_at_phase(s, p.theta_plus + (end + 1e-9 * (ds > 0 ? 1 : -1)) * span), moving);
    EXPECT_LT((inside.velocity_term - beyond.velocity_term).norm(), 1e-6);
  }
}

// ---- controllers ----

gait::hzd::OutputDynamics<double> random_output_dynamics(int p, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  gait::hzd::OutputDynamics<double> d;
  d.y.resize(p);
  d.y_dot.resize(p);
  d.drift.resize(p);
  d.decoupling.resize(p, p);
  for (int i = 0; i < p; ++i) {
    d.y[i] = u(rng);
    d.y_dot[i] = u(rng);
    d.drift[i] = 5 * u(rng);
    for (int j = 0; j < p; ++j) d.decoupling(i, j) = u(rng) + (i == j ? 3.0 : 0.0);
  }
  return d;
}

TEST(HzdControllers, EveryControllerProducesItsDocumentedOutputAcceleration) {
  const gait::hzd::ControllerGains gains{0.05, 1.3, 2.1};
  const auto d = random_output_dynamics(4, 7);
  for (const auto& kind : gait::hzd::controller_kinds()) {
    const auto controller = gait::hzd::make_controller(kind, gains);
    EXPECT_EQ(controller->name(), kind);
    Eigen::VectorXd u;
    controller->output_inputs(d, u);
    ASSERT_EQ(u.size(), 4);
    // ÿ = L_f² h + L_g L_f h u.
    const Eigen::VectorXd yddot = d.drift + d.decoupling * u;
    const Eigen::VectorXd feedback = gains.kp / (gains.epsilon * gains.epsilon) * d.y + gains.kd / gains.epsilon * d.y_dot;
    const Eigen::VectorXd expected = controller->cancels_drift() ? Eigen::VectorXd(-feedback) : Eigen::VectorXd(d.drift - feedback);
    EXPECT_LT((yddot - expected).norm(), 1e-10 * expected.norm()) << kind;
  }
}

TEST(HzdControllers, AutoDiffInputsMatchFiniteDifferences) {
  const gait::hzd::ControllerGains gains{0.1, 1.0, 2.0};
  const auto d = random_output_dynamics(3, 11);
  // Variables: y, ẏ, drift, decoupling (3 + 3 + 3 + 9 = 18).
  Eigen::VectorXd z(18);
  z << d.y, d.y_dot, d.drift, Eigen::Map<const Eigen::VectorXd>(d.decoupling.data(), 9);
  auto unpack = [](const auto& v, auto& out) {
    using S = std::decay_t<decltype(v[0])>;
    out.y = v.segment(0, 3);
    out.y_dot = v.segment(3, 3);
    out.drift = v.segment(6, 3);
    out.decoupling = Eigen::Map<const Eigen::Matrix<S, 3, 3>>(v.data() + 9);
  };
  for (const auto& kind : gait::hzd::controller_kinds()) {
    const auto controller = gait::hzd::make_controller(kind, gains);
    gait::hzd::Vector<gait::hzd::ADScalar> za(18);
    for (int i = 0; i < 18; ++i) za[i] = gait::hzd::ad_variable(z[i], 18, i);
    gait::hzd::OutputDynamics<gait::hzd::ADScalar> da;
    unpack(za, da);
    gait::hzd::Vector<gait::hzd::ADScalar> ua;
    controller->output_inputs(da, ua);
    Eigen::MatrixXd J(3, 18);
    for (int i = 0; i < 3; ++i) J.row(i) = gait::hzd::ad_gradient(ua[i], 18).transpose();
    const Eigen::MatrixXd J_fd = gait::numerics::central_difference_jacobian(
        [&](const Eigen::VectorXd& zz, Eigen::VectorXd& u) {
          gait::hzd::OutputDynamics<double> dd;
          unpack(zz, dd);
          controller->output_inputs(dd, u);
        },
        z, 3, 1e-6);
    EXPECT_LT(gait::numerics::max_relative_error(J, J_fd, 1e-8), 1e-6) << kind;
  }
}

TEST(HzdControllers, FactoryRejectsUnknownNamesAndBadGains) {
  EXPECT_THROW(gait::hzd::make_controller("lqr", {}), gait::ConfigError);
  EXPECT_THROW(gait::hzd::make_controller("pd", {0.0, 1.0, 2.0}), gait::ConfigError);
  EXPECT_THROW(gait::hzd::make_controller("pd", {0.1, -1.0, 2.0}), gait::ConfigError);
  try {
    gait::hzd::make_controller("lqr", {});
  } catch (const gait::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("io_linearization"), std::string::npos);
  }
}

}  // namespace
