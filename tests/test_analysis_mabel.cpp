// The stability pipeline on MABEL running (problems/mabel_running.toml: stance compression and
// decompression, flight, two resets) on the default section S_sc→sd: a periodic orbit by Newton
// from the hand-built gait (after settling steps of the map), the full-order and restricted
// Poincaré Jacobians and ∂P/∂β against central differences of the map, the spectrum of the
// restricted map inside that of the full-order one, the event-based LQR with the remembered
// section offset against the textbook DARE and the Riccati difference equation, and a perturbed
// closed-loop run with Γ^β decaying at the rate of the closed-loop dominant eigenvalue.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <memory>

#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"
#include "test_analysis_support.hpp"

namespace {

using namespace gait;
using namespace gait::analysis;
namespace t = gait::analysis::testing;

// The orbit search from the hand-built gait dominates the cost (~10 s CPU), and CTest runs every
// test in its own process, so the checks are grouped into two tests that share one search each.
class MabelOrbit : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    source_ = std::make_unique<GaitSource>(load_gait_source(t::problem("mabel_running.toml")));
    OrbitOptions options;
    options.finite_differences = false;  // the tests difference the map themselves
    orbit_ = std::make_unique<PeriodicOrbit>(find_gait_orbit(*source_, "sc_sd", options));
    if (orbit_->converged) {
      at_fixed_point_ = std::make_unique<PoincareStep>(
          orbit_->map->step(orbit_->fixed_point, {}, JacobianMode::sensitivities));
    }
  }
  static void TearDownTestSuite() {
    at_fixed_point_.reset();
    orbit_.reset();
    source_.reset();
  }
  static std::unique_ptr<GaitSource> source_;
  static std::unique_ptr<PeriodicOrbit> orbit_;
  static std::unique_ptr<PoincareStep> at_fixed_point_;

  static void check_NewtonFindsAPeriodicRunningOrbit();
  static void check_FullOrderJacobianMatchesCentralDifferences();
  static void check_EventParameterJacobianMatchesCentralDifferences();
  static void check_RestrictedMapMatchesCentralDifferencesAndSharesTheSpectrum();
  static void check_LqrWithRememberedSectionOffsetSolvesTheDare();
  static void check_PerturbedRunWithGammaBetaDecaysAtTheClosedLoopRate();
};
std::unique_ptr<GaitSource> MabelOrbit::source_;
std::unique_ptr<PeriodicOrbit> MabelOrbit::orbit_;
std::unique_ptr<PoincareStep> MabelOrbit::at_fixed_point_;

void MabelOrbit::check_NewtonFindsAPeriodicRunningOrbit() {
  SCOPED_TRACE("NewtonFindsAPeriodicRunningOrbit");
  ASSERT_TRUE(orbit_->converged) << orbit_->newton.message;
  ASSERT_TRUE(at_fixed_point_->returned);
  EXPECT_LT((at_fixed_point_->z_next - orbit_->fixed_point).cwiseAbs().maxCoeff(), 1e-7);
  // One step of running: stance → flight → stance, i.e. the switch, lift-off, touchdown.
  EXPECT_GE(at_fixed_point_->events, 3);
  EXPECT_GT(orbit_->step_length, 0.0);
}

void MabelOrbit::check_FullOrderJacobianMatchesCentralDifferences() {
  SCOPED_TRACE("FullOrderJacobianMatchesCentralDifferences");
  ASSERT_TRUE(orbit_->converged);
  const Eigen::MatrixXd F = t::central_differences(*orbit_->map, orbit_->fixed_point, 3e-5);
  EXPECT_LT(t::relative_difference_of(at_fixed_point_->A, F), 1e-5) << at_fixed_point_->A << "\n\n" << F;
}

void MabelOrbit::check_EventParameterJacobianMatchesCentralDifferences() {
  SCOPED_TRACE("EventParameterJacobianMatchesCentralDifferences");
  ASSERT_TRUE(orbit_->converged);
  PoincareMap& map = *orbit_->map;
  const int P = map.num_parameters();
  ASSERT_EQ(P, 7);  // the seven event parameters of the problem file (eq. 82)
  const Eigen::VectorXd& z = orbit_->fixed_point;
  Eigen::MatrixXd F(z.size(), P);
  for (int k = 0; k < P; ++k) {
    const double h = 3e-5;
    Eigen::VectorXd plus = Eigen::VectorXd::Zero(P), minus = plus;
    plus[k] = h;
    minus[k] = -h;
    const PoincareStep p = map.step(z, plus), m = map.step(z, minus);
    ASSERT_TRUE(p.returned && m.returned);
    F.col(k) = (p.z_next - m.z_next) / (2 * h);
  }
  EXPECT_LT(t::relative_difference_of(at_fixed_point_->B, F), 1e-5) << at_fixed_point_->B << "\n\n" << F;
}

