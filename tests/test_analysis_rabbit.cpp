// The stability pipeline on RABBIT walking (problems/rabbit_walking.toml, one domain, one impact):
// periodic orbit by Newton from the hand-built gait on the touchdown section, the sensitivity
// Poincaré Jacobian against central differences of the map, quadratic convergence of Newton to
// a fixed point found independently (by iterating the stable map), the event-based LQR against
// the textbook DARE and the Riccati difference equation, and closed-loop runs whose deviation
// decays at the rate of the dominant eigenvalue.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"
#include "test_analysis_support.hpp"

namespace {

using namespace gait;
using namespace gait::analysis;
namespace t = gait::analysis::testing;

/// One orbit for the whole file: finding it is the expensive part.
class RabbitOrbit : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    source_ = std::make_unique<GaitSource>(load_gait_source(t::problem("rabbit_walking.toml")));
    OrbitOptions options;
    options.finite_differences = false;  // the tests difference the map themselves
    orbit_ = std::make_unique<PeriodicOrbit>(find_gait_orbit(*source_, "touchdown", options));
  }
  static void TearDownTestSuite() {
    orbit_.reset();
    source_.reset();
  }
  static std::unique_ptr<GaitSource> source_;
  static std::unique_ptr<PeriodicOrbit> orbit_;
};
std::unique_ptr<GaitSource> RabbitOrbit::source_;
std::unique_ptr<PeriodicOrbit> RabbitOrbit::orbit_;

TEST_F(RabbitOrbit, NewtonFindsAPeriodicOrbitFromTheHandBuiltGait) {
  ASSERT_TRUE(orbit_->converged) << orbit_->newton.message;
  PoincareMap& map = *orbit_->map;
  const PoincareStep s = map.step(orbit_->fixed_point);
  ASSERT_TRUE(s.returned);
  EXPECT_LT((s.z_next - orbit_->fixed_point).cwiseAbs().maxCoeff(), 1e-8);
  // A walking step moves forward and takes a positive time.
  EXPECT_GT(orbit_->step_length, 0.0);
  EXPECT_GT(orbit_->period, 0.0);
}

TEST_F(RabbitOrbit, SensitivityJacobianMatchesCentralDifferences) {
  ASSERT_TRUE(orbit_->converged);
  PoincareMap& map = *orbit_->map;
  const PoincareStep s = map.step(orbit_->fixed_point, {}, JacobianMode::sensitivities);
  ASSERT_TRUE(s.returned);
  const Eigen::MatrixXd F = t::central_differences(map, orbit_->fixed_point, 3e-5);
  const double difference = t::relative_difference_of(s.A, F);
  EXPECT_LT(difference, 1e-5) << "sensitivity\n" << s.A << "\nfinite differences\n" << F;
  // The check can fail: a Jacobian without the saltation/section terms is far off.
  EXPECT_GT(t::relative_difference_of(s.A + 1e-3 * Eigen::MatrixXd::Ones(F.rows(), F.cols()), F), 1e-5);
}

TEST_F(RabbitOrbit, ParameterJacobianMatchesCentralDifferences) {
  ASSERT_TRUE(orbit_->converged);
  PoincareMap& map = *orbit_->map;
  ASSERT_GT(map.num_parameters(), 0);
  const Eigen::VectorXd& z = orbit_->fixed_point;
  const PoincareStep s = map.step(z, {}, JacobianMode::sensitivities);
  ASSERT_TRUE(s.returned);
  Eigen::MatrixXd F(z.size(), map.num_parameters());
  for (int k = 0; k < map.num_parameters(); ++k) {
    const double h = 3e-5;
    Eigen::VectorXd plus = Eigen::VectorXd::Zero(map.num_parameters()), minus = plus;
    plus[k] = h;
    minus[k] = -h;
    const PoincareStep p = map.step(z, plus), m = map.step(z, minus);
    ASSERT_TRUE(p.returned && m.returned);
    F.col(k) = (p.z_next - m.z_next) / (2 * h);
  }
  EXPECT_LT(t::relative_difference_of(s.B, F), 1e-5) << s.B << "\n" << F;
}

