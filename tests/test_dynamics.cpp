// Rigid-body dynamics checked against independent formulas on every model of the factory:
// RNEA against CRBA, ABA against the mass-matrix solve, gravity against the gradient of the
// potential energy, Jacobians against finite differences along integrate(q, ε e_k), energy
// conservation of the passive flow.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "gait/dynamics/algorithms.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "model_factory.hpp"

namespace {

using gait::dynamics::Data;
using gait::dynamics::Model;
using Eigen::MatrixXd;
using Eigen::VectorXd;
namespace dyn = gait::dynamics;

double relative_error(const VectorXd& value, const VectorXd& reference) {
  return (value - reference).norm() / std::max(reference.norm(), 1e-300);
}

class EveryModel : public ::testing::Test {
 protected:
  std::vector<gait::test::NamedModel> models = gait::test::all_models();
  std::mt19937 rng{7u};
};

TEST_F(EveryModel, RneaEqualsMassMatrixTimesAccelerationPlusBias) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd q = gait::test::random_configuration(model, rng);
      const VectorXd v = gait::test::random_tangent(model, rng);
      const VectorXd a = gait::test::random_tangent(model, rng);
      const VectorXd tau = dyn::rnea(model, data, q, v, a);
      const VectorXd bias = dyn::nonlinear_effects(model, data, q, v);
      const MatrixXd M = dyn::crba(model, data, q);
      EXPECT_LT(relative_error(M * a + bias, tau), 1e-10);
    }
  }
}

TEST_F(EveryModel, MassMatrixColumnsAreRneaWithUnitAccelerations) {
  // CRBA against RNEA's definition: column k of M is τ(q, 0, e_k) − τ(q, 0, 0).
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd zero = VectorXd::Zero(model.nv());
    const VectorXd gravity = dyn::rnea(model, data, q, zero, zero);
    MatrixXd from_rnea(model.nv(), model.nv());
    for (int k = 0; k < model.nv(); ++k)
      from_rnea.col(k) = dyn::rnea(model, data, q, zero, VectorXd::Unit(model.nv(), k)) - gravity;
    const MatrixXd M = dyn::crba(model, data, q);
    EXPECT_LT((M - from_rnea).norm() / M.norm(), 1e-12);
  }
}

TEST_F(EveryModel, MassMatrixIsSymmetricPositiveDefinite) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    for (int trial = 0; trial < 5; ++trial) {
      const MatrixXd M = dyn::crba(model, data, gait::test::random_configuration(model, rng));
      EXPECT_EQ((M - M.transpose()).norm(), 0.0);
      EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(M).eigenvalues().minCoeff(), 0.0);
    }
  }
}

TEST_F(EveryModel, AbaSolvesTheEquationOfMotion) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd q = gait::test::random_configuration(model, rng);
      const VectorXd v = gait::test::random_tangent(model, rng);
      const VectorXd tau = gait::test::random_tangent(model, rng, 10.0);
      const VectorXd ddq = dyn::aba(model, data, q, v, tau);
      const VectorXd bias = dyn::nonlinear_effects(model, data, q, v);
      const MatrixXd M = dyn::crba(model, data, q);
      const VectorXd expected = M.ldlt().solve(tau - bias);
      EXPECT_LT(relative_error(ddq, expected), 1e-10);
      // And RNEA inverts it.
      EXPECT_LT(relative_error(dyn::rnea(model, data, q, v, ddq), tau), 1e-10);
    }
  }
}

TEST_F(EveryModel, KineticEnergyIsHalfVMv) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    const double from_bodies = dyn::kinetic_energy(model, data, q, v);
    const double from_M = 0.5 * v.dot(dyn::crba(model, data, q) * v);
    EXPECT_NEAR(from_bodies, from_M, 1e-12 * from_M);
  }
}

TEST_F(EveryModel, GravityIsTheGradientOfThePotentialEnergy) {
  // G(q) = τ(q, 0, 0) = ∂U/∂q along the tangent directions integrate(q, ε e_k).
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd zero = VectorXd::Zero(model.nv());
    const VectorXd gravity = dyn::rnea(model, data, q, zero, zero);
    const auto potential = [&](const VectorXd& dq, VectorXd& out) {
      out.resize(1);
      out[0] = dyn::potential_energy(model, data, dyn::integrate(model, q, dq, 1.0));
    };
    const MatrixXd gradient = gait::numerics::central_difference_jacobian(potential, zero, 1);
    EXPECT_LT(gait::numerics::max_relative_error(gradient.transpose(), gravity, 1e-6), 1e-6);
  }
}

