// The RABBIT walking closed loop (problems/rabbit_walking.toml): one domain, one impact with
// relabelling. Zero-dynamics invariance, hybrid invariance (correction polynomials, and exactly
// by the leading Bézier coefficients), Jacobians and step sensitivities against finite differences.
#include <gtest/gtest.h>

#include "gait/control/bezier.hpp"
#include "gait/hzd/problem.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "gait/sim/simulate.hpp"
#include "test_hzd_support.hpp"

namespace {

using namespace gait;

class RabbitWalking : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    problem_ = new hzd::Problem(hzd::load_problem(hzd::testing::problem_path("rabbit_walking.toml")));
  }
  static void TearDownTestSuite() {
    delete problem_;
    problem_ = nullptr;
  }
  const hzd::ClosedLoop& loop() const { return *problem_->closed_loop; }
  const Eigen::VectorXd& p() const { return problem_->gait.parameters; }
  int impact() const { return hzd::testing::guard(loop(), 0, "heel_strike"); }
  sim::StopCondition step(sim::StopCondition::Side side = sim::StopCondition::Side::after_reset) const {
    return sim::StopCondition::at_event(0, impact(), side);
  }
  static hzd::Problem* problem_;
};

hzd::Problem* RabbitWalking::problem_ = nullptr;

TEST_F(RabbitWalking, OneStepWithImpactStaysOnTheZeroDynamicsManifoldUntilTheImpact) {
  const auto [d, x0] = hzd::initial_state(loop(), problem_->gait);
  ASSERT_EQ(loop().num_domains(), 1);
  sim::SimulationOptions o;
  o.rel_tol = 1e-10;
  o.abs_tol = 1e-12;
  o.sample_dt = 0.002;
  const auto r = sim::simulate(loop(), d, 0.0, x0, p(), step(sim::StopCondition::Side::before_reset), o);
  ASSERT_EQ(r.stop_reason, sim::StopReason::reached_stop_event) << r.message << r.terminal_reason;
  double worst = 0.0;
  for (const auto& segment : r.segments)
    for (Eigen::Index k = 0; k < segment.size(); ++k)
      worst = std::max(worst, loop().evaluate(0, segment.states().col(k), p()).y.cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 1e-8);
  // The step ends with the swing toe on the ground ahead of the stance toe.
  const int toe_sw = loop().plant().description().point_index("toe_sw");
  const int n = loop().state_layout().num_coordinates;
  const auto toe = loop().plant().point_position(toe_sw, Eigen::VectorXd(r.final_state.head(n)));
  EXPECT_NEAR(toe[1], 0.0, 1e-9);
  EXPECT_GT(toe[0], 0.2);
}