void MabelOrbit::check_RestrictedMapMatchesCentralDifferencesAndSharesTheSpectrum() {
  SCOPED_TRACE("RestrictedMapMatchesCentralDifferencesAndSharesTheSpectrum");
  ASSERT_TRUE(orbit_->converged);
  ASSERT_TRUE(orbit_->restricted.has_value());
  PoincareMap& map = *orbit_->map;
  const RestrictedMap& rm = *orbit_->restricted;
  const Eigen::Index Nr = rm.fixed_point.size();
  ASSERT_EQ(Nr, 5);  // stance zero dynamics: 3 DOF less θ on the section, plus θ̇
  Eigen::MatrixXd F(Nr, Nr);
  for (Eigen::Index k = 0; k < Nr; ++k) {
    const double h = 3e-5 * std::max(1.0, std::abs(rm.fixed_point[k]));
    Eigen::VectorXd plus = rm.fixed_point, minus = plus;
    plus[k] += h;
    minus[k] -= h;
    const PoincareStep p = map.step(map.local(map.restricted_embed(plus)));
    const PoincareStep m = map.step(map.local(map.restricted_embed(minus)));
    ASSERT_TRUE(p.returned && m.returned);
    F.col(k) = (map.restricted_local(p.x_next) - map.restricted_local(m.x_next)) / (2 * h);
  }
  EXPECT_LT(t::relative_difference_of(rm.jacobian.sensitivity, F), 1e-5) << rm.jacobian.sensitivity << "\n\n" << F;
  // S ∩ Z is invariant under the full-order map, so every eigenvalue of the restricted map is an
  // eigenvalue of the full-order one.
  const Eigen::VectorXcd full = at_fixed_point_->A.eigenvalues();
  const Eigen::VectorXcd restricted = F.eigenvalues();
  for (Eigen::Index i = 0; i < restricted.size(); ++i) {
    double nearest = 1e300;
    for (Eigen::Index j = 0; j < full.size(); ++j) nearest = std::min(nearest, std::abs(restricted[i] - full[j]));
    EXPECT_LT(nearest, 1e-4 * std::max(1.0, std::abs(restricted[i]))) << "restricted eigenvalue " << restricted[i];
  }
}

