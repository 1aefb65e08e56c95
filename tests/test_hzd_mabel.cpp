// The MABEL running closed loop (problems/mabel_running.toml): zero-dynamics invariance, hybrid
// invariance by correction polynomials, flow/guard/reset Jacobians and the step sensitivities
// against finite differences, tolerance convergence, fall detection, every controller.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "gait/hzd/problem.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "gait/sim/simulate.hpp"
#include "test_hzd_support.hpp"

namespace {

using namespace gait;
using hzd::testing::domain;
using hzd::testing::guard;

class MabelRunning : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    problem_ = new hzd::Problem(hzd::load_problem(hzd::testing::problem_path("mabel_running.toml")));
  }
  static void TearDownTestSuite() {
    delete problem_;
    problem_ = nullptr;
  }

  const hzd::ClosedLoop& loop() const { return *problem_->closed_loop; }
  const Eigen::VectorXd& p() const { return problem_->gait.parameters; }
  std::pair<int, Eigen::VectorXd> start() const { return hzd::initial_state(loop(), problem_->gait); }
  int flight() const { return domain(loop(), "flight"); }
  int touchdown() const { return guard(loop(), flight(), "touchdown"); }

  /// One full step from the hand-built initial state: stance → flight → stance.
  sim::SimulationResult one_step(const sim::SimulationOptions& options, const Eigen::VectorXd* x0 = nullptr,
                                 const Eigen::VectorXd* params = nullptr) const {
    const auto [d, x_start] = start();
    return sim::simulate(loop(), d, 0.0, x0 ? *x0 : x_start, params ? *params : p(),
                         sim::StopCondition::at_event(flight(), touchdown()), options);
  }

  static sim::SimulationOptions sampled_every_10_ms() {
    sim::SimulationOptions o;
    o.sample_dt = 0.01;
    return o;
  }

  static hzd::Problem* problem_;
};

hzd::Problem* MabelRunning::problem_ = nullptr;

TEST_F(MabelRunning, ParameterLayoutFollowsTheControllerDescription) {
  const auto& layout = loop().parameter_layout();
  // Stance: 3 outputs, degree 5; flight: 4 outputs, degree 6; two subphases with one vc input; β of eq. 82.
  EXPECT_EQ(layout.block("alpha.stance").size, 3 * 6);
  EXPECT_EQ(layout.block("alpha.flight").size, 4 * 7);
  EXPECT_EQ(layout.block("theta.stance").size, 2);
  EXPECT_EQ(layout.block("switch.stance").size, 1);
  EXPECT_EQ(layout.block("vc.stance_compression").size, 2);
  EXPECT_EQ(layout.block("vc.stance_decompression").size, 2);
  EXPECT_EQ(layout.block("beta").size, 7);
  EXPECT_EQ(layout.size(), 18 + 28 + 2 + 2 + 1 + 2 + 2 + 7);
  // vec(α) column-major: coefficient k of output i at i + p k.
  EXPECT_EQ(layout.entry("alpha.stance.q_Tor.3"), layout.block("alpha.stance").offset + 2 + 3 * 3);
  EXPECT_THROW(layout.entry("alpha.stance.q_Tor.9"), ConfigError);
  EXPECT_EQ(loop().num_domains(), 3);
  EXPECT_EQ(loop().domain_name(0), "stance_compression");
  EXPECT_EQ(loop().domain_name(1), "stance_decompression");
  EXPECT_EQ(loop().domain_name(2), "flight");
}

TEST_F(MabelRunning, HandBuiltGaitCompletesAStanceFlightStanceStep) {
  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = one_step(o);
  ASSERT_EQ(r.stop_reason, sim::StopReason::reached_stop_event) << r.message << r.terminal_reason;
  ASSERT_EQ(r.events.size(), 3u);
  EXPECT_EQ(loop().domain_name(r.events[0].domain_after), "stance_decompression");
  EXPECT_EQ(loop().domain_name(r.events[1].domain_after), "flight");
  EXPECT_EQ(loop().domain_name(r.events[2].domain_after), "stance_compression");
  const auto& s = loop().state_layout();
  const double step_length = r.final_state[s.memory_step_length];
  const double stance_time = r.final_state[s.index("acc.time.stance")];
  const double flight_time = r.final_state[s.index("acc.time.flight")];
  // A running step: real flight, forward progress, the accumulated times add up to the step time.
  EXPECT_GT(step_length, 0.3);
  EXPECT_GT(flight_time, 0.05);
  EXPECT_NEAR(stance_time + flight_time, r.final_time, 1e-9);
  // After the re-origin the new stance toe is at x = 0 (and on the ground).
  const int toe = loop().plant().description().point_index("toe_st");
  const auto toe_position = loop().plant().point_position(toe, Eigen::VectorXd(r.final_state.head(s.num_coordinates)));
  EXPECT_NEAR(toe_position[0], 0.0, 1e-12);
  EXPECT_NEAR(toe_position[1], 0.0, 1e-9);
  // The re-origin shifted p_h by the step length.
  const auto& td = r.events.back();
  const int ph = loop().description().horizontal_index;
  EXPECT_NEAR(td.x_minus[ph] - td.x_plus[ph], step_length, 1e-12);
}

