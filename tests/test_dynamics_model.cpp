// Model building (argument checking), joint sign conventions and the configuration space
// (integrate, difference, configuration_rate) against independent formulas.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <regex>

#include "gait/dynamics/algorithms.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "model_factory.hpp"

namespace {

namespace dyn = gait::dynamics;
using dyn::JointType;
using Eigen::Vector3d;
using Eigen::VectorXd;
using gait::spatial::Inertia;
using gait::spatial::Transform;

Inertia unit_inertia() {
  Inertia inertia;
  inertia.mass = 1.0;
  inertia.inertia_about_com = Eigen::Matrix3d::Identity() * 0.1;
  return inertia;
}

/// Expects std::invalid_argument whose message matches the regex.
template <class F>
void expect_invalid(F&& f, const std::string& pattern) {
  try {
    f();
    ADD_FAILURE() << "no exception, expected one matching " << pattern;
  } catch (const std::invalid_argument& e) {
    EXPECT_TRUE(std::regex_search(e.what(), std::regex(pattern))) << e.what();
  }
}

TEST(DynamicsModel, RejectsBadBodies) {
  dyn::Model model(Vector3d(0, 0, -9.81));
  const auto I = Transform<double>::identity();
  expect_invalid([&] { model.add_body(1, JointType::revolute, Vector3d::UnitZ(), I, unit_inertia(), "a"); },
                 "parent body in \\[0, 0\\], got 1");
  expect_invalid([&] { model.add_body(0, JointType::revolute, Vector3d(0, 0, 2), I, unit_inertia(), "a"); },
                 "unit joint axis.*norm 2");
  Inertia negative = unit_inertia();
  negative.mass = -1.0;
  expect_invalid([&] { model.add_body(0, JointType::revolute, Vector3d::UnitZ(), I, negative, "a"); },
                 "non-negative mass, got -1");
  Inertia indefinite = unit_inertia();
  indefinite.inertia_about_com(2, 2) = -0.5;
  expect_invalid([&] { model.add_body(0, JointType::revolute, Vector3d::UnitZ(), I, indefinite, "a"); },
                 "positive semi-definite");
  Transform<double> sheared = I;
  sheared.E(0, 1) = 0.3;
  expect_invalid([&] { model.add_body(0, JointType::revolute, Vector3d::UnitZ(), sheared, unit_inertia(), "a"); },
                 "proper rotation");
  expect_invalid([&] { model.add_body(0, JointType::revolute, Vector3d::UnitZ(), I, unit_inertia(), ""); },
                 "non-empty body name");
  model.add_body(0, JointType::revolute, Vector3d::UnitZ(), I, unit_inertia(), "a");
  expect_invalid([&] { model.add_body(0, JointType::prismatic, Vector3d::UnitZ(), I, unit_inertia(), "a"); },
                 "unique body name");
  expect_invalid([&] { model.add_point(2, Vector3d::Zero(), "p"); }, "body in \\[0, 1\\], got 2");
  model.add_point(1, Vector3d::Zero(), "p");
  expect_invalid([&] { model.add_point(1, Vector3d::Zero(), "p"); }, "unique point name");
  expect_invalid([&] { (void)model.body_id("b"); }, "no body named \"b\"");
  expect_invalid([&] { (void)model.point_id("q"); }, "no point named \"q\"");
  EXPECT_EQ(model.body_id("world"), 0);
  EXPECT_EQ(model.body_id("a"), 1);
  EXPECT_EQ(model.num_bodies(), 2);
  EXPECT_EQ(model.num_moving_bodies(), 1);
}

TEST(DynamicsModel, RejectsWrongVectorSizes) {
  const dyn::Model model = gait::test::rabbit_model();
  dyn::Data<double> data(model);
  const VectorXd q = dyn::neutral_configuration(model), v = VectorXd::Zero(model.nv());
  expect_invalid([&] { dyn::rnea(model, data, VectorXd::Zero(3), v, v); }, "q must have size 7, got 3");
  expect_invalid([&] { dyn::aba(model, data, q, v, VectorXd::Zero(8)); }, "tau must have size 7, got 8");
  expect_invalid([&] { dyn::crba(model, data, VectorXd::Zero(2)); }, "size 7, got 2");
  expect_invalid([&] { dyn::point_jdot_v(model, data, q, v, 9); }, "point id in \\[0, 2\\], got 9");
  Eigen::Matrix<double, 6, Eigen::Dynamic> J;
  expect_invalid([&] { dyn::body_jacobian(model, data, q, 6, J); }, "body id in \\[0, 5\\], got 6");
}

TEST(DynamicsModel, DimensionsAndTopology) {
  const dyn::Model rabbit = gait::test::rabbit_model();
  EXPECT_EQ(rabbit.nq(), 7);
  EXPECT_EQ(rabbit.nv(), 7);
  EXPECT_EQ(rabbit.depth(), 3);
  EXPECT_NEAR(dyn::total_mass(rabbit), 20 + 2 * 6.8 + 2 * 3.2, 1e-12);
  const dyn::Model quadruped = gait::test::quadruped_model();
  EXPECT_EQ(quadruped.nq(), 19);
  EXPECT_EQ(quadruped.nv(), 18);
  EXPECT_EQ(quadruped.depth(), 4);
  EXPECT_NEAR(dyn::total_mass(quadruped), 76.0, 1e-12);  // seed 000 §5
  EXPECT_TRUE(quadruped.is_ancestor(1, quadruped.body_id("hind_left_shank")));
  EXPECT_FALSE(quadruped.is_ancestor(quadruped.body_id("front_left_hip"), quadruped.body_id("hind_left_shank")));
  EXPECT_EQ(gait::test::planar_chain_model(4).nv(), 7);
}

TEST(DynamicsModel, QuadrupedStandsAboutSixtyCentimetresWithBentKnees) {
  // Seed 000: 0.6 m standing height with the knees slightly bent. Hip −0.5 rad, knee +1 rad.
  const dyn::Model model = gait::test::quadruped_model();
  dyn::Data<double> data(model);
  VectorXd q = dyn::neutral_configuration(model);
  for (const char* leg : {"front_left", "front_right", "hind_left", "hind_right"}) {
    q[model.body(model.body_id(std::string(leg) + "_thigh")).q_index] = -0.5;
    q[model.body(model.body_id(std::string(leg) + "_shank")).q_index] = 1.0;
  }
  dyn::forward_kinematics(model, data, q);
  const double height = -dyn::point_position(model, data, model.point_id("front_left_foot")).z();
  EXPECT_NEAR(height, 0.6, 0.03);
}

TEST(DynamicsModel, PlanarPitchRotatesZTowardX) {
  // Stated convention: positive pitch rotates +z toward +x; (x, z) are parent-frame offsets.
  dyn::Model model(Vector3d(0, 0, -9.81));
  const int body = model.add_body(0, JointType::planar, Vector3d::UnitY(), Transform<double>::identity(),
                                  unit_inertia(), "base");
  const int top = model.add_point(body, Vector3d(0, 0, 1), "top");
  dyn::Data<double> data(model);
  VectorXd q(3);
  q << 0.2, -0.3, 0.4;
  dyn::forward_kinematics(model, data, q);
  const Vector3d expected(0.2 + std::sin(0.4), 0.0, -0.3 + std::cos(0.4));
  EXPECT_LT((dyn::point_position(model, data, top) - expected).norm(), 1e-15);
  // v = q̇: the velocity of the origin point is (ẋ, 0, ż) whatever the pitch.
  const int origin = model.add_point(body, Vector3d::Zero(), "origin");
  dyn::Data<double> data2(model);
  VectorXd v(3);
  v << 1.5, -0.7, 2.0;
  dyn::forward_kinematics(model, data2, q, v);
  EXPECT_LT((dyn::point_velocity(model, data2, origin) - Vector3d(1.5, 0, -0.7)).norm(), 1e-15);
}

TEST(DynamicsModel, RevoluteFollowsTheRightHandRule) {
  dyn::Model model(Vector3d(0, 0, -9.81));
  const Vector3d axis = Vector3d(1, 2, 3).normalized();
  const int body = model.add_body(0, JointType::revolute, axis, gait::spatial::translation(Vector3d(0.1, 0, 0)),
                                  unit_inertia(), "link");
  const int tip = model.add_point(body, Vector3d(0.3, -0.2, 0.5), "tip");
  dyn::Data<double> data(model);
  VectorXd q(1);
  q << 0.9;
  dyn::forward_kinematics(model, data, q);
  const Vector3d expected = Vector3d(0.1, 0, 0) + Eigen::AngleAxisd(0.9, axis) * Vector3d(0.3, -0.2, 0.5);
  EXPECT_LT((dyn::point_position(model, data, tip) - expected).norm(), 1e-15);
}

TEST(DynamicsModel, FreeFlyerVelocityIsInTheBodyFrame) {
  dyn::Model model(Vector3d(0, 0, -9.81));
  const int body = model.add_body(0, JointType::free_flyer, Vector3d::UnitZ(), Transform<double>::identity(),
                                  unit_inertia(), "base");
  const int origin = model.add_point(body, Vector3d::Zero(), "origin");
  const int offset = model.add_point(body, Vector3d(0.4, 0.0, 0.0), "offset");
  dyn::Data<double> data(model);
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.7, Vector3d(0, 1, 1).normalized()));
  VectorXd q(7);
  q << 1.0, 2.0, 3.0, rotation.x(), rotation.y(), rotation.z(), rotation.w();
  VectorXd v(6);
  v << 0.1, -0.2, 0.3, 1.0, 0.5, -0.5;
  dyn::forward_kinematics(model, data, q, v);
  const Eigen::Matrix3d R = rotation.toRotationMatrix();
  EXPECT_LT((dyn::point_position(model, data, origin) - Vector3d(1, 2, 3)).norm(), 1e-15);
  EXPECT_LT((dyn::point_velocity(model, data, origin) - R * v.tail<3>()).norm(), 1e-15);
  EXPECT_LT((dyn::point_velocity(model, data, offset) - R * (v.tail<3>() + v.head<3>().cross(Vector3d(0.4, 0, 0)))).norm(),
            1e-15);
}