void MabelOrbit::check_LqrWithRememberedSectionOffsetSolvesTheDare() {
  SCOPED_TRACE("LqrWithRememberedSectionOffsetSolvesTheDare");
  ASSERT_TRUE(orbit_->converged);
  const EventLqr lqr = design_event_lqr(*orbit_);
  // θ_sc→sd's offset moves S_sc→sd itself, so the design state carries it one step.
  ASSERT_EQ(lqr.remembered.size(), 1u);
  ASSERT_EQ(lqr.A.rows(), orbit_->map->dimension() + 1);
  const Eigen::MatrixXd& P = lqr.dare.P;
  EXPECT_LT(t::dare_defect(lqr.A, lqr.B, lqr.Q, lqr.R, P).norm() / P.norm(), 1e-9);
  const Eigen::MatrixXd K_iter = t::lqr_gain(lqr.A, lqr.B, lqr.R, t::riccati_by_iteration(lqr.A, lqr.B, lqr.Q, lqr.R));
  EXPECT_LT((lqr.K - K_iter).cwiseAbs().maxCoeff() / K_iter.cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(t::spectral_radius(lqr.A + lqr.B * lqr.K), 1.0);
}

void MabelOrbit::check_PerturbedRunWithGammaBetaDecaysAtTheClosedLoopRate() {
  SCOPED_TRACE("PerturbedRunWithGammaBetaDecaysAtTheClosedLoopRate");
  ASSERT_TRUE(orbit_->converged);
  const EventLqr lqr = design_event_lqr(*orbit_);
  const Eigen::VectorXcd lambda = (lqr.A + lqr.B * lqr.K).eigenvalues();
  const double rho = lambda.cwiseAbs().maxCoeff();
  RunSettings settings;
  settings.steps = 9;
  settings.cost_of_transport = false;
  ClosedLoopRunner runner(*orbit_, &lqr, nullptr, {}, source_->robot, settings);
  Perturbation torso;
  torso.kind = Perturbation::Kind::coordinate;
  torso.coordinate = "q.q_Tor";
  torso.delta = 0.01;
  const RunResult r = runner.run(torso);
  ASSERT_NE(r.outcome, RunResult::Outcome::fell) << r.reason;
  double sum = 0.0;
  int count = 0;
  for (size_t k = 3; k + 1 < r.deviations.size() && r.deviations[k + 1] > 1e-6; ++k) {
    sum += r.deviations[k + 1] / r.deviations[k];
    ++count;
  }
  ASSERT_GE(count, 3);
  EXPECT_NEAR(sum / count, rho, 0.2 * rho);
}

TEST_F(MabelOrbit, PoincareMapOfTheRunningOrbit) {
  check_NewtonFindsAPeriodicRunningOrbit();
  check_FullOrderJacobianMatchesCentralDifferences();
  check_EventParameterJacobianMatchesCentralDifferences();
  check_RestrictedMapMatchesCentralDifferencesAndSharesTheSpectrum();
}

TEST_F(MabelOrbit, EventBasedOuterLoop) {
  check_LqrWithRememberedSectionOffsetSolvesTheDare();
  check_PerturbedRunWithGammaBetaDecaysAtTheClosedLoopRate();
}

// The table a problem file's gait is read into (gait simulate and the stability pipeline write it)
// holds every limit of the robot file, with the file's bounds, as gait optimize's tables do.
TEST(MabelGaitSource, ItsGaitTableRecordsEveryLimitOfTheRobotFile) {
  const GaitSource source = load_gait_source(t::problem("mabel_running.toml"));
  const auto& robot = source.problem.closed_loop->plant().description();
  const io::Limits& limits = source.table.limits;
  auto position = [&](const std::string& name) {
    for (size_t i = 0; i < limits.names.size(); ++i)
      if (limits.names[i] == name) return static_cast<Eigen::Index>(i);
    ADD_FAILURE() << "no limit '" << name << "' in the table";
    return Eigen::Index{-1};
  };
  Eigen::Index expected = 0;
  for (const auto& a : robot.actuators) {
    if (!a.torque_limit) continue;
    ++expected;
    const Eigen::Index i = position(a.name);
    if (i < 0) continue;
    EXPECT_EQ(limits.lower[i], -*a.torque_limit) << a.name;
    EXPECT_EQ(limits.upper[i], *a.torque_limit) << a.name;
    EXPECT_EQ(limits.units[static_cast<size_t>(i)], "N*m") << a.name;
  }
  ASSERT_FALSE(robot.limits.empty());
  for (const auto& l : robot.limits) {
    ++expected;
    const Eigen::Index i = position(l.name);
    if (i < 0) continue;
    EXPECT_EQ(limits.lower[i], l.lower) << l.name;
    EXPECT_EQ(limits.upper[i], l.upper) << l.name;
  }
  EXPECT_EQ(limits.size(), expected);
}

// gait simulate's and the stability pipeline's tables draw the stick figure as gait optimize's do:
// the points joined into one tree, each link running from a point to one on its own body or an
// ancestor body.
TEST(MabelGaitSource, ItsGaitTableLinksTheStickFigureIntoOneTreeAlongTheBodies) {
  const GaitSource source = load_gait_source(t::problem("mabel_running.toml"));
  const auto& robot = source.problem.closed_loop->plant().description();
  const io::Layout& layout = source.table.layout;
  const auto& points = layout.stick_point_names;
  ASSERT_GE(points.size(), 3u);
  ASSERT_EQ(layout.stick_links.size(), points.size() - 1);
  auto body_of = [&](const std::string& point) {
    return robot.points[static_cast<size_t>(robot.point_index(point))].body_index;
  };
  std::map<std::string, std::string> parent;
  for (const auto& link : layout.stick_links) {
    ASSERT_NE(std::find(points.begin(), points.end(), link.from), points.end()) << link.from;
    ASSERT_NE(std::find(points.begin(), points.end(), link.to), points.end()) << link.to;
    EXPECT_TRUE(parent.emplace(link.to, link.from).second) << link.to << " is linked twice";
    bool on_ancestor = false;
    for (int b = body_of(link.to); b >= 0 && !on_ancestor; b = robot.bodies[static_cast<size_t>(b)].parent_index)
      on_ancestor = b == body_of(link.from);
    EXPECT_TRUE(on_ancestor) << link.from << " -> " << link.to;
    EXPECT_FALSE(link.group.empty()) << link.to;
  }
  // One point has no parent; following parents from any other reaches it without a cycle.
  std::string root;
  for (const auto& p : points)
    if (parent.count(p) == 0) root = p;
  ASSERT_FALSE(root.empty());
  for (const auto& p : points) {
    std::string at = p;
    for (size_t hops = 0; at != root; ++hops) {
      ASSERT_LT(hops, points.size()) << "a cycle through " << p;
      at = parent.at(at);
    }
  }
}

}  // namespace