TEST_F(MabelRunning, StartingOnTheZeroDynamicsManifoldTheOutputsStayZeroThroughStance) {
  const auto [d, x0] = start();
  const auto e0 = loop().evaluate(d, x0, p());
  ASSERT_LT(e0.y.cwiseAbs().maxCoeff(), 1e-12);
  ASSERT_LT(e0.y_dot.cwiseAbs().maxCoeff(), 1e-12);
  sim::SimulationOptions o;
  o.rel_tol = 1e-10;
  o.abs_tol = 1e-12;
  o.sample_dt = 0.002;
  const int decompression = domain(loop(), "stance_decompression");
  const auto r = sim::simulate(loop(), d, 0.0, x0, p(),
                               sim::StopCondition::at_event(decompression, guard(loop(), decompression, "liftoff"),
                                                            sim::StopCondition::Side::before_reset),
                               o);
  ASSERT_EQ(r.stop_reason, sim::StopReason::reached_stop_event) << r.message;
  double worst = 0.0;
  int samples = 0;
  for (const auto& segment : r.segments) {
    const auto states = segment.states();
    for (Eigen::Index k = 0; k < segment.size(); ++k) {
      const auto e = loop().evaluate(segment.domain, states.col(k), p());
      worst = std::max(worst, e.y.cwiseAbs().maxCoeff());
      ++samples;
    }
  }
  EXPECT_GT(samples, 50);
  EXPECT_LT(worst, 1e-8);
  // Not trivially: the outputs' desired values move a lot during stance.
  const auto end = loop().evaluate(decompression, r.final_state, p());
  EXPECT_GT(std::abs(end.theta - e0.theta), 0.3);
}

TEST_F(MabelRunning, CorrectionPolynomialsZeroTheOutputsAfterEveryTransition) {
  sim::SimulationOptions o;
  o.sample_dt = 0.002;
  const auto r = one_step(o);
  ASSERT_EQ(r.stop_reason, sim::StopReason::reached_stop_event);
  const auto& s = loop().state_layout();
  int hybrid_transitions = 0;
  for (const auto& ev : r.events) {
    if (loop().hybrid_domain(ev.domain_before) == loop().hybrid_domain(ev.domain_after)) continue;
    ++hybrid_transitions;
    const auto e = loop().evaluate(ev.domain_after, ev.x_plus, p());
    // The transition leaves the nominal constraint (the hand-built gait is not hybrid invariant)…
    EXPECT_GT(e.nominal_error.cwiseAbs().maxCoeff(), 1e-3) << loop().domain_name(ev.domain_after);
    // …and the correction polynomial cancels it in value and rate.
    EXPECT_LT(e.y.cwiseAbs().maxCoeff(), 1e-10) << loop().domain_name(ev.domain_after);
    EXPECT_LT(e.y_dot.cwiseAbs().maxCoeff(), 1e-9) << loop().domain_name(ev.domain_after);
  }
  EXPECT_EQ(hybrid_transitions, 2);
  // From s_e + w on, the corrected outputs are the nominal ones.
  const double width = loop().description().correction_width;
  int late_samples = 0;
  for (const auto& segment : r.segments) {
    const auto states = segment.states();
    for (Eigen::Index k = 0; k < segment.size(); ++k) {
      const Eigen::VectorXd x = states.col(k);
      const auto e = loop().evaluate(segment.domain, x, p());
      if (e.s < x[s.memory_s_entry] + width) continue;
      ++late_samples;
      EXPECT_EQ((e.y - e.nominal_error).cwiseAbs().maxCoeff(), 0.0);
    }
  }
  EXPECT_GT(late_samples, 20);
}

