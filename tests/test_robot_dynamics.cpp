// The robot in generalised coordinates against independent formulas: closed-form leg kinematics,
// finite-difference Jacobians, the mass matrix as the Hessian of the kinetic energy, the bias
// vector from Lagrange's equations, spring forces from the spring energy, and the AutoDiff scalar.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <numbers>

#include "gait/numerics/finite_difference.hpp"
#include "gait/robot/robot.hpp"
#include "paths.hpp"

namespace {

using gait::robot::Robot;
using gait::robot::RobotData;
using Eigen::MatrixXd;
using Eigen::VectorXd;

const Robot& mabel() {
  static const Robot robot = gait::robot::load_robot(gait::test::source_path("data/robots/mabel.toml"));
  return robot;
}
const Robot& rabbit() {
  static const Robot robot = gait::robot::load_robot(gait::test::source_path("data/robots/rabbit.toml"));
  return robot;
}

/// A running-like MABEL configuration: legs near vertical (q_LA ≈ π), knees bent, stance spring
/// compressed; plus a random perturbation.
VectorXd mabel_configuration(unsigned seed) {
  std::srand(seed);
  VectorXd q(9);
  //   q_LA_st  q_mLS_st  q_Bsp_st  q_LA_sw  q_mLS_sw  q_Bsp_sw  q_Tor  p_h  p_v
  q << std::numbers::pi + 0.1, 6.0, 0.4, std::numbers::pi - 0.2, 8.0, 0.0, 0.05, 0.3, 0.95;
  q += 0.05 * VectorXd::Random(9);
  q[5] = 0.0;
  return q;
}

VectorXd rabbit_configuration(unsigned seed) {
  std::srand(seed);
  VectorXd q(7);
  //   hip_st knee_st hip_sw knee_sw  q_Tor  p_h  p_v
  q << -0.2, 0.15, 0.25, 0.3, 0.1, 0.0, 0.78;
  return q + 0.05 * VectorXd::Random(7);
}

std::vector<std::pair<const Robot*, VectorXd>> cases() {
  return {{&mabel(), mabel_configuration(1)}, {&mabel(), mabel_configuration(2)}, {&rabbit(), rabbit_configuration(3)}};
}

TEST(RobotDynamics, MabelToeFollowsTheLegAngleAndLegLength) {
  // With q_LS half the knee angle and 0.5 m links, the toe is at distance cos(q_LS) from the hip
  // along the absolute leg direction q_Tor + q_LA, measured from the upward vertical about +y.
  const Robot& robot = mabel();
  RobotData<double> data(robot);
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const VectorXd q = mabel_configuration(seed);
    for (const std::string leg : {"st", "sw"}) {
      const double q_LA = q[robot.coordinate_index("q_LA_" + leg)];
      const double q_LS = 0.0318 * q[robot.coordinate_index("q_mLS_" + leg)] + 0.193 * q[robot.coordinate_index("q_Bsp_" + leg)];
      const double phi = q[robot.coordinate_index("q_Tor")] + q_LA;
      const double r = 1.0 * std::cos(q_LS);
      const Eigen::Vector3d toe = gait::robot::point_position<double>(robot, data, q, robot.point_index("toe_" + leg));
      EXPECT_NEAR(toe.x(), q[7] + r * std::sin(phi), 1e-12);
      EXPECT_NEAR(toe.y(), 0.0, 1e-15);
      EXPECT_NEAR(toe.z(), q[8] + r * std::cos(phi), 1e-12);
    }
  }
}

TEST(RobotDynamics, RabbitToeFollowsTheJointAngles) {
  const Robot& robot = rabbit();
  RobotData<double> data(robot);
  const VectorXd q = rabbit_configuration(7);
  // Femur hangs down at zero hip angle; angles add along the chain, positive about +y.
  const double femur = q[4] + q[0], tibia = femur + q[1];
  const Eigen::Vector3d toe = gait::robot::point_position<double>(robot, data, q, robot.point_index("toe_st"));
  EXPECT_NEAR(toe.x(), q[5] - 0.4 * std::sin(femur) - 0.4 * std::sin(tibia), 1e-12);
  EXPECT_NEAR(toe.z(), q[6] - 0.4 * std::cos(femur) - 0.4 * std::cos(tibia), 1e-12);
  const Eigen::Vector3d head = gait::robot::point_position<double>(robot, data, q, robot.point_index("head"));
  EXPECT_NEAR(head.x(), q[5] + 0.625 * std::sin(q[4]), 1e-12);
  EXPECT_NEAR(head.z(), q[6] + 0.625 * std::cos(q[4]), 1e-12);
}

