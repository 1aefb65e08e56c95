// Spatial algebra identities (Featherstone's conventions), each checked against an independent
// formula: explicit 6×6 matrices, Eigen's AngleAxis, the parallel-axis theorem.
#include <gtest/gtest.h>

#include <random>

#include "gait/spatial/spatial.hpp"

namespace {

using gait::spatial::Inertia;
using gait::spatial::Mat6;
using gait::spatial::Transform;
using gait::spatial::Vec6;
using Mat6d = Mat6<double>;
using Vec6d = Vec6<double>;

class SpatialTest : public ::testing::Test {
 protected:
  std::mt19937 rng{20240611u};
  std::uniform_real_distribution<double> centred{-1.0, 1.0};

  Eigen::Vector3d random_vector3() { return {centred(rng), centred(rng), centred(rng)}; }
  Vec6d random_vector6() {
    Vec6d v;
    for (int k = 0; k < 6; ++k) v[k] = centred(rng);
    return v;
  }
  Transform<double> random_transform() {
    Eigen::Quaterniond q(centred(rng), centred(rng), centred(rng), centred(rng));
    q.normalize();
    return Transform<double>{q.toRotationMatrix(), random_vector3()};
  }
  Inertia random_inertia() {
    Inertia inertia;
    inertia.mass = 0.5 + std::abs(centred(rng));
    inertia.com = 0.3 * random_vector3();
    const Eigen::Matrix3d R = random_transform().E;
    const Eigen::Vector3d moments(0.2 + 0.1 * centred(rng), 0.2 + 0.1 * centred(rng), 0.2 + 0.1 * centred(rng));
    inertia.inertia_about_com = R * moments.asDiagonal() * R.transpose();
    return inertia;
  }
};

TEST_F(SpatialTest, InverseComposesToIdentity) {
  for (int trial = 0; trial < 20; ++trial) {
    const Transform<double> X = random_transform();
    EXPECT_LT((X.inverse().motion_matrix() * X.motion_matrix() - Mat6d::Identity()).norm(), 1e-13);
    EXPECT_LT(((X.inverse() * X).motion_matrix() - Mat6d::Identity()).norm(), 1e-13);
    const Vec6d v = random_vector6();
    EXPECT_LT((X.inverse_apply_motion(X.apply_motion(v)) - v).norm(), 1e-13);
    EXPECT_LT((X.inverse_apply_force(v) - X.motion_matrix().transpose() * v).norm(), 1e-13);
  }
}

TEST_F(SpatialTest, MatchesExplicitPluckerMatrix) {
  // X = [E 0; −E r̂ E] written out from its definition, independent of the member functions.
  const Transform<double> X = random_transform();
  Eigen::Matrix3d rx;
  rx << 0, -X.r.z(), X.r.y(), X.r.z(), 0, -X.r.x(), -X.r.y(), X.r.x(), 0;
  Mat6d expected = Mat6d::Zero();
  expected.topLeftCorner<3, 3>() = X.E;
  expected.bottomRightCorner<3, 3>() = X.E;
  expected.bottomLeftCorner<3, 3>() = -X.E * rx;
  EXPECT_LT((X.motion_matrix() - expected).norm(), 1e-14);
  EXPECT_LT((X.force_matrix() - expected.inverse().transpose()).norm(), 1e-12);
  const Vec6d v = random_vector6();
  EXPECT_LT((X.apply_motion(v) - expected * v).norm(), 1e-14);
  EXPECT_LT((X.apply_force(v) - expected.inverse().transpose() * v).norm(), 1e-12);
}

TEST_F(SpatialTest, CompositionIsMatrixProduct) {
  const Transform<double> A = random_transform(), B = random_transform();
  EXPECT_LT(((A * B).motion_matrix() - A.motion_matrix() * B.motion_matrix()).norm(), 1e-13);
}

TEST_F(SpatialTest, ForceCrossIsMinusMotionCrossTransposed) {
  const Vec6d v = random_vector6(), m = random_vector6();
  EXPECT_LT((gait::spatial::crf<double>(v) + gait::spatial::crm<double>(v).transpose()).norm(), 1e-15);
  EXPECT_LT((gait::spatial::crm<double>(v) * m - gait::spatial::cross_motion<double>(v, m)).norm(), 1e-15);
  EXPECT_LT((gait::spatial::crf<double>(v) * m - gait::spatial::cross_force<double>(v, m)).norm(), 1e-15);
  EXPECT_LT((gait::spatial::crm<double>(v) * v).norm(), 1e-15);  // v × v = 0
}

TEST_F(SpatialTest, CrossProductTransformsCovariantly) {
  // X (v × m) = (X v) × (X m): the motion cross product is frame independent.
  const Transform<double> X = random_transform();
  const Vec6d v = random_vector6(), m = random_vector6(), f = random_vector6();
  EXPECT_LT((X.apply_motion(gait::spatial::cross_motion<double>(v, m)) -
             gait::spatial::cross_motion<double>(X.apply_motion(v), X.apply_motion(m)))
                .norm(),
            1e-13);
  EXPECT_LT((X.apply_force(gait::spatial::cross_force<double>(v, f)) -
             gait::spatial::cross_force<double>(X.apply_motion(v), X.apply_force(f)))
                .norm(),
            1e-13);
}

TEST_F(SpatialTest, ForceMotionDuality) {
  for (int trial = 0; trial < 20; ++trial) {
    const Transform<double> X = random_transform();
    const Vec6d v = random_vector6(), f = random_vector6();
    EXPECT_NEAR(X.apply_force(f).dot(X.apply_motion(v)), f.dot(v), 1e-13);
  }
}

TEST_F(SpatialTest, InertiaMatchesParallelAxisTheorem) {
  const Inertia inertia = random_inertia();
  const Mat6d I = inertia.matrix();
  const Eigen::Vector3d& c = inertia.com;
  const double m = inertia.mass;
  // Steiner: I_origin = Ī + m (|c|² 1 − c cᵀ); first moment m c appears as m ĉ.
  const Eigen::Matrix3d steiner = inertia.inertia_about_com + m * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose());
  EXPECT_LT((I.topLeftCorner<3, 3>() - steiner).norm(), 1e-14);
  EXPECT_LT((I.bottomRightCorner<3, 3>() - m * Eigen::Matrix3d::Identity()).norm(), 1e-14);
  // The linear momentum of a pure rotation ω about the origin is m ω × c.
  const Eigen::Vector3d w = random_vector3();
  Vec6d twist = Vec6d::Zero();
  twist.head<3>() = w;
  EXPECT_LT(((I * twist).tail<3>() - m * w.cross(c)).norm(), 1e-14);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat6d>(I).eigenvalues().minCoeff(), 0.0);
}