TEST_F(MabelRunning, WithoutCorrectionPolynomialsTransitionsLeaveOutputErrors) {
  hzd::ClosedLoopOptions options;
  options.correction_polynomials = false;
  const hzd::ClosedLoop plain(problem_->plant, loop().description(), options);
  const auto [d, x0] = start();
  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = sim::simulate(plain, d, 0.0, x0, p(), sim::StopCondition::at_event(flight(), touchdown()), o);
  ASSERT_GE(r.events.size(), 2u);
  const auto& liftoff = r.events[1];
  const auto e = plain.evaluate(liftoff.domain_after, liftoff.x_plus, p());
  EXPECT_GT(e.y.cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_EQ((e.y - e.nominal_error).norm(), 0.0);
}

/// States inside each domain, taken from a simulated step.
std::vector<std::pair<int, Eigen::VectorXd>> states_in_every_domain(const hzd::ClosedLoop& loop,
                                                                    const sim::SimulationResult& r) {
  std::vector<std::pair<int, Eigen::VectorXd>> out;
  std::vector<bool> seen(static_cast<size_t>(loop.num_domains()), false);
  for (const auto& segment : r.segments) {
    if (segment.size() < 3 || seen[static_cast<size_t>(segment.domain)]) continue;
    seen[static_cast<size_t>(segment.domain)] = true;
    out.emplace_back(segment.domain, segment.states().col(segment.size() / 3));
  }
  return out;
}

// The finite-difference references below are Ridders extrapolations with a per-entry error
// estimate (test_hzd_support.hpp): MABEL's stiff springs put accelerations of order 1e5 next to
// entries a millionth of that in the same row, which no single difference step resolves to 1e-6
// (at h = 1e-5 rounding alone is ~1e-5 of such an entry, at h = 1e-3 truncation takes over for
// others). Every significant entry must agree within tol + 3 × its reference error; those that
// the reference resolves to a tenth of tol must agree within tol.
TEST_F(MabelRunning, FlowJacobiansMatchFiniteDifferencesInEveryDomain) {
  const auto states = states_in_every_domain(loop(), one_step(sampled_every_10_ms()));
  ASSERT_EQ(states.size(), 3u);
  for (const auto& [d, x] : states) {
    Eigen::MatrixXd dfdx, dfdp;
    loop().flow_jacobians(d, 0.0, x, p(), dfdx, dfdp);
    const auto [fd_x, fd_p] = hzd::testing::ridders_flow(loop(), d, x, p());
    hzd::testing::expect_matches(dfdx, fd_x, 1e-6, 1e-6, 0.85, "df/dx in " + loop().domain_name(d));
    hzd::testing::expect_matches(dfdp, fd_p, 1e-6, 1e-6, 0.85, "df/dp in " + loop().domain_name(d));
    // Parameters outside the domain's active set do not enter its flow.
    const auto& active = loop().active_parameters(d);
    for (int j = 0; j < loop().param_dim(); ++j)
      if (std::find(active.begin(), active.end(), j) == active.end())
        EXPECT_EQ(fd_p.value.col(j).cwiseAbs().maxCoeff(), 0.0) << loop().parameter_layout().entry_name(j);
  }
}

// The robot dynamics differentiated two directions per pass (hzd::differentiated_dynamics, what
// the flow Jacobians and the zero dynamics use) against one pass in every direction at once, in
// 2n directions (q, q̇), in an odd number of directions (a pass with one unused direction), and
// with some inputs constant (empty derivative vectors).
TEST_F(MabelRunning, PairwiseDifferentiatedDynamicsEqualOnePassInEveryDirection) {
  const auto states = states_in_every_domain(loop(), one_step(sampled_every_10_ms()));
  ASSERT_EQ(states.size(), 3u);
  const int n = loop().state_layout().num_coordinates;
  const auto& plant = loop().plant();
  for (const auto& [d, x] : states) {
    const int hybrid = loop().hybrid_domain(d);
    for (const int D : {2 * n, 2 * n - 1, 5}) {
      hzd::Vector<hzd::ADPlantScalar> q(n), dq(n);
      for (int k = 0; k < n; ++k) {
        // Direction i of q_k is (k + i) mod 3 == 0, of q̇_k (2k + i) mod 5 == 0: overlapping, uneven seeds.
        hzd::ADPlantScalar::DerType a = hzd::ADPlantScalar::DerType::Zero(D), b = a;
        for (int i = 0; i < D; ++i) {
          a[i] = (k + i) % 3 == 0 ? 1.0 : 0.0;
          b[i] = (2 * k + i) % 5 == 0 ? 0.5 : 0.0;
        }
        q[k] = hzd::ADPlantScalar(x[k], a);
        // Some velocities constant: an empty derivative vector.
        dq[k] = k % 4 == 3 ? hzd::ADPlantScalar(x[n + k]) : hzd::ADPlantScalar(x[n + k], b);
      }
      hzd::AffineDynamics<hzd::ADPlantScalar> direct, pairs;
      plant.dynamics(hybrid, q, dq, direct);
      hzd::differentiated_dynamics(plant, hybrid, q, dq, pairs);
      auto expect_equal = [&](const auto& A, const auto& B, const std::string& what) {
        ASSERT_EQ(A.rows(), B.rows()) << what;
        ASSERT_EQ(A.cols(), B.cols()) << what;
        // Roundoff of the two scalar types' evaluation orders, amplified by the conditioning of the
        // dynamics (stiff springs, light rotors) to ~2e-12 of the largest entry; a direction out of
        // place would be off by O(1).
        double scale = 0.0, value_scale = 0.0;
        for (Eigen::Index i = 0; i < A.size(); ++i) {
          scale = std::max(scale, hzd::ad_gradient(A(i), D).cwiseAbs().maxCoeff());
          value_scale = std::max(value_scale, std::abs(A(i).value()));
        }
        for (Eigen::Index i = 0; i < A.size(); ++i) {
          EXPECT_LE(std::abs(A(i).value() - B(i).value()), 1e-11 * value_scale) << what << " entry " << i;
          ASSERT_EQ(B(i).derivatives().size(), D) << what;
          EXPECT_LE((hzd::ad_gradient(A(i), D) - B(i).derivatives()).cwiseAbs().maxCoeff(), 1e-11 * scale)
              << what << " entry " << i << " in " << loop().domain_name(d) << ", " << D << " directions";
        }
      };
      expect_equal(direct.ddq_drift, pairs.ddq_drift, "ddq_drift");
      expect_equal(direct.ddq_input, pairs.ddq_input, "ddq_input");
      expect_equal(direct.lambda_drift, pairs.lambda_drift, "lambda_drift");
      expect_equal(direct.lambda_input, pairs.lambda_input, "lambda_input");
    }
  }
}

// The dynamics at (q, q̇) and at (q, 0) from one factorisation (dynamics_and_rest: the spring
// dampers, friction, velocity products and J̇ q̇ dropped at rest) against separate calls.
TEST_F(MabelRunning, DynamicsAtRestFromTheSameFactorisationEqualASeparateCall) {
  const auto states = states_in_every_domain(loop(), one_step(sampled_every_10_ms()));
  ASSERT_EQ(states.size(), 3u);
  const int n = loop().state_layout().num_coordinates;
  const auto& plant = loop().plant();
  for (const auto& [d, x] : states) {
    const int hybrid = loop().hybrid_domain(d);
    const Eigen::VectorXd q0 = x.head(n), dq0 = x.segment(n, n);
    hzd::AffineDynamics<double> moving, rest;
    plant.dynamics_and_rest(hybrid, q0, dq0, moving, rest);
    // The rest state is not the moving one: at this state's velocities the drifts differ.
    EXPECT_GT((moving.ddq_drift - rest.ddq_drift).cwiseAbs().maxCoeff(), 1e-3) << loop().domain_name(d);
    hzd::AffineDynamics<double> moving_alone;
    plant.dynamics(hybrid, q0, dq0, moving_alone);
    EXPECT_LE((moving.ddq_drift - moving_alone.ddq_drift).cwiseAbs().maxCoeff(),
              1e-11 * std::max(1.0, moving_alone.ddq_drift.cwiseAbs().maxCoeff()))
        << loop().domain_name(d);
    EXPECT_LE((rest.ddq_input - moving_alone.ddq_input).cwiseAbs().maxCoeff(),
              1e-11 * std::max(1.0, moving_alone.ddq_input.cwiseAbs().maxCoeff()))
        << loop().domain_name(d);
    hzd::AffineDynamics<double> rest_alone;
    plant.dynamics(hybrid, q0, Eigen::VectorXd::Zero(n), rest_alone);
    const double rest_scale = std::max(1.0, rest_alone.ddq_drift.cwiseAbs().maxCoeff());
    EXPECT_LE((rest.ddq_drift - rest_alone.ddq_drift).cwiseAbs().maxCoeff(), 1e-11 * rest_scale) << loop().domain_name(d);
    if (rest_alone.lambda_drift.size() > 0) {
      EXPECT_LE((rest.lambda_drift - rest_alone.lambda_drift).cwiseAbs().maxCoeff(),
                1e-11 * std::max(1.0, rest_alone.lambda_drift.cwiseAbs().maxCoeff()))
          << loop().domain_name(d);
    }
  }
}

// The residual of the equations of motion (what the zero-dynamics transcription differentiates)
// vanishes where the constrained dynamics put q̈ and λ for some inputs u, and not elsewhere; its
// derivative in two directions at once matches central differences of its values; and
// dynamics_matrices gives its Jacobian in q̈ and u.
TEST_F(MabelRunning, DynamicsResidualVanishesOnTheDynamicsAndItsDerivativesMatchDifferences) {
  const auto states = states_in_every_domain(loop(), one_step(sampled_every_10_ms()));
  ASSERT_EQ(states.size(), 3u);
  const int n = loop().state_layout().num_coordinates;
  const auto& plant = loop().plant();
  std::mt19937 generator(11);
  std::uniform_real_distribution<double> weight(-1.0, 1.0);
  for (const auto& [d, x] : states) {
    const int hybrid = loop().hybrid_domain(d);
    const std::string name = loop().domain_name(d);
    const Eigen::VectorXd q0 = x.head(n), dq0 = x.segment(n, n);
    hzd::AffineDynamics<double> dyn;
    plant.dynamics(hybrid, q0, dq0, dyn);
    const Eigen::Index m = dyn.ddq_input.cols();
    const Eigen::VectorXd u = Eigen::VectorXd::NullaryExpr(m, [&] { return 20.0 * weight(generator); });
    const Eigen::VectorXd ddq = dyn.ddq_drift + dyn.ddq_input * u, lambda = dyn.lambda_drift + dyn.lambda_input * u;
    Eigen::VectorXd force, constraint;
    plant.dynamics_residual(hybrid, q0, dq0, ddq, u, lambda, force, constraint);
    Eigen::MatrixXd mass, input;
    plant.dynamics_matrices(hybrid, q0, mass, input);
    const double force_scale = (mass * ddq).cwiseAbs().maxCoeff() + (input * u).cwiseAbs().maxCoeff();
    EXPECT_LE(force.cwiseAbs().maxCoeff(), 1e-10 * force_scale) << name;
    ASSERT_EQ(constraint.size(), lambda.size()) << name;
    if (constraint.size() > 0) {
      EXPECT_LE(constraint.cwiseAbs().maxCoeff(), 1e-10 * (1.0 + ddq.cwiseAbs().maxCoeff())) << name;
    }
    // Both residuals from one kinematics pass equal separate calls at (q, q̇) and at (q, 0).
    {
      const Eigen::VectorXd ddq_rest = 0.5 * ddq, u_rest = -u, lambda_rest = 2.0 * lambda;
      Eigen::VectorXd f1, c1, f0, c0, f_rest, c_rest;
      plant.dynamics_residuals_with_rest(hybrid, q0, dq0, ddq, u, lambda, ddq_rest, u_rest, lambda_rest, f1, c1, f0, c0);
      plant.dynamics_residual(hybrid, q0, Eigen::VectorXd::Zero(n), ddq_rest, u_rest, lambda_rest, f_rest, c_rest);
      EXPECT_LE((f1 - force).cwiseAbs().maxCoeff(), 1e-12 * force_scale) << name;
      EXPECT_LE((f0 - f_rest).cwiseAbs().maxCoeff(), 1e-12 * force_scale) << name;
      EXPECT_GT((f0 - f1).cwiseAbs().maxCoeff(), 1e-3) << name;
      if (c1.size() > 0) {
        EXPECT_LE((c1 - constraint).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + ddq.cwiseAbs().maxCoeff())) << name;
        EXPECT_LE((c0 - c_rest).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + ddq.cwiseAbs().maxCoeff())) << name;
      }
    }
    // Off the solution by δ in q̈ the force residual is D δ.
    const Eigen::VectorXd delta = Eigen::VectorXd::NullaryExpr(n, [&] { return weight(generator); });
    Eigen::VectorXd force_off, constraint_off;
    plant.dynamics_residual(hybrid, q0, dq0, Eigen::VectorXd(ddq + delta), u, lambda, force_off, constraint_off);
    EXPECT_LE((force_off - force - mass * delta).cwiseAbs().maxCoeff(), 1e-10 * force_scale) << name;
    EXPECT_GT((mass * delta).cwiseAbs().maxCoeff(), 1e-3) << name;
    // Two random directions in (q, q̇) against central differences (h = 1e-6: truncation ~1e-12,
    // roundoff ~1e-16 × scale / h). The q directions keep the domain's constraints (as the
    // zero-dynamics surface does): a locked unilateral spring sits at its rest length, where the
    // spring force has a kink.
    Eigen::MatrixXd dir_q = Eigen::MatrixXd::NullaryExpr(n, 2, [&] { return weight(generator); });
    const Eigen::MatrixXd Jc = plant.constraint_jacobian(hybrid, q0);
    if (Jc.rows() > 0) dir_q -= Jc.transpose() * (Jc * Jc.transpose()).ldlt().solve(Jc * dir_q);
    const Eigen::MatrixXd dir_dq = Eigen::MatrixXd::NullaryExpr(n, 2, [&] { return weight(generator); });
    hzd::Vector<hzd::ADPairScalar> q2(n), dq2(n), ddq2(n), force2, constraint2;
    for (int k = 0; k < n; ++k) {
      q2[k] = hzd::ADPairScalar(q0[k], dir_q.row(k).transpose());
      dq2[k] = hzd::ADPairScalar(dq0[k], dir_dq.row(k).transpose());
      ddq2[k] = hzd::ADPairScalar(ddq[k]);
    }
    plant.dynamics_residual(hybrid, q2, dq2, ddq2, u, lambda, force2, constraint2);
    const double h = 1e-6;
    for (int e = 0; e < 2; ++e) {
      Eigen::VectorXd fp, cp, fm, cm;
      plant.dynamics_residual(hybrid, Eigen::VectorXd(q0 + h * dir_q.col(e)), Eigen::VectorXd(dq0 + h * dir_dq.col(e)),
                              ddq, u, lambda, fp, cp);
      plant.dynamics_residual(hybrid, Eigen::VectorXd(q0 - h * dir_q.col(e)), Eigen::VectorXd(dq0 - h * dir_dq.col(e)),
                              ddq, u, lambda, fm, cm);
      const Eigen::VectorXd fd_force = (fp - fm) / (2 * h), fd_constraint = (cp - cm) / (2 * h);
      const double scale = 1.0 + fd_force.cwiseAbs().maxCoeff();
      for (int k = 0; k < n; ++k)
        EXPECT_NEAR(force2[k].derivatives()[e], fd_force[k], 1e-6 * scale) << name << " force " << k << " direction " << e;
      for (Eigen::Index r = 0; r < constraint2.size(); ++r)
        EXPECT_NEAR(constraint2[r].derivatives()[e], fd_constraint[r], 1e-6 * (1.0 + fd_constraint.cwiseAbs().maxCoeff()))
            << name << " constraint " << r << " direction " << e;
    }
  }
}