TEST_F(RabbitWalking, ImpactRelabelsReOriginsAndTheCorrectionCancelsTheOutputError) {
  const auto [d, x0] = hzd::initial_state(loop(), problem_->gait);
  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = sim::simulate(loop(), d, 0.0, x0, p(), step(), o);
  ASSERT_EQ(r.events.size(), 1u);
  const auto& ev = r.events[0];
  const auto& s = loop().state_layout();
  const int n = s.num_coordinates;
  const auto& robot = loop().plant().description();
  // Legs swapped: the new stance hip angle is the old swing hip angle.
  EXPECT_DOUBLE_EQ(ev.x_plus[robot.coordinate_index("q_hip_st")], ev.x_minus[robot.coordinate_index("q_hip_sw")]);
  EXPECT_DOUBLE_EQ(ev.x_plus[robot.coordinate_index("q_knee_sw")], ev.x_minus[robot.coordinate_index("q_knee_st")]);
  // The new stance toe is at the origin and at rest.
  const Eigen::VectorXd q = ev.x_plus.head(n), dq = ev.x_plus.segment(n, n);
  const int toe = robot.point_index("toe_st");
  EXPECT_NEAR(loop().plant().point_position(toe, q).norm(), 0.0, 1e-9);
  EXPECT_LT(loop().plant().point_velocity(toe, q, dq).norm(), 1e-10);
  EXPECT_GT(ev.x_plus[s.memory_step_length], 0.2);
  // The correction polynomial starts the new step on its (corrected) zero-dynamics manifold.
  const auto e = loop().evaluate(0, ev.x_plus, p());
  // (the impact changes the velocities off the nominal constraint: a nonzero error slope was stored)
  EXPECT_GT(ev.x_plus.segment(s.memory_error_slope, s.max_outputs).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT(e.y.cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT(e.y_dot.cwiseAbs().maxCoeff(), 1e-9);
}

TEST_F(RabbitWalking, LeadingCoefficientsFromTheImpactMakeTheNextStepHybridInvariant) {
  // Hybrid invariance on the orbit without correction polynomials (SPEC §4): α₀ = H q⁺,
  // α₁ = α₀ + H q̇⁺ (θ⁻ − θ⁺)/(M θ̇⁺). Then the nominal output and its rate vanish after the impact.
  const auto [d, x0] = hzd::initial_state(loop(), problem_->gait);
  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = sim::simulate(loop(), d, 0.0, x0, p(), step(), o);
  ASSERT_EQ(r.events.size(), 1u);
  const Eigen::VectorXd& xp = r.events[0].x_plus;
  const auto& structure = loop().constraint_structure(0);
  const int n = structure.num_coordinates();
  const Eigen::VectorXd q = xp.head(n), dq = xp.segment(n, n);
  const auto vcp = loop().constraint_parameters(0, p());
  const double theta_dot = structure.phase_gradient.dot(dq);
  // The impact happens at θ = θ⁺ only on the orbit; move θ⁺ to the post-impact phase (s⁺ = 0).
  Eigen::VectorXd p2 = p();
  const auto& layout = loop().parameter_layout();
  p2[layout.entry("theta.single_support.plus")] = structure.phase_gradient.dot(q) + structure.phase_offset;
  const auto lead2 = control::leading_coefficients_from_transition<double>(
      structure.output_matrix * q + structure.output_offset, structure.output_matrix * dq,
      p2[layout.entry("theta.single_support.plus")], vcp.theta_minus, theta_dot, structure.degree);
  const auto& dc = loop().description().domains[0];
  for (int i = 0; i < dc.num_outputs(); ++i) {
    p2[layout.entry("alpha.single_support." + dc.outputs[static_cast<size_t>(i)].name + ".0")] = lead2.alpha0[i];
    p2[layout.entry("alpha.single_support." + dc.outputs[static_cast<size_t>(i)].name + ".1")] = lead2.alpha1[i];
  }
  Eigen::VectorXd x = xp;
  loop().set_correction_memory(0, x, p2);
  const auto e = loop().evaluate(0, x, p2);
  EXPECT_LT(e.nominal_error.cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(e.y_dot.cwiseAbs().maxCoeff(), 1e-10);
  // On the manifold the correction memory is (numerically) zero.
  const auto& s = loop().state_layout();
  EXPECT_LT(x.segment(s.memory_error, 2 * s.max_outputs).cwiseAbs().maxCoeff(), 1e-10);
}

TEST_F(RabbitWalking, JacobiansMatchFiniteDifferences) {
  const auto [d, x0] = hzd::initial_state(loop(), problem_->gait);
  sim::SimulationOptions o;
  o.sample_dt = 0.01;
  const auto r = sim::simulate(loop(), d, 0.0, x0, p(), step(), o);
  ASSERT_EQ(r.events.size(), 1u);
  const auto& segment = r.segments.front();
  const Eigen::VectorXd x = segment.states().col(segment.size() / 2);
  Eigen::MatrixXd dfdx, dfdp;
  loop().flow_jacobians(0, 0.0, x, p(), dfdx, dfdp);
  const auto fd = hzd::testing::fd_flow(loop(), 0, x, p());
  EXPECT_LT(hzd::testing::relative_error_on_significant_entries(dfdx, fd.dfdx, 1e-6), 1e-6);
  EXPECT_LT(hzd::testing::relative_error_on_significant_entries(dfdp, fd.dfdp, 1e-6), 1e-6);
  for (int g = 0; g < loop().num_guards(0); ++g) {
    Eigen::RowVectorXd dgdx, dgdp;
    loop().guard_gradients(0, g, 0.0, x, p(), dgdx, dgdp);
    const auto gfd = hzd::testing::fd_guard(loop(), 0, g, x, p());
    EXPECT_LT(numerics::max_relative_error(dgdx, gfd.dgdx, 1e-6), 1e-6) << loop().guard_name(0, g);
  }
  const auto& ev = r.events[0];
  Eigen::MatrixXd rx, rp;
  loop().reset_jacobians(0, ev.guard, ev.x_minus, p(), rx, rp);
  const auto rfd = hzd::testing::fd_reset(loop(), 0, ev.guard, ev.x_minus, p());
  EXPECT_LT(hzd::testing::relative_error_on_significant_entries(rx, rfd.dx_plus_dx, 1e-6), 1e-6);
  EXPECT_LT(hzd::testing::relative_error_on_significant_entries(rp, rfd.dx_plus_dp, 1e-6), 1e-6);
}

TEST_F(RabbitWalking, StepSensitivitiesMatchCentralDifferences) {
  const auto [d, x0] = hzd::initial_state(loop(), problem_->gait);
  const auto exact = sim::step_jacobians(loop(), d, 0.0, x0, p(), step(), hzd::testing::tight_options(true),
                                         sim::JacobianMethod::exact_sensitivities);
  // Every column: the initial state (configuration, velocity, memory, accumulators) and every
  // parameter (Bézier coefficients, phase range, β).
  std::vector<int> columns;
  for (int k = 0; k < loop().state_dim() + loop().param_dim(); ++k) columns.push_back(k);
  const auto check = hzd::testing::check_step_sensitivities(loop(), d, x0, p(), step(), exact, columns,
                                                            hzd::testing::tight_options(), 1e-4, 1e-4);
  EXPECT_LT(check.worst_resolved, 1e-5) << check.worst_entry;
  EXPECT_LE(check.worst_excess, 0.0);
  EXPECT_GT(check.resolved, 0.5 * check.significant) << check.resolved << " of " << check.significant;
}

TEST_F(RabbitWalking, AStrongBackwardPushIsReportedAsAFall) {
  auto [d, x0] = hzd::initial_state(loop(), problem_->gait);
  const auto& s = loop().state_layout();
  // A state with the stance leg rotating backwards: the robot falls back.
  x0.segment(s.dq_offset, s.num_coordinates) *= -1.0;
  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = sim::simulate(loop(), d, 0.0, x0, p(), step(), o);
  EXPECT_EQ(r.stop_reason, sim::StopReason::terminal_guard) << sim::to_string(r.stop_reason);
  EXPECT_EQ(r.terminal_reason.rfind("fall:", 0), 0u) << r.terminal_reason;
}

}  // namespace
