// Seed 000's recursive operational-space algorithms (Tables 1 and 2, with body renumbering)
// against the direct formulas (eqs. 10–13, 20–26), and both against the task-space equation of
// motion built from the articulated-body algorithm or a KKT solve of the constrained dynamics.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "gait/dynamics/algorithms.hpp"
#include "gait/dynamics/operational_space.hpp"
#include "model_factory.hpp"

namespace {

namespace dyn = gait::dynamics;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Vec6 = Eigen::Matrix<double, 6, 1>;

double relative(const MatrixXd& value, const MatrixXd& reference) { return (value - reference).norm() / reference.norm(); }

/// A trot mid-stance pose: knees bent, small random perturbations of every joint and the base.
VectorXd trot_configuration(const dyn::Model& model, std::mt19937& rng) {
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  VectorXd q = gait::test::random_configuration(model, rng, 0.3);
  for (const char* leg : {"front_left", "front_right", "hind_left", "hind_right"}) {
    q[model.body(model.body_id(std::string(leg) + "_thigh")).q_index] = -0.5 + jitter(rng);
    q[model.body(model.body_id(std::string(leg) + "_shank")).q_index] = 1.0 + jitter(rng);
    q[model.body(model.body_id(std::string(leg) + "_hip")).q_index] = 0.5 * jitter(rng);
  }
  return q;
}

MatrixXd stacked_contact_jacobian(const dyn::Model& model, dyn::Data<double>& data, const VectorXd& q,
                                  const std::vector<int>& contacts) {
  MatrixXd Jc(3 * contacts.size(), model.nv());
  Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, model.nv());
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    dyn::point_jacobian(model, data, q, contacts[k], J);
    Jc.middleRows(3 * static_cast<Eigen::Index>(k), 3) = J;
  }
  return Jc;
}

/// v with the contact points at rest: v projected on the null space of J_c.
VectorXd constrained_velocity(const MatrixXd& Jc, const VectorXd& v) {
  return v - Jc.transpose() * (Jc * Jc.transpose()).ldlt().solve(Jc * v);
}

class OperationalSpace : public ::testing::Test {
 protected:
  dyn::Model model = gait::test::quadruped_model();
  dyn::Data<double> data{model};
  std::mt19937 rng{2015u};
};

TEST_F(OperationalSpace, RecursiveMatchesDirectForTheTorso) {
  const dyn::OperationalSpaceModel os_model(model, 1);
  dyn::OperationalSpaceData os(os_model);
  for (int trial = 0; trial < 10; ++trial) {
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng, 2.0);
    const auto& recursive = dyn::operational_space(os_model, os, q, v);
    const auto direct = dyn::operational_space_direct(model, data, q, v, 1);
    EXPECT_LT(relative(recursive.inertia, direct.inertia), 1e-11);
    EXPECT_LT(relative(recursive.jacobian_pseudoinverse_transpose, direct.jacobian_pseudoinverse_transpose), 1e-11);
    EXPECT_LT(relative(recursive.bias, direct.bias), 1e-11);
  }
}

TEST_F(OperationalSpace, RenumberingMakesAnyBodyTheTask) {
  // §4.3: every body of the quadruped as the task body (paths of up to three reversed joints).
  for (int task = 2; task < model.num_bodies(); ++task) {
    SCOPED_TRACE(model.body(task).name);
    const dyn::OperationalSpaceModel os_model(model, task);
    ASSERT_TRUE(os_model.is_renumbered());
    ASSERT_EQ(os_model.renumbered().body(1).name, model.body(task).name);
    dyn::OperationalSpaceData os(os_model);
    for (int trial = 0; trial < 3; ++trial) {
      const VectorXd q = gait::test::random_configuration(model, rng);
      const VectorXd v = gait::test::random_tangent(model, rng, 2.0);
      const auto& recursive = dyn::operational_space(os_model, os, q, v);
      const auto direct = dyn::operational_space_direct(model, data, q, v, task);
      EXPECT_LT(relative(recursive.inertia, direct.inertia), 1e-9);
      EXPECT_LT(relative(recursive.jacobian_pseudoinverse_transpose, direct.jacobian_pseudoinverse_transpose), 1e-9);
      EXPECT_LT(relative(recursive.bias, direct.bias), 1e-9);
    }
  }
}