// The reset along a few directions (ClosedLoop::reset on ADLoopScalar, what the zero-dynamics
// transcription uses) against reset_jacobians applied to the same directions.
TEST_F(MabelRunning, ResetAlongDirectionsEqualsItsJacobiansAppliedToThem) {
  sim::SimulationOptions o;
  o.sample_dt = 0.01;
  const auto r = one_step(o);
  ASSERT_EQ(r.events.size(), 3u);
  std::mt19937 generator(7);
  std::uniform_real_distribution<double> weight(-1.0, 1.0);
  const int D = 7;
  for (const auto& ev : r.events) {
    const Eigen::Index nx = ev.x_minus.size(), np = p().size();
    const Eigen::MatrixXd seed_x = Eigen::MatrixXd::NullaryExpr(nx, D, [&] { return weight(generator); });
    Eigen::MatrixXd seed_p = Eigen::MatrixXd::NullaryExpr(np, D, [&] { return weight(generator); });
    hzd::Vector<hzd::ADLoopScalar> xa(nx), pa(np), out;
    for (Eigen::Index i = 0; i < nx; ++i) xa[i] = hzd::ADLoopScalar(ev.x_minus[i], seed_x.row(i).transpose());
    for (Eigen::Index j = 0; j < np; ++j) pa[j] = hzd::ADLoopScalar(p()[j], seed_p.row(j).transpose());
    loop().reset(ev.domain_before, ev.guard, xa, pa, out);
    Eigen::VectorXd x_plus;
    loop().reset(ev.domain_before, ev.guard, ev.x_minus, p(), x_plus);
    Eigen::MatrixXd dx, dp;
    loop().reset_jacobians(ev.domain_before, ev.guard, ev.x_minus, p(), dx, dp);
    const Eigen::MatrixXd expected = dx * seed_x + dp * seed_p;
    const std::string name = loop().guard_name(ev.domain_before, ev.guard);
    ASSERT_EQ(out.size(), nx) << name;
    const double scale = std::max(1.0, expected.cwiseAbs().maxCoeff());
    for (Eigen::Index i = 0; i < nx; ++i) {
      EXPECT_NEAR(out[i].value(), x_plus[i], 1e-12 * std::max(1.0, std::abs(x_plus[i]))) << name << " entry " << i;
      EXPECT_LE((hzd::ad_gradient(out[i], D) - expected.row(i).transpose()).cwiseAbs().maxCoeff(), 1e-11 * scale)
          << name << " entry " << i;
    }
  }
}