TEST(RobotDynamics, PointJacobianAndJdotDqMatchFiniteDifferences) {
  for (const auto& [robot, q] : cases()) {
    RobotData<double> data(*robot);
    const VectorXd dq = VectorXd::Random(robot->num_coordinates());
    for (int point = 0; point < robot->num_points(); ++point) {
      gait::robot::Matrix3X<double> J;
      gait::robot::point_jacobian<double>(*robot, data, q, point, J);
      const MatrixXd J_fd = gait::numerics::central_difference_jacobian(
          [&](const VectorXd& x, VectorXd& out) { out = gait::robot::point_position<double>(*robot, data, x, point); }, q, 3);
      EXPECT_LT((J - J_fd).cwiseAbs().maxCoeff(), 1e-8) << robot->name() << " point " << point;
      // Velocity is J q̇.
      const Eigen::Vector3d v = gait::robot::point_velocity<double>(*robot, data, q, dq, point);
      EXPECT_LT((v - J * dq).cwiseAbs().maxCoeff(), 1e-12);
      // J̇ q̇ = d/dt (J q̇) along q(t) = q + t q̇ at fixed q̇.
      const double h = 1e-6;
      gait::robot::Matrix3X<double> J_plus, J_minus;
      gait::robot::point_jacobian<double>(*robot, data, VectorXd(q + h * dq), point, J_plus);
      gait::robot::point_jacobian<double>(*robot, data, VectorXd(q - h * dq), point, J_minus);
      const Eigen::Vector3d jdot_fd = (J_plus - J_minus) * dq / (2 * h);
      const Eigen::Vector3d jdot = gait::robot::point_jdot_dq<double>(*robot, data, q, dq, point);
      EXPECT_LT((jdot - jdot_fd).cwiseAbs().maxCoeff(), 1e-7 * (1 + jdot_fd.norm())) << robot->name() << " point " << point;
      gait::robot::Matrix2X<double> J2;
      gait::robot::planar_point_jacobian<double>(*robot, data, q, point, J2);
      EXPECT_EQ((J2.row(0) - J.row(0)).cwiseAbs().maxCoeff(), 0.0);
      EXPECT_EQ((J2.row(1) - J.row(2)).cwiseAbs().maxCoeff(), 0.0);
    }
    EXPECT_TRUE(robot->is_planar());
  }
}

TEST(RobotDynamics, MassMatrixIsTheHessianOfKineticEnergy) {
  // K is quadratic in q̇, so the central second difference is exact for any step.
  for (const auto& [robot, q] : cases()) {
    RobotData<double> data(*robot);
    const int n = robot->num_coordinates();
    const MatrixXd D = gait::robot::mass_matrix<double>(*robot, data, q);
    MatrixXd hessian(n, n);
    const VectorXd dq0 = VectorXd::Random(n);
    const double h = 0.5;
    auto K = [&](const VectorXd& dq) { return gait::robot::kinetic_energy<double>(*robot, data, q, dq); };
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const VectorXd ei = h * VectorXd::Unit(n, i), ej = h * VectorXd::Unit(n, j);
        hessian(i, j) = (K(dq0 + ei + ej) - K(dq0 + ei - ej) - K(dq0 - ei + ej) + K(dq0 - ei - ej)) / (4 * h * h);
      }
    // Rounding of K (tens of J) over (2h)² bounds the agreement at ~1e-13 of the largest entry.
    EXPECT_LT((D - hessian).cwiseAbs().maxCoeff() / D.cwiseAbs().maxCoeff(), 1e-12) << robot->name();
    EXPECT_LT(gait::numerics::max_relative_error(D, hessian, 1e-6), 1e-8) << robot->name();
    EXPECT_LT((D - D.transpose()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(D).eigenvalues().minCoeff(), 0.0);
  }
}

