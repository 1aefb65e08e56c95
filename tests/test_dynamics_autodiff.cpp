// The templated algorithms with S = Eigen::AutoDiffScalar: forward-mode derivatives of RNEA
// and ABA with respect to (configuration tangent, velocity, acceleration or torque) against
// central finite differences of the double instantiation, on every model.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>  // needs Eigen/Core first

#include <random>

#include "gait/dynamics/algorithms.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "model_factory.hpp"

namespace {

namespace dyn = gait::dynamics;
using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;
using ADVector = Eigen::Matrix<AD, Eigen::Dynamic, 1>;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// x = (δ, v, w) seeded as independent variables; returns the three AD blocks and q = q0 ⊕ δ.
struct Seeded {
  ADVector q, v, w;
};

Seeded seed(const dyn::Model& model, const VectorXd& q0, const VectorXd& x) {
  const int nv = model.nv(), n = 3 * nv;
  ADVector ad_x(n);
  for (int k = 0; k < n; ++k) ad_x[k] = AD(x[k], n, k);
  ADVector ad_q0(model.nq());
  for (int k = 0; k < model.nq(); ++k) ad_q0[k] = AD(q0[k], Eigen::VectorXd::Zero(n));
  Seeded s;
  s.q = dyn::integrate<AD>(model, ad_q0, ADVector(ad_x.head(nv)), AD(1.0, Eigen::VectorXd::Zero(n)));
  s.v = ad_x.segment(nv, nv);
  s.w = ad_x.tail(nv);
  return s;
}

/// Central differences carry rounding noise of about ε |f| / h ≈ 1e-10 |f| on every entry, so
/// entries are compared relative to the largest one, and significant entries (above 1e-3 of
/// the largest) also one by one, with a 100× looser bound.
double derivative_error(const MatrixXd& ad, const MatrixXd& fd) {
  const double overall = (ad - fd).cwiseAbs().maxCoeff() / fd.cwiseAbs().maxCoeff();
  return std::max(overall, gait::numerics::max_relative_error(ad, fd, 1e-3) * 1e-2);
}

MatrixXd jacobian_of(const ADVector& y, int n) {
  MatrixXd J(y.size(), n);
  for (Eigen::Index i = 0; i < y.size(); ++i) {
    if (y[i].derivatives().size() == 0)
      J.row(i).setZero();
    else
      J.row(i) = y[i].derivatives().transpose();
  }
  return J;
}

class AutoDiffEveryModel : public ::testing::Test {
 protected:
  std::vector<gait::test::NamedModel> models = gait::test::all_models();
  std::mt19937 rng{99u};
};

TEST_F(AutoDiffEveryModel, RneaDerivativesMatchCentralDifferences) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    const int nv = model.nv();
    const VectorXd q0 = gait::test::random_configuration(model, rng);
    VectorXd x(3 * nv);
    x << VectorXd::Zero(nv), gait::test::random_tangent(model, rng), gait::test::random_tangent(model, rng);

    dyn::Data<AD> ad_data(model);
    const Seeded s = seed(model, q0, x);
    const ADVector tau = dyn::rnea(model, ad_data, s.q, s.v, s.w);
    const MatrixXd ad_jacobian = jacobian_of(tau, 3 * nv);

    dyn::Data<double> data(model);
    const auto f = [&](const VectorXd& xs, VectorXd& out) {
      out = dyn::rnea(model, data, dyn::integrate(model, q0, VectorXd(xs.head(nv)), 1.0), xs.segment(nv, nv), xs.tail(nv));
    };
    const MatrixXd fd = gait::numerics::central_difference_jacobian(f, x, nv);
    // The value is the double one, bit for bit apart from rounding.
    VectorXd value(nv);
    for (int k = 0; k < nv; ++k) value[k] = tau[k].value();
    VectorXd expected;
    f(x, expected);
    EXPECT_LT((value - expected).norm(), 1e-12 * (1.0 + expected.norm()));
    EXPECT_LT(derivative_error(ad_jacobian, fd), 1e-7);
  }
}