TEST_F(MabelRunning, GuardGradientsAndResetJacobiansMatchFiniteDifferences) {
  sim::SimulationOptions o;
  o.sample_dt = 0.01;
  const auto r = one_step(o);
  for (const auto& [d, x] : states_in_every_domain(loop(), r)) {
    for (int g = 0; g < loop().num_guards(d); ++g) {
      Eigen::RowVectorXd dgdx, dgdp;
      loop().guard_gradients(d, g, 0.0, x, p(), dgdx, dgdp);
      const auto [fd_x, fd_p] = hzd::testing::ridders_guard(loop(), d, g, x, p());
      const std::string name = loop().guard_name(d, g) + " in " + loop().domain_name(d);
      hzd::testing::expect_matches(dgdx, fd_x, 1e-6, 1e-6, 0.85, "dg/dx of " + name);
      hzd::testing::expect_matches(dgdp, fd_p, 1e-6, 1e-6, 0.85, "dg/dp of " + name);
    }
  }
  ASSERT_EQ(r.events.size(), 3u);
  for (const auto& ev : r.events) {
    Eigen::MatrixXd dx, dp;
    loop().reset_jacobians(ev.domain_before, ev.guard, ev.x_minus, p(), dx, dp);
    const auto [fd_x, fd_p] = hzd::testing::ridders_reset(loop(), ev.domain_before, ev.guard, ev.x_minus, p());
    const std::string name = loop().guard_name(ev.domain_before, ev.guard);
    hzd::testing::expect_matches(dx, fd_x, 1e-6, 1e-6, 0.85, "reset dx+/dx- of " + name);
    hzd::testing::expect_matches(dp, fd_p, 1e-6, 1e-6, 0.85, "reset dx+/dp of " + name);
  }
}