TEST_F(RabbitOrbit, NewtonConvergesQuadraticallyToTheIteratedFixedPoint) {
  ASSERT_TRUE(orbit_->converged);
  PoincareMap& map = *orbit_->map;
  const int N = map.dimension();
  // The orbit is stable: iterating the map from a perturbed start converges to z* by itself
  // (linearly, at the dominant eigenvalue), which fixes z* independently of Newton.
  const double rho = t::spectral_radius(map.step(orbit_->fixed_point, {}, JacobianMode::sensitivities).A);
  ASSERT_LT(rho, 0.95);
  Eigen::VectorXd start = orbit_->fixed_point;
  for (int k = N / 2; k < N; ++k) start[k] += 0.05 * (k % 2 ? 1.0 : -1.0);  // rates
  // Stop when |P(z) − z| ≤ 1e−11: then |z − z*| ≲ 1e−11 / (1 − ρ).
  Eigen::VectorXd iterated = start;
  double change = 1.0;
  for (int k = 0; k < 400 && change > 1e-11; ++k) {
    const PoincareStep s = map.step(iterated);
    ASSERT_TRUE(s.returned) << "iteration " << k;
    change = (s.z_next - iterated).cwiseAbs().maxCoeff();
    iterated = s.z_next;
  }
  ASSERT_LE(change, 1e-11);

  stability::FixedPointOptions options = OrbitOptions::default_newton_options();
  options.tolerance = 1e-10;  // the map's integration noise is about 1e-11
  stability::FixedPointMap f = [&map](const Eigen::VectorXd& z, Eigen::VectorXd& value, Eigen::MatrixXd* jacobian) {
    const PoincareStep s = map.step(z, {}, jacobian ? JacobianMode::sensitivities : JacobianMode::none);
    ASSERT_TRUE(s.returned);
    value = s.z_next;
    if (jacobian) *jacobian = s.A;
  };
  const stability::FixedPointReport report = stability::find_fixed_point(f, start, options);
  ASSERT_TRUE(report.converged()) << report.message;
  EXPECT_LT((report.x - iterated).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LE(report.iterations, 6);
  // The iterates x_k (Newton stopped after k steps) and their errors e_k = |x_k − z*|.
  std::vector<double> e{(start - iterated).cwiseAbs().maxCoeff()};
  for (int k = 1; k <= 4; ++k) {
    stability::FixedPointOptions o = options;
    o.max_iterations = k;
    const stability::FixedPointReport r = stability::find_fixed_point(f, start, o);
    e.push_back((r.x - iterated).cwiseAbs().maxCoeff());
  }
  // Quadratic: e_{k+1} ≤ C e_k² with one C while the error is above the accuracy of z* (1e−9);
  // a linear rate (e_{k+1}/e_k constant, here ρ ≈ 0.89 for plain iteration) fails this at once.
  const double C = 2.0 * std::max(1.0, e[1] / (e[0] * e[0]));
  for (size_t k = 1; k + 1 < e.size() && e[k + 1] > 1e-9; ++k)
    EXPECT_LE(e[k + 1], C * e[k] * e[k]) << "step " << k;
  EXPECT_LT(e[3], 1e-8);
}

TEST_F(RabbitOrbit, LqrGainSolvesTheDareAndMatchesRiccatiIteration) {
  ASSERT_TRUE(orbit_->converged);
  const EventLqr lqr = design_event_lqr(*orbit_);
  ASSERT_EQ(lqr.A.rows(), lqr.B.rows());
  // The design model is the orbit's own linearisation.
  EXPECT_EQ((lqr.A.topLeftCorner(orbit_->A.sensitivity.rows(), orbit_->A.sensitivity.cols()) - orbit_->A.sensitivity)
                .cwiseAbs()
                .maxCoeff(),
            0.0);
  const Eigen::MatrixXd& P = lqr.dare.P;
  const double residual = t::dare_defect(lqr.A, lqr.B, lqr.Q, lqr.R, P).norm() / P.norm();
  EXPECT_LT(residual, 1e-9);
  const Eigen::MatrixXd P_iter = t::riccati_by_iteration(lqr.A, lqr.B, lqr.Q, lqr.R);
  const Eigen::MatrixXd K_iter = t::lqr_gain(lqr.A, lqr.B, lqr.R, P_iter);
  EXPECT_LT((lqr.K - K_iter).cwiseAbs().maxCoeff() / K_iter.cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((lqr.K - t::lqr_gain(lqr.A, lqr.B, lqr.R, P)).cwiseAbs().maxCoeff(), 1e-10 * lqr.K.cwiseAbs().maxCoeff());
  const double rho_closed = t::spectral_radius(lqr.A + lqr.B * lqr.K);
  EXPECT_LT(rho_closed, 1.0);
  EXPECT_LT(rho_closed, t::spectral_radius(lqr.A));  // the feedback speeds the return up
  EXPECT_NEAR(lqr.closed_loop.spectral_radius, rho_closed, 1e-10);
}

/// d_{k+1}/d_k over the steps where the deviation is well above the integration noise and the
/// transient of the faster modes has died out.
double observed_rate(const RunResult& r, double floor) {
  double ratio_sum = 0.0;
  int count = 0;
  for (size_t k = 2; k + 1 < r.deviations.size(); ++k) {
    if (r.deviations[k + 1] < floor) break;
    ratio_sum += r.deviations[k + 1] / r.deviations[k];
    ++count;
  }
  EXPECT_GE(count, 3);
  return count ? ratio_sum / count : 0.0;
}

TEST_F(RabbitOrbit, PerturbedRunDecaysAtTheDominantEigenvalue) {
  ASSERT_TRUE(orbit_->converged);
  const double rho_open = t::spectral_radius(orbit_->map->step(orbit_->fixed_point, {}, JacobianMode::sensitivities).A);
  RunSettings settings;
  settings.steps = 12;
  settings.cost_of_transport = false;
  Perturbation push;
  push.kind = Perturbation::Kind::coordinate;
  push.coordinate = "dq.q_hip_st";
  push.delta = 0.02;
  {
    ClosedLoopRunner runner(*orbit_, nullptr, nullptr, {}, nullptr, settings);
    const RunResult r = runner.run(push);
    ASSERT_NE(r.outcome, RunResult::Outcome::fell) << r.reason;
    EXPECT_NEAR(observed_rate(r, 1e-6), rho_open, 0.2 * rho_open);
  }
  const EventLqr lqr = design_event_lqr(*orbit_);
  const double rho_closed = t::spectral_radius(lqr.A + lqr.B * lqr.K);
  {
    ClosedLoopRunner runner(*orbit_, &lqr, nullptr, {}, nullptr, settings);
    const RunResult r = runner.run(push);
    ASSERT_NE(r.outcome, RunResult::Outcome::fell) << r.reason;
    EXPECT_NEAR(observed_rate(r, 1e-6), rho_closed, 0.2 * rho_closed);
  }
}

// The recorded trajectory is the run itself: it ends where the last step's section crossing is,
// its time adds up to the step times, it never goes back in time, and recording does not change
// the run.
TEST_F(RabbitOrbit, TheRecordedTrajectoryEndsOnTheRunsLastSectionState) {
  ASSERT_TRUE(orbit_->converged);
  const EventLqr lqr = design_event_lqr(*orbit_);
  RunSettings settings;
  settings.steps = 3;
  settings.cost_of_transport = false;
  Perturbation kick;
  kick.kind = Perturbation::Kind::coordinate;
  kick.coordinate = "dq.q_hip_st";
  kick.delta = 0.02;
  ClosedLoopRunner plain(*orbit_, &lqr, nullptr, {}, nullptr, settings);
  const RunResult without = plain.run(kick);
  settings.record_trajectory = true;
  ClosedLoopRunner recording(*orbit_, &lqr, nullptr, {}, nullptr, settings);
  const RunResult with = recording.run(kick);
  ASSERT_EQ(with.outcome, without.outcome) << with.reason;
  ASSERT_EQ(with.steps_run, settings.steps) << with.reason;
  EXPECT_TRUE(without.trajectory.empty());
  ASSERT_FALSE(with.trajectory.empty());
  // Sampling makes the integrator stop at the sample times, which moves its steps: the same run
  // within the integration tolerance (relative 1e-8), not bit for bit.
  for (size_t k = 0; k < with.states.size(); ++k) EXPECT_LT((with.states[k] - without.states[k]).cwiseAbs().maxCoeff(), 1e-7);

  const auto& loop = orbit_->map->closed_loop();
  double total = 0.0;
  for (double t : with.step_times) total += t;
  double previous = 0.0;
  for (const auto& segment : with.trajectory) {
    ASSERT_EQ(segment.state_dim, loop.state_dim());
    for (double t : segment.time) {
      EXPECT_GE(t, previous - 1e-12);
      previous = t;
    }
  }
  EXPECT_NEAR(previous, total, 1e-9 * total);
  const auto& last = with.trajectory.back();
  const Eigen::VectorXd x_end = last.states().col(last.size() - 1);
  EXPECT_LT((orbit_->map->local(x_end) - with.states.back()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST_F(RabbitOrbit, ARunThatFallsIsReportedAsAFall) {
  ASSERT_TRUE(orbit_->converged);
  RunSettings settings;
  settings.steps = 5;
  settings.cost_of_transport = false;
  ClosedLoopRunner runner(*orbit_, nullptr, nullptr, {}, nullptr, settings);
  Perturbation shove;
  shove.kind = Perturbation::Kind::coordinate;
  shove.coordinate = "dq.q_Tor";
  shove.delta = -8.0;  // rad/s backwards on the torso: beyond any recovery
  const RunResult fell = runner.run(shove);
  EXPECT_EQ(fell.outcome, RunResult::Outcome::fell);
  EXPECT_FALSE(fell.reason.empty());
  EXPECT_LT(fell.steps_run, settings.steps);
  const RunResult nominal = runner.run();
  EXPECT_EQ(nominal.outcome, RunResult::Outcome::converged) << nominal.reason;
  EXPECT_EQ(nominal.steps_run, settings.steps);
}

TEST_F(RabbitOrbit, AMismatchedPlantSettlesOntoANearbyOrbit) {
  ASSERT_TRUE(orbit_->converged);
  ValidationCase heavier;
  heavier.name = "torso_mass_plus_20pct";
  heavier.kind = "body_mass";
  heavier.body = "torso";
  heavier.scale = 1.2;
  ModelChange change;
  change.true_plant = scaled_plant(source_->robot_text, heavier);
  RunSettings settings;
  settings.steps = 40;
  settings.cost_of_transport = false;
  ClosedLoopRunner runner(*orbit_, nullptr, nullptr, change, nullptr, settings);
  const RunResult r = runner.run();
  ASSERT_NE(r.outcome, RunResult::Outcome::fell) << r.reason;
  EXPECT_TRUE(r.model_changed);
  // The heavier torso moves the orbit (the deviation from z* stays), but the steps settle: the
  // last state is a fixed point of the mismatched closed loop.
  EXPECT_GT(r.final_deviation, settings.converged_tolerance);
  EXPECT_EQ(r.outcome, RunResult::Outcome::converged);
  EXPECT_GT(r.steps_to_converge, 0);
  ASSERT_EQ(r.changes.size(), static_cast<size_t>(r.steps_run));
  EXPECT_LT(r.changes.back(), r.changes.front());
  const double settled_max = *std::max_element(r.changes.begin() + r.steps_to_converge - 1, r.changes.end());
  EXPECT_LE(settled_max, settings.converged_tolerance);
}

TEST_F(RabbitOrbit, DecayAlongTheDominantModeMatchesTheSpectralRadius) {
  ASSERT_TRUE(orbit_->converged);
  const double rho_open = t::spectral_radius(orbit_->A.sensitivity);
  const DecayCheck open = measure_decay(*orbit_, nullptr);
  EXPECT_NEAR(open.observed, rho_open, 0.01 * rho_open);
  EXPECT_NEAR(open.predicted, rho_open, 1e-12);
  const EventLqr lqr = design_event_lqr(*orbit_);
  const double rho_closed = t::spectral_radius(lqr.A + lqr.B * lqr.K);
  const DecayCheck closed = measure_decay(*orbit_, &lqr);
  EXPECT_NEAR(closed.observed, rho_closed, 0.01 * rho_closed);
  ASSERT_EQ(closed.deviations.size(), 21u);
  EXPECT_LT(closed.deviations.back(), open.deviations.back());
}

}  // namespace