TEST(DynamicsModel, IntegrateFollowsTheConstantBodyTwist) {
  // The free flyer moves on the SE(3) exponential: compare with a fine explicit integration of
  // ṗ = R v, Ṙ = R ω̂ (midpoint quaternion steps).
  const dyn::Model model = gait::test::quadruped_model();
  std::mt19937 rng(3u);
  const VectorXd q = gait::test::random_configuration(model, rng);
  const VectorXd v = gait::test::random_tangent(model, rng, 2.0);
  const VectorXd moved = dyn::integrate(model, q, v, 1.0);
  EXPECT_NEAR(moved.segment<4>(3).norm(), 1.0, 1e-15);
  Eigen::Quaterniond rotation(q[6], q[3], q[4], q[5]);
  Vector3d position = q.head<3>();
  const int steps = 20000;
  const double h = 1.0 / steps;
  const Eigen::Quaterniond increment(Eigen::AngleAxisd(v.head<3>().norm() * h, v.head<3>().normalized()));
  for (int k = 0; k < steps; ++k) {
    const Eigen::Quaterniond mid = rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * v.head<3>().norm() * h, v.head<3>().normalized()));
    position += h * (mid * Vector3d(v.segment<3>(3)));
    rotation = rotation * increment;
  }
  EXPECT_LT((moved.head<3>() - position).norm(), 1e-8);
  EXPECT_LT(Eigen::Quaterniond(moved[6], moved[3], moved[4], moved[5]).angularDistance(rotation), 1e-10);
  // Joints after the base just add v dt.
  EXPECT_LT((moved.tail(12) - (q.tail(12) + v.tail(12))).norm(), 1e-15);
}