// One step, stance → flight → stance, with its liftoff and touchdown resets. The exact
// sensitivities (CVODES, rel_tol 1e-9: within 5e-6 of rel_tol 1e-11 on these entries) against
// central differences of whole runs at rel_tol 1e-12, along random directions within each kind of
// column: the physical velocities (kept consistent with the stance contact), the positions, the
// correction memory and the parameter blocks. Directions instead of every column keep the test to
// seconds; random weights let a wrong column show.
// The difference step h = 3e-5 (relative to max(1, |z|)) is where the reference is good on both
// of the simulator's Newton paths (one-pass and pairwise flow Jacobians, equal to roundoff): at
// 1e-4 the curvature of the clearance integral left acc.clearance along beta 1.02e-5 off on one
// of them with a Richardson estimate below 1e-6; at 1e-5 the runs' noise put an effort integral
// 1.5e-5 off. Measured at 3e-5: worst resolved 5.5e-6 and 2.8e-6, 134 and 133 of 238 resolved.
TEST_F(MabelRunning, StepSensitivitiesMatchCentralDifferencesAcrossLiftoffAndTouchdown) {
  const auto [d, x0] = start();
  const auto stop = sim::StopCondition::at_event(flight(), touchdown());
  sim::SimulationOptions with_sensitivities = hzd::testing::tight_options(true);
  with_sensitivities.rel_tol = 1e-9;
  with_sensitivities.abs_tol = 1e-11;
  const auto run = sim::simulate(loop(), d, 0.0, x0, p(), stop, with_sensitivities);
  ASSERT_TRUE(run.reached_stop()) << run.message;
  ASSERT_TRUE(run.jacobians.has_value());
  const auto& exact = *run.jacobians;
  // The step crosses both events (and the subphase switch).
  ASSERT_EQ(run.events.size(), 3u);

  const auto& s = loop().state_layout();
  const auto& layout = loop().parameter_layout();
  const int nx = s.size, nz = s.size + layout.size();
  const int n = s.num_coordinates;
  std::mt19937 generator(20131);
  std::uniform_real_distribution<double> weight(-1.0, 1.0);
  std::vector<Eigen::VectorXd> directions;
  std::vector<std::string> names;
  auto add_ranges = [&](const std::string& name, const std::vector<std::pair<int, int>>& ranges) {
    Eigen::VectorXd v = Eigen::VectorXd::Zero(nz);
    for (const auto& [first, count] : ranges)
      for (int k = first; k < first + count; ++k) {
        const double z = k < nx ? x0[k] : p()[k - nx];
        v[k] = weight(generator) * std::max(1.0, std::abs(z));
      }
    directions.push_back(v);
    names.push_back(name);
  };
  auto add = [&](const std::string& name, int first, int count) { add_ranges(name, {{first, count}}); };
  add("velocities", s.dq_offset, n);
  {
    // A velocity kick that keeps the stance toe and the locked swing spring still.
    Eigen::VectorXd x = Eigen::VectorXd::Zero(nx);
    x.segment(s.dq_offset, n) = directions.back().segment(s.dq_offset, n);
    directions.back().head(nx) = loop().with_consistent_velocity(d, x);
  }
  add("positions", s.q_offset, n);
  add("correction memory", s.memory_offset, s.num_memory);
  add("alpha.stance", nx + layout.block("alpha.stance").offset, layout.block("alpha.stance").size);
  add("alpha.flight", nx + layout.block("alpha.flight").offset, layout.block("alpha.flight").size);
  std::vector<std::pair<int, int>> ranges;
  for (const auto& block : layout.blocks())
    if (block.name.rfind("theta.", 0) == 0 || block.name.rfind("switch.", 0) == 0 || block.name.rfind("vc.", 0) == 0)
      ranges.emplace_back(nx + block.offset, block.size);
  add_ranges("theta, switch and vc blocks", ranges);
  add("beta", nx + layout.block("beta").offset, layout.block("beta").size);
  Eigen::MatrixXd V(nz, static_cast<Eigen::Index>(directions.size()));
  for (size_t c = 0; c < directions.size(); ++c) V.col(static_cast<Eigen::Index>(c)) = directions[c];

  const auto check = hzd::testing::check_step_directions(loop(), d, x0, p(), stop, exact, V, names,
                                                         hzd::testing::tight_options(), 3e-5, 1e-4);
  EXPECT_LT(check.worst_resolved, 1e-5) << check.worst_entry;
  EXPECT_LE(check.worst_excess, 0.0) << check.excess_entry;
  // Not vacuous: the differences resolve a good part of the entries to a tenth of the tolerance
  // (measured above). For the others |D_h − D_2h| exceeds 1e-6 of the entry — integration
  // noise (~3e-8 of the row's largest entry at rel_tol 1e-12 and h = 3e-5) on the smaller entries,
  // or curvature of the step map on a scale below h — and they are held to the second bound.
  RecordProperty("resolved", check.resolved);
  RecordProperty("significant", check.significant);
  EXPECT_GE(check.resolved, 0.2 * check.significant) << check.resolved << " of " << check.significant;
  EXPECT_GE(check.resolved, 40);
  // The step map depends on every parameter block (none is silently ignored by the closed loop).
  for (const auto& block : layout.blocks())
    EXPECT_GT(exact.dxf_dp.middleCols(block.offset, block.size).cwiseAbs().maxCoeff(), 0.0) << block.name;
}