TEST(RobotDynamics, BiasSatisfiesLagrangesEquations) {
  // d/dt ∂K/∂q̇ − ∂K/∂q + ∂V/∂q = D q̈ + (Ḋ q̇ − ∂K/∂q + ∂V/∂q): so coriolis + gravity must equal
  // Ḋ q̇ − ∂K/∂q + ∂V/∂q, each term by finite differences of the energies and of D.
  for (const auto& [robot, q] : cases()) {
    RobotData<double> data(*robot);
    const int n = robot->num_coordinates();
    const VectorXd dq = VectorXd::Random(n);
    gait::robot::bias_forces<double>(*robot, data, q, dq);
    const VectorXd coriolis = data.coriolis, gravity = data.gravity;
    const double h = 1e-5;
    const MatrixXd D_plus = gait::robot::mass_matrix<double>(*robot, data, VectorXd(q + h * dq));
    const MatrixXd D_minus = gait::robot::mass_matrix<double>(*robot, data, VectorXd(q - h * dq));
    const VectorXd Ddot_dq = (D_plus - D_minus) * dq / (2 * h);
    VectorXd dK_dq(n), dV_dq(n);
    for (int i = 0; i < n; ++i) {
      const VectorXd e = h * VectorXd::Unit(n, i);
      dK_dq[i] = (gait::robot::kinetic_energy<double>(*robot, data, VectorXd(q + e), dq) -
                  gait::robot::kinetic_energy<double>(*robot, data, VectorXd(q - e), dq)) / (2 * h);
      dV_dq[i] = (gait::robot::gravitational_energy<double>(*robot, data, VectorXd(q + e)) -
                  gait::robot::gravitational_energy<double>(*robot, data, VectorXd(q - e))) / (2 * h);
    }
    const double scale = 1.0 + gravity.cwiseAbs().maxCoeff();
    EXPECT_LT((gravity - dV_dq).cwiseAbs().maxCoeff() / scale, 1e-8) << robot->name();
    EXPECT_LT((coriolis - (Ddot_dq - dK_dq)).cwiseAbs().maxCoeff() / (1.0 + coriolis.cwiseAbs().maxCoeff()), 1e-7)
        << robot->name();
  }
}

// compute_dynamics shares one kinematics pass between D and H (and the gravity with the velocity
// products); it must give what mass_matrix and bias_forces give on their own, also when its
// workspace last held another state.
TEST(RobotDynamics, ComputeDynamicsEqualsMassMatrixAndBiasForcesCalledAlone) {
  for (const auto& [robot, q] : cases()) {
    const int n = robot->num_coordinates();
    const VectorXd dq = VectorXd::Random(n);
    RobotData<double> shared(*robot), alone(*robot);
    gait::robot::compute_dynamics<double>(*robot, shared, VectorXd(q + 0.1 * VectorXd::Ones(n)), VectorXd(-dq));
    gait::robot::compute_dynamics<double>(*robot, shared, q, dq);
    const MatrixXd D = gait::robot::mass_matrix<double>(*robot, alone, q);
    gait::robot::bias_forces<double>(*robot, alone, q, dq);
    EXPECT_LE((shared.mass_matrix - D).cwiseAbs().maxCoeff(), 1e-13 * D.cwiseAbs().maxCoeff()) << robot->name();
    const double scale = 1.0 + alone.bias.cwiseAbs().maxCoeff();
    EXPECT_LE((shared.bias - alone.bias).cwiseAbs().maxCoeff(), 1e-13 * scale) << robot->name();
    EXPECT_LE((shared.gravity - alone.gravity).cwiseAbs().maxCoeff(), 1e-13 * scale) << robot->name();
    EXPECT_LE((shared.coriolis - alone.coriolis).cwiseAbs().maxCoeff(), 1e-13 * scale) << robot->name();
    // The velocity products are there (a sweep that dropped them would leave coriolis at zero).
    EXPECT_GT(shared.coriolis.cwiseAbs().maxCoeff(), 1e-3) << robot->name();
  }
}

// The recursive inverse dynamics against the direct formula D q̈ + H (MABEL: boom, springs,
// rotors, transmission; RABBIT: none of them).
TEST(RobotDynamics, InverseDynamicsEqualsMassMatrixTimesAccelerationPlusBias) {
  for (const auto& [robot, q] : cases()) {
    const int n = robot->num_coordinates();
    const VectorXd dq = VectorXd::Random(n), ddq = 10.0 * VectorXd::Random(n);
    RobotData<double> data(*robot);
    gait::robot::compute_dynamics<double>(*robot, data, q, dq);
    const VectorXd direct = data.mass_matrix * ddq + data.bias;
    const VectorXd recursive = gait::robot::inverse_dynamics<double>(*robot, data, q, dq, ddq);
    EXPECT_LE((recursive - direct).cwiseAbs().maxCoeff(), 1e-11 * (1.0 + direct.cwiseAbs().maxCoeff())) << robot->name();
    // At q̈ = 0 it is H alone.
    const VectorXd at_rest = gait::robot::inverse_dynamics<double>(*robot, data, q, dq, VectorXd::Zero(n));
    EXPECT_LE((at_rest - data.bias).cwiseAbs().maxCoeff(), 1e-11 * (1.0 + data.bias.cwiseAbs().maxCoeff())) << robot->name();
  }
}