TEST(DynamicsModel, DifferenceInvertsIntegrate) {
  std::mt19937 rng(4u);
  for (const auto& [name, model] : gait::test::all_models()) {
    SCOPED_TRACE(name);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    EXPECT_LT((dyn::difference(model, q, dyn::integrate(model, q, v, 1.0)) - v).norm(), 1e-12);
  }
}

TEST(DynamicsModel, ConfigurationRateIsTheDerivativeOfIntegrate) {
  std::mt19937 rng(6u);
  for (const auto& [name, model] : gait::test::all_models()) {
    SCOPED_TRACE(name);
    const VectorXd q = gait::test::random_configuration(model, rng);
    const VectorXd v = gait::test::random_tangent(model, rng);
    const double h = 1e-6;
    const VectorXd fd = (dyn::integrate(model, q, v, h) - dyn::integrate(model, q, v, -h)) / (2 * h);
    EXPECT_LT((dyn::configuration_rate(model, q, v) - fd).norm(), 1e-8);
  }
}

TEST(DynamicsModel, NormalizeConfigurationMakesQuaternionsUnit) {
  const dyn::Model model = gait::test::quadruped_model();
  VectorXd q = dyn::neutral_configuration(model);
  q.segment<4>(3) << 0.2, 0.4, -0.1, 2.0;
  dyn::normalize_configuration(model, q);
  EXPECT_NEAR(q.segment<4>(3).norm(), 1.0, 1e-15);
  EXPECT_NEAR(q[6] / q[3], 10.0, 1e-12);
}

}  // namespace