TEST_F(MabelRunning, TighteningTolerancesConvergesTheStepMap) {
  sim::SimulationOptions loose;
  loose.rel_tol = 1e-7;
  loose.abs_tol = 1e-9;
  loose.record_trajectory = false;
  sim::SimulationOptions tight = loose;
  tight.rel_tol = 1e-9;
  tight.abs_tol = 1e-11;
  const auto a = one_step(loose);
  const auto b = one_step(tight);
  ASSERT_TRUE(a.reached_stop() && b.reached_stop());
  const int n2 = 2 * loop().state_layout().num_coordinates;
  // Global error of a stiff step over ~0.5 s with three events: bounded by 10⁴ times the local
  // tolerance on the state's scale.
  const double scale = std::max(1.0, b.final_state.head(n2).cwiseAbs().maxCoeff());
  const double difference = (a.final_state.head(n2) - b.final_state.head(n2)).cwiseAbs().maxCoeff();
  EXPECT_LT(difference, 1e4 * loose.rel_tol * scale);
  EXPECT_LT(std::abs(a.final_time - b.final_time), 1e4 * loose.rel_tol);
  // …and the tight run is closer to an even tighter one than the loose run is.
  sim::SimulationOptions tighter = tight;
  tighter.rel_tol = 1e-11;
  tighter.abs_tol = 1e-13;
  const auto c = one_step(tighter);
  EXPECT_LT((b.final_state.head(n2) - c.final_state.head(n2)).cwiseAbs().maxCoeff(), difference);
}

// A backward torso kick: the torso pitches back through stance and keeps rotating in flight (no
// output holds it there), past the torso-pitch limit. (A forward kick of the same size is caught
// by the stance feedback within the step, with ε = 0.05 s.)
TEST_F(MabelRunning, ATorsoKickIsReportedAsAFall) {
  auto [d, x0] = start();
  const auto& s = loop().state_layout();
  x0[s.index("dq.q_Tor")] -= 3.0;
  x0 = loop().with_consistent_velocity(d, x0);  // an impulse on the torso: the toe stays put
  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = one_step(o, &x0);
  ASSERT_EQ(r.stop_reason, sim::StopReason::terminal_guard) << sim::to_string(r.stop_reason);
  EXPECT_EQ(r.terminal_reason.rfind("fall:", 0), 0u) << r.terminal_reason;
  EXPECT_NE(r.terminal_reason.find("torso_pitch"), std::string::npos) << r.terminal_reason;
  // The fall is located where the torso crosses its limit, and logged as a terminal event.
  const auto& limit = loop().description().fall_limits;
  const auto torso = std::find_if(limit.begin(), limit.end(), [](const auto& f) { return f.name == "torso_pitch"; });
  ASSERT_NE(torso, limit.end());
  ASSERT_TRUE(torso->lower.has_value());
  EXPECT_NEAR(r.final_state[s.index("q.q_Tor")], *torso->lower, 1e-8);
  ASSERT_FALSE(r.events.empty());
  EXPECT_EQ(r.events.back().domain_after, -1);
  EXPECT_EQ(r.events.back().x_plus, r.events.back().x_minus);
  // Until then the robot was upright: every other event was a regular transition.
  for (size_t k = 0; k + 1 < r.events.size(); ++k) EXPECT_GE(r.events[k].domain_after, 0);
}