TEST_F(OperationalSpace, RenumberedTreeHasTheSameDynamics) {
  // The renumbered tree is the same mechanism: same mass, and the same kinetic and potential
  // energy at the mapped state.
  const int task = model.body_id("front_right_shank");
  const dyn::OperationalSpaceModel os_model(model, task);
  const dyn::Model& renumbered = os_model.renumbered();
  EXPECT_NEAR(dyn::total_mass(renumbered), dyn::total_mass(model), 1e-12);
  dyn::Data<double> renumbered_data(renumbered);
  const VectorXd q = gait::test::random_configuration(model, rng);
  const VectorXd v = gait::test::random_tangent(model, rng);
  dyn::forward_kinematics(model, data, q, v);
  VectorXd q_new(renumbered.nq()), v_new(renumbered.nv());
  os_model.map_state(data, q, v, q_new, v_new);
  EXPECT_NEAR(dyn::kinetic_energy(renumbered, renumbered_data, q_new, v_new), dyn::kinetic_energy(model, data, q, v), 1e-10);
  EXPECT_NEAR(dyn::potential_energy(renumbered, renumbered_data, q_new), dyn::potential_energy(model, data, q), 1e-10);
  dyn::forward_kinematics(model, data, q, v);
  dyn::forward_kinematics(renumbered, renumbered_data, q_new, v_new);
  for (int p = 0; p < model.num_points(); ++p) {
    EXPECT_LT((dyn::point_position(renumbered, renumbered_data, p) - dyn::point_position(model, data, p)).norm(), 1e-12);
    EXPECT_LT((dyn::point_velocity(renumbered, renumbered_data, p) - dyn::point_velocity(model, data, p)).norm(), 1e-12);
  }
}

