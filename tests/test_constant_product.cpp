// Products of a constant double matrix with matrices of AD scalars (gait/numerics/constant_product.hpp)
// against the same products with the constant cast to the AD scalar, for both derivative
// storages the library uses, with constants (empty derivatives) mixed into the operand the way
// the robot's dynamics mixes them.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>  // needs Eigen/Core first

#include <random>

#include "gait/numerics/constant_product.hpp"

namespace {

template <class AD>
Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic> operand(int rows, int cols, int directions, std::mt19937& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic> B(rows, cols);
  for (Eigen::Index i = 0; i < B.size(); ++i) {
    if (i % 3 == 1) {
      B(i) = AD(uniform(rng));  // a constant: no derivative vector at all
      continue;
    }
    typename AD::DerType d(directions);
    for (int k = 0; k < directions; ++k) d[k] = uniform(rng);
    B(i) = AD(uniform(rng), d);
  }
  return B;
}

/// A sparse constant like a transmission: one entry in three is zero, and one column is all zero
/// (so that outputs sum several terms, some of them constants times constants).
Eigen::MatrixXd sparse_constant(int rows, int cols, std::mt19937& rng) {
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, cols);
  for (Eigen::Index i = 0; i < A.size(); ++i)
    if (i % 3 != 2) A(i) = uniform(rng);
  A.col(cols - 1).setZero();
  return A;
}

/// Largest difference in value or derivative; a missing derivative counts as zeros.
template <class AD>
double difference(const Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic>& X,
                  const Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic>& Y, int directions) {
  EXPECT_EQ(X.rows(), Y.rows());
  EXPECT_EQ(X.cols(), Y.cols());
  double worst = 0.0;
  for (Eigen::Index i = 0; i < X.size(); ++i) {
    worst = std::max(worst, std::abs(X(i).value() - Y(i).value()));
    for (int k = 0; k < directions; ++k) {
      const double x = X(i).derivatives().size() > 0 ? X(i).derivatives()[k] : 0.0;
      const double y = Y(i).derivatives().size() > 0 ? Y(i).derivatives()[k] : 0.0;
      worst = std::max(worst, std::abs(x - y));
    }
  }
  return worst;
}

template <class AD>
class ConstantProduct : public ::testing::Test {};
using Scalars = ::testing::Types<Eigen::AutoDiffScalar<Eigen::VectorXd>,
                                 Eigen::AutoDiffScalar<Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 32, 1>>>;
TYPED_TEST_SUITE(ConstantProduct, Scalars);

TYPED_TEST(ConstantProduct, AllThreeProductsMatchTheCastProducts) {
  using AD = TypeParam;
  using MatrixAD = Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic>;
  std::mt19937 rng(7);
  const int directions = 11;
  const Eigen::MatrixXd A = sparse_constant(5, 4, rng);
  const MatrixAD B = operand<AD>(4, 3, directions, rng);
  const MatrixAD C = operand<AD>(5, 3, directions, rng);
  const MatrixAD D = operand<AD>(3, 5, directions, rng);
  const MatrixAD Acast = A.cast<AD>();

  MatrixAD out;
  gait::numerics::constant_times(A, B, out);
  EXPECT_LT(difference<AD>(out, Acast * B, directions), 1e-14);
  gait::numerics::constant_transpose_times(A, C, out);
  EXPECT_LT(difference<AD>(out, Acast.transpose() * C, directions), 1e-14);
  gait::numerics::times_constant(D, A, out);
  EXPECT_LT(difference<AD>(out, D * Acast, directions), 1e-14);
}

TYPED_TEST(ConstantProduct, AddingAConstantChangesValuesOnly) {
  using AD = TypeParam;
  using MatrixAD = Eigen::Matrix<AD, Eigen::Dynamic, Eigen::Dynamic>;
  std::mt19937 rng(11);
  const int directions = 6;
  const Eigen::MatrixXd C = sparse_constant(3, 3, rng);
  MatrixAD M = operand<AD>(3, 3, directions, rng);
  const MatrixAD expected = M + C.cast<AD>();
  gait::numerics::add_constant(M, C);
  EXPECT_LT(difference<AD>(M, expected, directions), 1e-15);
}

TEST(ConstantProductDouble, IsThePlainProduct) {
  std::mt19937 rng(3);
  const Eigen::MatrixXd A = sparse_constant(4, 3, rng);
  const Eigen::MatrixXd B = Eigen::MatrixXd::Random(3, 2), C = Eigen::MatrixXd::Random(4, 2),
                        D = Eigen::MatrixXd::Random(2, 4);
  Eigen::MatrixXd out;
  gait::numerics::constant_times(A, B, out);
  EXPECT_LT((out - A * B).cwiseAbs().maxCoeff(), 1e-15);
  gait::numerics::constant_transpose_times(A, C, out);
  EXPECT_LT((out - A.transpose() * C).cwiseAbs().maxCoeff(), 1e-15);
  gait::numerics::times_constant(D, A, out);
  EXPECT_LT((out - D * A).cwiseAbs().maxCoeff(), 1e-15);
}

}  // namespace