TEST_F(EveryModel, PointJacobianMatchesFiniteDifferences) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, model.nv());
    for (int point = 0; point < model.num_points(); ++point) {
      SCOPED_TRACE(model.point(point).name);
      dyn::point_jacobian(model, data, q, point, J);
      const auto position = [&](const VectorXd& dq, VectorXd& out) {
        dyn::forward_kinematics(model, data, dyn::integrate(model, q, dq, 1.0));
        out = dyn::point_position(model, data, point);
      };
      const MatrixXd fd = gait::numerics::central_difference_jacobian(position, VectorXd::Zero(model.nv()), 3);
      EXPECT_LT(gait::numerics::max_relative_error(J, fd, 1e-6), 1e-6);
      // The velocity of the recursive forward kinematics is J v.
      dyn::forward_kinematics(model, data, q, v);
      EXPECT_LT((dyn::point_velocity(model, data, point) - J * v).norm(), 1e-12 * (1.0 + (J * v).norm()));
    }
  }
}

TEST_F(EveryModel, JdotVIsTheDerivativeOfThePointVelocityAlongTheMotion) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    const double h = 1e-5;
    for (int point = 0; point < model.num_points(); ++point) {
      SCOPED_TRACE(model.point(point).name);
      const Eigen::Vector3d jdot_v = dyn::point_jdot_v(model, data, q, v, point);
      dyn::forward_kinematics(model, data, dyn::integrate(model, q, v, h), v);
      const Eigen::Vector3d ahead = dyn::point_velocity(model, data, point);
      dyn::forward_kinematics(model, data, dyn::integrate(model, q, v, -h), v);
      const Eigen::Vector3d behind = dyn::point_velocity(model, data, point);
      const Eigen::Vector3d fd = (ahead - behind) / (2 * h);
      EXPECT_LT((jdot_v - fd).norm(), 1e-6 * (1.0 + fd.norm()));
    }
  }
}

TEST_F(EveryModel, PointAccelerationIsJaPlusJdotV) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    const VectorXd a = gait::test::random_tangent(model, rng);
    Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, model.nv());
    for (int point = 0; point < model.num_points(); ++point) {
      dyn::point_jacobian(model, data, q, point, J);
      const Eigen::Vector3d jdot_v = dyn::point_jdot_v(model, data, q, v, point);
      dyn::forward_kinematics(model, data, q, v, a);
      const Eigen::Vector3d expected = J * a + jdot_v;
      EXPECT_LT((dyn::point_acceleration(model, data, point) - expected).norm(), 1e-11 * (1.0 + expected.norm()));
    }
  }
}

TEST_F(EveryModel, BodyJacobianGivesTheRecursiveBodyVelocity) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, model.nv());
    for (int body = 1; body < model.num_bodies(); ++body) {
      dyn::body_jacobian(model, data, q, body, J);
      const Eigen::Matrix<double, 6, 1> from_jacobian = J * v;
      dyn::forward_kinematics(model, data, q, v);
      EXPECT_LT((from_jacobian - data.v[static_cast<std::size_t>(body)]).norm(), 1e-12 * (1.0 + from_jacobian.norm()));
    }
  }
}

TEST_F(EveryModel, CenterOfMassMovesWithTheLinearMomentum) {
  // d/dt c = (1/m) Σ m_i ċ_i: compare the finite-difference COM velocity with the world-frame
  // linear momentum of the bodies, computed from their spatial momenta.
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    const double h = 1e-6;
    const Eigen::Vector3d fd = (dyn::center_of_mass(model, data, dyn::integrate(model, q, v, h)) -
                                dyn::center_of_mass(model, data, dyn::integrate(model, q, v, -h))) /
                               (2 * h);
    dyn::forward_kinematics(model, data, q, v);
    Eigen::Vector3d momentum = Eigen::Vector3d::Zero();
    for (int i = 1; i < model.num_bodies(); ++i) {
      const auto iu = static_cast<std::size_t>(i);
      const Eigen::Matrix<double, 6, 1> h_body = model.body(i).spatial_inertia * data.v[iu];
      momentum += data.world_to_body[iu].E.transpose() * h_body.tail<3>();
    }
    const Eigen::Vector3d expected = momentum / dyn::total_mass(model);
    EXPECT_LT((fd - expected).norm(), 1e-7 * (1.0 + expected.norm()));
  }
}