// Without correction polynomials each transition of the hand-built gait (which is not hybrid
// invariant) leaves an output error that only the feedback removes. With K_P = K_D = 0 the
// input–output linearisation leaves ÿ = 0: the error left at a transition and a velocity kick grow
// linearly in time, and within a few steps the robot falls; with the feedback it runs on. (With
// correction polynomials the errors would be re-planned away at every transition instead.)
TEST_F(MabelRunning, WithoutFeedbackOutputErrorsGrowIntoAFall) {
  hzd::ClosedLoopOptions plain;
  plain.correction_polynomials = false;
  hzd::ControllerDescription description = loop().description();
  description.kp = 0.0;
  description.kd = 0.0;
  const hzd::ClosedLoop open(problem_->plant, description, plain);
  const hzd::ClosedLoop closed(problem_->plant, loop().description(), plain);
  auto [d, x0] = start();
  x0[open.state_layout().index("dq.q_Tor")] += 0.3;
  x0 = open.with_consistent_velocity(d, x0);
  const auto three_steps = sim::StopCondition::at_event(flight(), touchdown(), sim::StopCondition::Side::after_reset, 3);

  // ÿ = 0 without feedback: y(t) = y(0) + ẏ(0) t through the first subphase.
  sim::SimulationOptions tight;
  tight.rel_tol = 1e-10;
  tight.abs_tol = 1e-12;
  tight.sample_dt = 0.005;
  const auto first = sim::simulate(open, d, 0.0, x0, p(), sim::StopCondition::after_events(1), tight);
  ASSERT_TRUE(first.reached_stop()) << first.message;
  const auto e0 = open.evaluate(d, x0, p());
  ASSERT_GT(e0.y_dot.cwiseAbs().maxCoeff(), 0.1);
  const auto& segment = first.segments.front();
  double worst = 0.0, growth = 0.0;
  for (Eigen::Index k = 0; k < segment.size(); ++k) {
    const double t = segment.time[static_cast<size_t>(k)];
    const Eigen::VectorXd y = open.evaluate(d, segment.states().col(k), p()).y;
    worst = std::max(worst, (y - e0.y - e0.y_dot * t).cwiseAbs().maxCoeff());
    growth = std::max(growth, (y - e0.y).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(growth, 0.02);
  EXPECT_LT(worst, 1e-6 * std::max(1.0, growth));

  sim::SimulationOptions o;
  o.record_trajectory = false;
  const auto r = sim::simulate(open, d, 0.0, x0, p(), three_steps, o);
  EXPECT_EQ(r.stop_reason, sim::StopReason::terminal_guard) << sim::to_string(r.stop_reason) << " " << r.message;
  EXPECT_EQ(r.terminal_reason.rfind("fall:", 0), 0u) << r.terminal_reason;
  // The same kick with the feedback on is survived for three steps.
  const auto fine = sim::simulate(closed, d, 0.0, x0, p(), three_steps, o);
  EXPECT_EQ(fine.stop_reason, sim::StopReason::reached_stop_event) << fine.terminal_reason;
}

TEST_F(MabelRunning, EveryControllerHasExactFlowJacobiansAndItsOutputAcceleration) {
  const auto [d, x0] = start();
  // A state inside stance (away from s = 0 and the spring's hard stop), pushed off the manifold
  // so that the feedback acts.
  sim::SimulationOptions early;
  early.record_trajectory = false;
  const auto mid = sim::simulate(loop(), d, 0.0, x0, p(), sim::StopCondition::at_time(0.05), early);
  ASSERT_EQ(mid.final_domain, d);
  Eigen::VectorXd x = mid.final_state;
  x[loop().state_layout().index("dq.q_Tor")] += 0.3;
  x[loop().state_layout().index("q.q_LA_sw")] += 0.02;
  for (const auto& kind : hzd::controller_kinds()) {
    const auto& desc = loop().description();
    const hzd::ClosedLoop cl(problem_->plant, desc,
                             std::shared_ptr<const hzd::Controller>(hzd::make_controller(kind, {desc.epsilon, desc.kp, desc.kd})));
    EXPECT_EQ(cl.controller().name(), kind);
    Eigen::MatrixXd dfdx, dfdp;
    cl.flow_jacobians(d, 0.0, x, p(), dfdx, dfdp);
    const auto [fd_x, fd_p] = hzd::testing::ridders_flow(cl, d, x, p());
    hzd::testing::expect_matches(dfdx, fd_x, 1e-6, 1e-6, 0.85, "df/dx with " + kind);
    hzd::testing::expect_matches(dfdp, fd_p, 1e-6, 1e-6, 0.85, "df/dp with " + kind);
    // ÿ along the closed-loop flow, by central differences of ẏ(x ± h f).
    Eigen::VectorXd f;
    cl.flow(d, 0.0, x, p(), f);
    const double h = 1e-6;
    const Eigen::VectorXd yddot =
        (cl.evaluate(d, x + h * f, p()).y_dot - cl.evaluate(d, x - h * f, p()).y_dot) / (2 * h);
    const auto e = cl.evaluate(d, x, p());
    EXPECT_LT((yddot - e.y_ddot).cwiseAbs().maxCoeff(), 1e-5 * std::max(1.0, yddot.cwiseAbs().maxCoeff())) << kind;
    const double kp = desc.kp / (desc.epsilon * desc.epsilon), kd = desc.kd / desc.epsilon;
    const Eigen::VectorXd residual = yddot + kd * e.y_dot + kp * e.y;
    if (cl.controller().cancels_drift())
      EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-4 * kp * e.y.cwiseAbs().maxCoeff() + 1e-6) << kind;
    else
      EXPECT_GT(residual.cwiseAbs().maxCoeff(), 1e-2) << kind << ": the PD law leaves the drift uncancelled";
    // A step with this controller runs (it may fall: a fall is a result, never an exception).
    sim::SimulationOptions o;
    o.record_trajectory = false;
    const auto r = sim::simulate(cl, d, 0.0, x0, p(), sim::StopCondition::at_event(flight(), touchdown()), o);
    EXPECT_TRUE(r.stop_reason == sim::StopReason::reached_stop_event || r.stop_reason == sim::StopReason::terminal_guard)
        << kind << ": " << sim::to_string(r.stop_reason) << " " << r.message;
  }
}

TEST_F(MabelRunning, AccumulatorsIntegrateTheirIntegrands) {
  sim::SimulationOptions o;
  o.sample_dt = 0.0;  // every internal step
  const auto r = one_step(o);
  ASSERT_TRUE(r.reached_stop());
  // ∫‖u‖² dt by the trapezoidal rule over the recorded samples, against the accumulator.
  double integral = 0.0;
  for (const auto& segment : r.segments) {
    const auto states = segment.states();
    for (Eigen::Index k = 1; k < segment.size(); ++k) {
      const double dt = segment.time[static_cast<size_t>(k)] - segment.time[static_cast<size_t>(k - 1)];
      const double a = loop().evaluate(segment.domain, states.col(k - 1), p()).u.squaredNorm();
      const double b = loop().evaluate(segment.domain, states.col(k), p()).u.squaredNorm();
      integral += 0.5 * dt * (a + b);
    }
  }
  const double accumulated = r.final_state[loop().state_layout().acc_effort];
  EXPECT_NEAR(integral, accumulated, 2e-3 * accumulated);
  double per_actuator = 0.0;
  for (const auto& a : loop().plant().description().actuators)
    per_actuator += r.final_state[loop().state_layout().index("acc.effort." + a.name)];
  EXPECT_NEAR(per_actuator, accumulated, 1e-9 * accumulated);
}

}  // namespace