TEST_F(OperationalSpace, TaskEquationOfMotionHoldsWithoutContacts) {
  // Λ ẍ + b = J̄ᵀ Γ with ẍ = J_t q̈ + J̇_t v and q̈ = ABA(q, v, Γ): an independent check.
  for (const int task : {1, model.body_id("hind_left_thigh")}) {
    const dyn::OperationalSpaceModel os_model(model, task);
    dyn::OperationalSpaceData os(os_model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    const VectorXd gamma = gait::test::random_tangent(model, rng, 20.0);
    const auto result = dyn::operational_space(os_model, os, q, v);
    const VectorXd qdd = dyn::aba(model, data, q, v, gamma);
    Eigen::Matrix<double, 6, Eigen::Dynamic> Jt(6, model.nv());
    dyn::body_jacobian(model, data, q, task, Jt);
    const Vec6 xdd = Jt * qdd + dyn::task_bias_acceleration(model, data, q, v, task);
    const Vec6 lhs = result.inertia * xdd + result.bias;
    const Vec6 rhs = result.jacobian_pseudoinverse_transpose * gamma;
    EXPECT_LT((lhs - rhs).norm() / rhs.norm(), 1e-10);
    // J̄ is a generalised inverse of J_t: J_t J̄ = 1.
    EXPECT_LT((Jt * result.jacobian_pseudoinverse_transpose.transpose() - Eigen::Matrix<double, 6, 6>::Identity()).norm(), 1e-10);
  }
}

TEST_F(OperationalSpace, DirectContactFormulasMatchTheConstrainedDynamics) {
  // eqs. 20–26 against a KKT solve: [H −J_cᵀ; J_c 0] [q̈; λ] = [Γ − nle; −J̇_c v].
  const std::vector<int> contacts{model.point_id("front_left_foot"), model.point_id("hind_right_foot")};
  const VectorXd q = trot_configuration(model, rng);
  const MatrixXd Jc = stacked_contact_jacobian(model, data, q, contacts);
  const VectorXd v = constrained_velocity(Jc, gait::test::random_tangent(model, rng));
  const VectorXd gamma = gait::test::random_tangent(model, rng, 20.0);
  const auto direct = dyn::operational_space_direct(model, data, q, v, 1, contacts);
  const int n = model.nv(), m = static_cast<int>(Jc.rows());
  MatrixXd kkt = MatrixXd::Zero(n + m, n + m);
  kkt.topLeftCorner(n, n) = dyn::crba(model, data, q);
  kkt.topRightCorner(n, m) = -Jc.transpose();
  kkt.bottomLeftCorner(m, n) = Jc;
  VectorXd rhs(n + m);
  rhs.head(n) = gamma - dyn::nonlinear_effects(model, data, q, v);
  for (std::size_t k = 0; k < contacts.size(); ++k)
    rhs.segment<3>(n + 3 * static_cast<Eigen::Index>(k)) = -dyn::point_jdot_v(model, data, q, v, contacts[k]);
  const VectorXd qdd = kkt.fullPivLu().solve(rhs).head(n);
  Eigen::Matrix<double, 6, Eigen::Dynamic> Jt(6, n);
  dyn::body_jacobian(model, data, q, 1, Jt);
  const Vec6 xdd = Jt * qdd + dyn::task_bias_acceleration(model, data, q, v, 1);
  const Vec6 task_force = direct.jacobian_pseudoinverse_transpose * gamma;
  EXPECT_LT((direct.inertia * xdd + direct.bias - task_force).norm() / task_force.norm(), 1e-9);
}

struct SweepPoint {
  double normalized_mass, inertia_error, pseudoinverse_error, bias_error;
};

std::vector<SweepPoint> ground_mass_sweep(const dyn::Model& model, dyn::Data<double>& data, const VectorXd& q,
                                          const VectorXd& v, const std::vector<int>& contacts) {
  const dyn::OperationalSpaceModel os_model(model, 1, contacts);
  dyn::OperationalSpaceData os(os_model);
  const auto direct = dyn::operational_space_direct(model, data, q, v, 1, contacts);
  const double total = dyn::total_mass(model);
  std::vector<SweepPoint> sweep;
  for (int step = -16; step <= 48; ++step) {  // normalised ground mass 1e-4 … 1e12, quarter decades
    const double normalized = std::pow(10.0, step / 4.0);
    const auto& recursive = dyn::operational_space(os_model, os, q, v, normalized * total);
    sweep.push_back({normalized, relative(recursive.inertia, direct.inertia),
                     relative(recursive.jacobian_pseudoinverse_transpose, direct.jacobian_pseudoinverse_transpose),
                     relative(recursive.bias, direct.bias)});
  }
  return sweep;
}

TEST_F(OperationalSpace, GroundMassErrorFallsThenRisesAroundEquation58) {
  // Seed Fig. 7: the big-ground-inertia error falls like 1/m_g until rounding (∝ m_g ε) takes
  // over; the minimum lies within a decade of eq. 58's m_min/√ε.
  const std::vector<int> contacts{model.point_id("front_left_foot"), model.point_id("hind_right_foot")};
  const dyn::OperationalSpaceModel os_model(model, 1, contacts);
  const double heuristic = os_model.recommended_ground_mass() / dyn::total_mass(model);
  for (int trial = 0; trial < 5; ++trial) {
    SCOPED_TRACE(trial);
    const VectorXd q = trot_configuration(model, rng);
    const MatrixXd Jc = stacked_contact_jacobian(model, data, q, contacts);
    const VectorXd v = constrained_velocity(Jc, gait::test::random_tangent(model, rng));
    const auto sweep = ground_mass_sweep(model, data, q, v, contacts);
    for (const auto member : {&SweepPoint::inertia_error, &SweepPoint::bias_error}) {
      std::size_t best = 0;
      for (std::size_t k = 0; k < sweep.size(); ++k)
        if (sweep[k].*member < sweep[best].*member) best = k;
      const double minimum = sweep[best].*member;
      EXPECT_GT(sweep.front().*member, 1e3 * minimum) << "the error must fall";
      EXPECT_GT(sweep.back().*member, 1e2 * minimum) << "and rise again";
      EXPECT_LE(std::abs(std::log10(sweep[best].normalized_mass / heuristic)), 1.0)
          << "minimum at " << sweep[best].normalized_mass << ", eq. 58 at " << heuristic;
      EXPECT_LT(minimum, 1e-6);
    }
    if (trial == 0) {
      std::printf("  normalised ground mass, relative error of Λ, J̄ᵀ, b (eq. 58: %.3g)\n", heuristic);
      for (const auto& point : sweep)
        std::printf("  %10.3g  %10.3g  %10.3g  %10.3g\n", point.normalized_mass, point.inertia_error,
                    point.pseudoinverse_error, point.bias_error);
    }
  }
}

TEST_F(OperationalSpace, RejectsUnsupportedTrees) {
  EXPECT_THROW(dyn::OperationalSpaceModel(gait::test::rabbit_model(), 1), std::invalid_argument);
  EXPECT_THROW(dyn::OperationalSpaceModel(model, 0), std::invalid_argument);
  EXPECT_THROW(dyn::OperationalSpaceModel(model, 1, {99}), std::invalid_argument);
  const dyn::OperationalSpaceModel os_model(model, 1, {0});
  dyn::OperationalSpaceData os(os_model);
  const VectorXd q = dyn::neutral_configuration(model);
  EXPECT_THROW(dyn::operational_space(os_model, os, q, VectorXd::Zero(3)), std::invalid_argument);
  EXPECT_THROW(dyn::operational_space(os_model, os, q, VectorXd::Zero(model.nv()), -1.0), std::invalid_argument);
}

}  // namespace