TEST_F(EveryModel, FloatingBaseTranslationFeelsTheTotalMass) {
  // Pushing a floating base without rotating it accelerates the whole robot: the translational
  // block of M is m_total 1 (planar: ẋ, ż; free flyer: body-frame linear velocity).
  for (const auto& [name, model] : models) {
    const auto& root = model.body(1);
    if (root.joint != dyn::JointType::planar && root.joint != dyn::JointType::free_flyer) continue;
    SCOPED_TRACE(name);
    Data<double> data(model);
    const MatrixXd M = dyn::crba(model, data, gait::test::random_configuration(model, rng));
    const double m = dyn::total_mass(model);
    if (root.joint == dyn::JointType::planar)
      EXPECT_LT((M.topLeftCorner(2, 2) - m * Eigen::Matrix2d::Identity()).norm(), 1e-12 * m);
    else
      EXPECT_LT((M.block(3, 3, 3, 3) - m * Eigen::Matrix3d::Identity()).norm(), 1e-12 * m);
  }
}

/// One classical RK4 step of (q, v) with q̇ = configuration_rate(q, v), v̇ = aba(q, v, 0).
void rk4_step(const Model& model, Data<double>& data, VectorXd& q, VectorXd& v, double h) {
  const VectorXd zero = VectorXd::Zero(model.nv());
  const auto accel = [&](const VectorXd& qs, const VectorXd& vs) { return VectorXd(dyn::aba(model, data, qs, vs, zero)); };
  const VectorXd k1q = dyn::configuration_rate(model, q, v), k1v = accel(q, v);
  const VectorXd q2 = q + 0.5 * h * k1q, v2 = v + 0.5 * h * k1v;
  const VectorXd k2q = dyn::configuration_rate(model, q2, v2), k2v = accel(q2, v2);
  const VectorXd q3 = q + 0.5 * h * k2q, v3 = v + 0.5 * h * k2v;
  const VectorXd k3q = dyn::configuration_rate(model, q3, v3), k3v = accel(q3, v3);
  const VectorXd q4 = q + h * k3q, v4 = v + h * k3v;
  const VectorXd k4q = dyn::configuration_rate(model, q4, v4), k4v = accel(q4, v4);
  q += h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q);
  v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
}

TEST_F(EveryModel, PassiveFlowConservesEnergy) {
  // τ = 0 over 5 s: the total energy drift, relative to the largest kinetic energy reached,
  // stays below 1e-8 (RK4, h = 0.5 ms; its global error is O(h⁴)).
  const double horizon = 5.0, h = 5e-4;
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    Data<double> data(model);
    VectorXd q = gait::test::random_configuration(model, rng, 0.5);
    VectorXd v = gait::test::random_tangent(model, rng, 0.5);
    const auto energy = [&] { return dyn::kinetic_energy(model, data, q, v) + dyn::potential_energy(model, data, q); };
    const double initial = energy();
    double worst_drift = 0.0, largest_kinetic = 0.0;
    for (int step = 0; step < static_cast<int>(horizon / h); ++step) {
      rk4_step(model, data, q, v, h);
      worst_drift = std::max(worst_drift, std::abs(energy() - initial));
      largest_kinetic = std::max(largest_kinetic, dyn::kinetic_energy(model, data, q, v));
    }
    EXPECT_GT(largest_kinetic, 0.0);
    std::printf("  %-18s relative energy drift over %.0f s: %.2e\n", name.c_str(), horizon, worst_drift / largest_kinetic);
    EXPECT_LT(worst_drift / largest_kinetic, 1e-8) << "drift " << worst_drift << " J, max kinetic " << largest_kinetic;
  }
}

}  // namespace
