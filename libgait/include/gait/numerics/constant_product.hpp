#pragma once
/// Products of a constant double matrix with a matrix of scalars S (double or a forward-mode
/// automatic-differentiation scalar).
///
/// Casting the constant to S makes every term a product of two S, which for an AD scalar costs a
/// derivative-vector product and the reconciliation of an empty derivative with a full one. Here
/// each term is a double times an S, and the constant's zeros are skipped: a robot's transmission
/// and input matrices are mostly zeros, and these products were most of the cost of
/// differentiating the robot's dynamics.
#include <Eigen/Dense>
#include <type_traits>

namespace gait::numerics {

namespace detail {
/// acc += a b for an AD scalar. Written out because Eigen's AutoDiffScalar only reconciles an
/// empty derivative (a constant) with a full one when both are plain vectors, not expressions.
template <class S>
void add_scaled(S& acc, double a, const S& b) {
  if (b.derivatives().size() == 0) {
    acc.value() += a * b.value();
  } else if (acc.derivatives().size() == 0) {
    acc = S(acc.value() + a * b.value(), a * b.derivatives());
  } else {
    acc.value() += a * b.value();
    acc.derivatives() += a * b.derivatives();
  }
}
}  // namespace detail

/// out = A B.
template <class DerivedA, class DerivedB, class DerivedOut>
void constant_times(const Eigen::MatrixBase<DerivedA>& A, const Eigen::MatrixBase<DerivedB>& B, Eigen::PlainObjectBase<DerivedOut>& out) {
  using S = typename DerivedOut::Scalar;
  static_assert(std::is_same_v<typename DerivedA::Scalar, double>, "the constant factor is a double matrix");
  if constexpr (std::is_same_v<S, double>) {
    out.noalias() = A * B;
  } else {
    out.setZero(A.rows(), B.cols());
    for (Eigen::Index j = 0; j < B.cols(); ++j)
      for (Eigen::Index k = 0; k < A.cols(); ++k) {
        const S& b = B(k, j);
        for (Eigen::Index i = 0; i < A.rows(); ++i)
          if (A(i, k) != 0.0) detail::add_scaled(out(i, j), A(i, k), b);
      }
  }
}

/// out = Aᵀ B.
template <class DerivedA, class DerivedB, class DerivedOut>
void constant_transpose_times(const Eigen::MatrixBase<DerivedA>& A, const Eigen::MatrixBase<DerivedB>& B,
                              Eigen::PlainObjectBase<DerivedOut>& out) {
  constant_times(A.transpose(), B, out);
}

/// out = B A.
template <class DerivedB, class DerivedA, class DerivedOut>
void times_constant(const Eigen::MatrixBase<DerivedB>& B, const Eigen::MatrixBase<DerivedA>& A, Eigen::PlainObjectBase<DerivedOut>& out) {
  using S = typename DerivedOut::Scalar;
  static_assert(std::is_same_v<typename DerivedA::Scalar, double>, "the constant factor is a double matrix");
  if constexpr (std::is_same_v<S, double>) {
    out.noalias() = B * A;
  } else {
    out.setZero(B.rows(), A.cols());
    for (Eigen::Index j = 0; j < A.cols(); ++j)
      for (Eigen::Index k = 0; k < A.rows(); ++k) {
        if (A(k, j) == 0.0) continue;
        for (Eigen::Index i = 0; i < B.rows(); ++i) detail::add_scaled<S>(out(i, j), A(k, j), B(i, k));
      }
  }
}

/// M += C, changing only the values of an AD scalar's entries (a constant has no derivative).
template <class DerivedM, class DerivedC>
void add_constant(Eigen::MatrixBase<DerivedM>& M, const Eigen::MatrixBase<DerivedC>& C) {
  using S = typename DerivedM::Scalar;
  if constexpr (std::is_same_v<S, double>) {
    M += C;
  } else {
    for (Eigen::Index j = 0; j < C.cols(); ++j)
      for (Eigen::Index i = 0; i < C.rows(); ++i)
        if (C(i, j) != 0.0) M(i, j).value() += C(i, j);
  }
}

}  // namespace gait::numerics