TEST_F(SpatialTest, InertiaTransformIsCongruence) {
  const Transform<double> X = random_transform();
  const Mat6d I = random_inertia().matrix();
  const Mat6d expected = X.motion_matrix().transpose() * I * X.motion_matrix();
  EXPECT_LT((X.inverse_apply_inertia(I) - expected).norm(), 1e-12);
  EXPECT_LT((X.apply_inertia(I) - X.force_matrix() * I * X.inverse().motion_matrix()).norm(), 1e-12);
  // Kinetic energy is frame independent: ½ (X v)ᵀ (X* I X⁻¹) (X v) = ½ vᵀ I v.
  const Vec6d v = random_vector6();
  EXPECT_NEAR(X.apply_motion(v).dot(X.apply_inertia(I) * X.apply_motion(v)), v.dot(I * v), 1e-12);
}

TEST_F(SpatialTest, StructuredInertiaTransformMatchesGeneral) {
  using gait::spatial::RotationStructure;
  const Mat6d I = random_inertia().matrix();
  const Eigen::Vector3d r = random_vector3();
  for (const double angle : {0.7, -2.1}) {
    const std::pair<Transform<double>, RotationStructure> cases[] = {
        {gait::spatial::rotation_x(angle), RotationStructure::about_x},
        {gait::spatial::rotation_y(angle), RotationStructure::about_y},
        {gait::spatial::rotation_z(angle), RotationStructure::about_z},
        {Transform<double>::identity(), RotationStructure::identity}};
    for (const auto& [rotation, structure] : cases) {
      const Transform<double> X = rotation * gait::spatial::translation(r);  // X_J X_T
      EXPECT_LT((X.inverse_apply_inertia(I, structure) - X.motion_matrix().transpose() * I * X.motion_matrix()).norm(),
                1e-12);
    }
  }
}

TEST_F(SpatialTest, InertiaAboutOriginEqualsCentroidalInertiaMoved) {
  // The inertia at the body origin is the centroidal one brought back from a frame at the COM.
  Inertia inertia = random_inertia();
  Inertia centroidal = inertia;
  centroidal.com.setZero();
  const Transform<double> origin_to_com = gait::spatial::translation(inertia.com);
  EXPECT_LT((origin_to_com.inverse_apply_inertia(centroidal.matrix()) - inertia.matrix()).norm(), 1e-13);
}

TEST_F(SpatialTest, ElementaryRotationsMatchAngleAxis) {
  const double angle = 0.73;
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // E is the coordinate transform into the rotated frame: Rᵀ.
  EXPECT_LT((gait::spatial::rotation_x(angle).E - Rx.transpose()).norm(), 1e-15);
  EXPECT_LT((gait::spatial::rotation_y(angle).E - Ry.transpose()).norm(), 1e-15);
  EXPECT_LT((gait::spatial::rotation_z(angle).E - Rz.transpose()).norm(), 1e-15);
  EXPECT_LT((gait::spatial::rotation<double>(Rz).E - Rz.transpose()).norm(), 1e-15);
  const Eigen::Vector3d r(0.1, -0.2, 0.3);
  const Transform<double> T = gait::spatial::translation(r);
  Vec6d v = Vec6d::Zero();
  v.head<3>() = Eigen::Vector3d(0, 0, 1);  // unit rotation about z through the parent origin
  // At the new origin r the linear velocity of the body point is ω × r.
  EXPECT_LT((T.apply_motion(v).tail<3>() - Eigen::Vector3d(0, 0, 1).cross(r)).norm(), 1e-15);
}

}  // namespace