TEST_F(AutoDiffEveryModel, AbaDerivativesMatchCentralDifferences) {
  for (const auto& [name, model] : models) {
    SCOPED_TRACE(name);
    const int nv = model.nv();
    const VectorXd q0 = gait::test::random_configuration(model, rng);
    VectorXd x(3 * nv);
    x << VectorXd::Zero(nv), gait::test::random_tangent(model, rng), gait::test::random_tangent(model, rng, 10.0);

    dyn::Data<AD> ad_data(model);
    const Seeded s = seed(model, q0, x);
    const ADVector ddq = dyn::aba(model, ad_data, s.q, s.v, s.w);
    const MatrixXd ad_jacobian = jacobian_of(ddq, 3 * nv);

    dyn::Data<double> data(model);
    const auto f = [&](const VectorXd& xs, VectorXd& out) {
      out = dyn::aba(model, data, dyn::integrate(model, q0, VectorXd(xs.head(nv)), 1.0), xs.segment(nv, nv), xs.tail(nv));
    };
    const MatrixXd fd = gait::numerics::central_difference_jacobian(f, x, nv);
    EXPECT_LT(derivative_error(ad_jacobian, fd), 1e-7);
    // ∂q̈/∂τ is M⁻¹: an independent check of the torque block.
    const MatrixXd M = dyn::crba(model, data, q0);
    EXPECT_LT((ad_jacobian.rightCols(nv) * M - MatrixXd::Identity(nv, nv)).norm(), 1e-9 * nv);
  }
}

TEST_F(AutoDiffEveryModel, OtherAlgorithmsCompileAndAgreeWithDouble) {
  // Every public template instantiates with AD; values agree with the double instantiation.
  const auto& model = models[3].model;  // quadruped: free flyer and revolute joints
  const VectorXd q = gait::test::random_configuration(model, rng);
  const VectorXd v = gait::test::random_tangent(model, rng);
  const VectorXd a = gait::test::random_tangent(model, rng);
  const ADVector ad_q = q.cast<AD>(), ad_v = v.cast<AD>(), ad_a = a.cast<AD>();
  dyn::Data<AD> ad(model);
  dyn::Data<double> data(model);
  const auto M_ad = dyn::crba(model, ad, ad_q);
  const MatrixXd M = dyn::crba(model, data, q);
  for (int i = 0; i < model.nv(); ++i)
    for (int j = 0; j < model.nv(); ++j) EXPECT_NEAR(M_ad(i, j).value(), M(i, j), 1e-12 * M.norm());
  EXPECT_NEAR(dyn::kinetic_energy(model, ad, ad_q, ad_v).value(), dyn::kinetic_energy(model, data, q, v), 1e-12);
  EXPECT_NEAR(dyn::potential_energy(model, ad, ad_q).value(), dyn::potential_energy(model, data, q), 1e-10);
  EXPECT_NEAR(dyn::center_of_mass(model, ad, ad_q).x().value(), dyn::center_of_mass(model, data, q).x(), 1e-12);
  Eigen::Matrix<AD, 3, Eigen::Dynamic> J_ad;
  Eigen::Matrix<double, 3, Eigen::Dynamic> J;
  dyn::point_jacobian(model, ad, ad_q, 0, J_ad);
  dyn::point_jacobian(model, data, q, 0, J);
  EXPECT_NEAR(J_ad(2, 7).value(), J(2, 7), 1e-12);
  Eigen::Matrix<AD, 6, Eigen::Dynamic> B_ad;
  Eigen::Matrix<double, 6, Eigen::Dynamic> B;
  dyn::body_jacobian(model, ad, ad_q, 3, B_ad);
  dyn::body_jacobian(model, data, q, 3, B);
  EXPECT_NEAR(B_ad(4, 7).value(), B(4, 7), 1e-12);
  EXPECT_NEAR(dyn::point_jdot_v(model, ad, ad_q, ad_v, 1).z().value(), dyn::point_jdot_v(model, data, q, v, 1).z(), 1e-12);
  dyn::forward_kinematics(model, ad, ad_q, ad_v, ad_a);
  dyn::forward_kinematics(model, data, q, v, a);
  EXPECT_NEAR(dyn::point_acceleration(model, ad, 2).y().value(), dyn::point_acceleration(model, data, 2).y(), 1e-12);
  EXPECT_NEAR(dyn::point_velocity(model, ad, 2).y().value(), dyn::point_velocity(model, data, 2).y(), 1e-12);
  EXPECT_NEAR(dyn::nonlinear_effects(model, ad, ad_q, ad_v)[8].value(), dyn::nonlinear_effects(model, data, q, v)[8], 1e-10);
  const ADVector rate = dyn::configuration_rate<AD>(model, ad_q, ad_v);
  EXPECT_NEAR(rate[5].value(), dyn::configuration_rate(model, q, v)[5], 1e-14);
}

}  // namespace