TEST(RobotDynamics, MabelHipCarriesTheWholeMassAndTheBoom) {
  // Translating the hip moves every body rigidly: D(p_h, p_h) = D(p_v, p_v) = linkage mass + boom
  // translational mass, and ∂V/∂p_v = (linkage mass + boom weight mass) g (mabel.md numbers).
  const Robot& robot = mabel();
  RobotData<double> data(robot);
  const VectorXd q = mabel_configuration(4);
  const double links = 40.9 + 2 * 3.2 + 2 * 2.9;
  EXPECT_NEAR(robot.linkage_mass(), links, 1e-12);
  const MatrixXd D = gait::robot::mass_matrix<double>(robot, data, q);
  const int ph = robot.coordinate_index("p_h"), pv = robot.coordinate_index("p_v");
  EXPECT_NEAR(D(ph, ph), links + 10.0 / 3.0, 1e-10);
  EXPECT_NEAR(D(pv, pv), links + 10.0 / 3.0, 1e-10);
  EXPECT_NEAR(D(ph, pv), 0.0, 1e-10);
  gait::robot::bias_forces<double>(robot, data, q, VectorXd::Zero(9));
  EXPECT_NEAR(data.gravity[pv], (links + 5.0) * 9.81, 1e-9);
  EXPECT_NEAR(data.gravity[ph], 0.0, 1e-10);
  // Rotors: the leg-angle motor adds J/r² = 1.5e-4 · 31.45² to D(q_LA, q_LA) on top of the linkage.
  const int la = robot.coordinate_index("q_LA_st");
  EXPECT_NEAR(robot.rotor_inertia()(la, la), 1.5e-4 * 31.45 * 31.45, 1e-9);
  // A motor torque u on the leg-angle motor is 31.45 u on q_LA.
  EXPECT_NEAR(robot.input_matrix()(la, robot.actuator_index("u_LA_st")), 31.45, 1e-9);
}

TEST(RobotDynamics, SpringForceIsMinusTheSpringEnergyGradientAndUnilateral) {
  const Robot& robot = mabel();
  const int n = 9, bsp = robot.coordinate_index("q_Bsp_st");
  VectorXd q = mabel_configuration(5);
  q[robot.coordinate_index("q_Bsp_sw")] = 0.1;  // both springs compressed: away from the kink at the stop
  const VectorXd dq = VectorXd::Zero(n);
  const VectorXd tau = gait::robot::spring_forces<double>(robot, q, dq);
  VectorXd gradient(n);
  const double h = 1e-6;
  for (int i = 0; i < n; ++i) {
    const VectorXd e = h * VectorXd::Unit(n, i);
    gradient[i] = (gait::robot::spring_energy<double>(robot, VectorXd(q + e)) -
                   gait::robot::spring_energy<double>(robot, VectorXd(q - e))) / (2 * h);
  }
  EXPECT_LT((tau + gradient).cwiseAbs().maxCoeff(), 1e-6);
  // Compressed: the stated 3170 N·m/rad in leg-shape coordinates is 3170 · 0.193² on the pulley.
  EXPECT_NEAR(tau[bsp], -3170.0 * 0.193 * 0.193 * q[bsp], 1e-9);
  EXPECT_LT(tau[bsp], 0.0);
  // Beyond the stop (extension) the unilateral spring exerts nothing and stores nothing.
  q[bsp] = -0.1;
  EXPECT_EQ(gait::robot::spring_forces<double>(robot, q, dq)[bsp], 0.0);
  q[robot.coordinate_index("q_Bsp_sw")] = -0.2;
  EXPECT_EQ(gait::robot::spring_energy<double>(robot, q), 0.0);
}

TEST(RobotDynamics, AutoDiffGradientOfKineticEnergyIsMassMatrixTimesVelocity) {
  using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
  const Robot& robot = mabel();
  const int n = robot.num_coordinates();
  const VectorXd q = mabel_configuration(6), dq = VectorXd::Random(n);
  RobotData<double> data(robot);
  const VectorXd D_dq = gait::robot::mass_matrix<double>(robot, data, q) * dq;
  RobotData<AD> ad_data(robot);
  gait::robot::VectorX<AD> q_ad(n), dq_ad(n);
  for (int i = 0; i < n; ++i) {
    q_ad[i] = AD(q[i], VectorXd::Zero(n));
    dq_ad[i] = AD(dq[i], n, i);
  }
  const AD K = gait::robot::kinetic_energy<AD>(robot, ad_data, q_ad, dq_ad);
  EXPECT_NEAR(K.value(), 0.5 * dq.dot(D_dq), 1e-10);
  EXPECT_LT((K.derivatives() - D_dq).cwiseAbs().maxCoeff(), 1e-10);
  // The AutoDiff bias equals the double bias.
  gait::robot::bias_forces<AD>(robot, ad_data, q_ad, dq_ad);
  const VectorXd bias = gait::robot::bias_forces<double>(robot, data, q, dq);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(ad_data.bias[i].value(), bias[i], 1e-10);
}

}  // namespace
