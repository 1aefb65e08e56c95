#pragma once
/// A forward-mode automatic-differentiation scalar with N derivative directions fixed at compile
/// time, for small N: gait::hzd::ADPairScalar is Dual<2>.
///
/// Measured on MABEL's constrained dynamics (values alone 6.1 µs): one evaluation with Dual<1>
/// costs 11 µs, Dual<2> 13 µs, Dual<3> 44 µs, Dual<18> 276 µs, against 116 µs (1 direction) and
/// 185 µs (18) for Eigen's AutoDiffScalar on a stack vector. Up to two directions the scalar stays
/// in registers; Eigen's scalar pays for its expression templates and runtime sizes before its
/// first direction. So derivatives in D directions are cheapest as ⌈D/2⌉ passes of Dual<2>
/// (hzd::differentiated_dynamics).
///
/// The interface is the part of AutoDiffScalar's that the dynamics templates use (value(),
/// derivatives(), construction from a double), so they take Dual as their scalar S.
#include <Eigen/Core>

#include <cmath>

namespace gait::numerics {

template <int N>
class Dual {
 public:
  using DerType = Eigen::Matrix<double, N, 1, Eigen::DontAlign>;

  Dual() : value_(0.0), derivatives_(DerType::Zero()) {}
  Dual(double value) : value_(value), derivatives_(DerType::Zero()) {}  // NOLINT: a constant, as for AutoDiffScalar
  Dual(double value, const DerType& derivatives) : value_(value), derivatives_(derivatives) {}

  double& value() { return value_; }
  double value() const { return value_; }
  DerType& derivatives() { return derivatives_; }
  const DerType& derivatives() const { return derivatives_; }

  Dual operator-() const { return Dual(-value_, -derivatives_); }
  Dual& operator+=(const Dual& b) {
    value_ += b.value_;
    derivatives_ += b.derivatives_;
    return *this;
  }
  Dual& operator-=(const Dual& b) {
    value_ -= b.value_;
    derivatives_ -= b.derivatives_;
    return *this;
  }
  Dual& operator*=(const Dual& b) {
    derivatives_ = derivatives_ * b.value_ + b.derivatives_ * value_;
    value_ *= b.value_;
    return *this;
  }
  Dual& operator/=(const Dual& b) {
    const double inverse = 1.0 / b.value_;
    value_ *= inverse;
    derivatives_ = (derivatives_ - b.derivatives_ * value_) * inverse;
    return *this;
  }
  Dual& operator*=(double b) {
    value_ *= b;
    derivatives_ *= b;
    return *this;
  }

  friend Dual operator+(Dual a, const Dual& b) { return a += b; }
  friend Dual operator-(Dual a, const Dual& b) { return a -= b; }
  friend Dual operator*(Dual a, const Dual& b) { return a *= b; }
  friend Dual operator/(Dual a, const Dual& b) { return a /= b; }
  friend Dual operator+(Dual a, double b) {
    a.value_ += b;
    return a;
  }
  friend Dual operator+(double b, Dual a) { return a + b; }
  friend Dual operator-(Dual a, double b) {
    a.value_ -= b;
    return a;
  }
  friend Dual operator-(double b, const Dual& a) { return Dual(b - a.value_, -a.derivatives_); }
  friend Dual operator*(Dual a, double b) { return a *= b; }
  friend Dual operator*(double b, Dual a) { return a *= b; }
  friend Dual operator/(Dual a, double b) { return a *= 1.0 / b; }
  friend Dual operator/(double a, const Dual& b) {
    const double value = a / b.value_;
    return Dual(value, b.derivatives_ * (-value / b.value_));
  }

  // Comparisons are on values, as for AutoDiffScalar.
  friend bool operator<(const Dual& a, const Dual& b) { return a.value_ < b.value_; }
  friend bool operator<=(const Dual& a, const Dual& b) { return a.value_ <= b.value_; }
  friend bool operator>(const Dual& a, const Dual& b) { return a.value_ > b.value_; }
  friend bool operator>=(const Dual& a, const Dual& b) { return a.value_ >= b.value_; }
  friend bool operator==(const Dual& a, const Dual& b) { return a.value_ == b.value_; }
  friend bool operator!=(const Dual& a, const Dual& b) { return a.value_ != b.value_; }

  // Found by argument-dependent lookup (the dynamics write `using std::sin; sin(x)`).
  friend Dual sin(const Dual& x) { return chain(x, std::sin(x.value_), std::cos(x.value_)); }
  friend Dual cos(const Dual& x) { return chain(x, std::cos(x.value_), -std::sin(x.value_)); }
  friend Dual sqrt(const Dual& x) {
    const double root = std::sqrt(x.value_);
    return chain(x, root, 0.5 / root);
  }
  friend Dual tanh(const Dual& x) {
    const double t = std::tanh(x.value_);
    return chain(x, t, 1.0 - t * t);
  }
  friend Dual acos(const Dual& x) {
    return chain(x, std::acos(x.value_), -1.0 / std::sqrt(1.0 - x.value_ * x.value_));
  }
  friend Dual abs(const Dual& x) { return x.value_ >= 0.0 ? x : -x; }
  friend Dual abs2(const Dual& x) { return x * x; }
  friend Dual max(const Dual& a, const Dual& b) { return a.value_ >= b.value_ ? a : b; }
  friend Dual min(const Dual& a, const Dual& b) { return a.value_ <= b.value_ ? a : b; }
  friend bool isfinite(const Dual& x) { return std::isfinite(x.value_) && x.derivatives_.allFinite(); }
  friend const Dual& conj(const Dual& x) { return x; }
  friend const Dual& real(const Dual& x) { return x; }
  friend Dual imag(const Dual&) { return Dual(0.0); }

 private:
  /// f(x) with f(x.value) = value and f'(x.value) = slope.
  static Dual chain(const Dual& x, double value, double slope) { return Dual(value, x.derivatives_ * slope); }

  double value_;
  DerType derivatives_;
};

}  // namespace gait::numerics

namespace Eigen {

template <int N>
struct NumTraits<gait::numerics::Dual<N>> : NumTraits<double> {
  using Real = gait::numerics::Dual<N>;
  using NonInteger = gait::numerics::Dual<N>;
  using Nested = gait::numerics::Dual<N>;
  using Literal = double;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 1,
    MulCost = 1
  };
  static Real epsilon() { return Real(NumTraits<double>::epsilon()); }
  static Real dummy_precision() { return Real(NumTraits<double>::dummy_precision()); }
  static Real highest() { return Real(NumTraits<double>::highest()); }
  static Real lowest() { return Real(NumTraits<double>::lowest()); }
};

template <int N, typename BinaryOp>
struct ScalarBinaryOpTraits<gait::numerics::Dual<N>, double, BinaryOp> {
  using ReturnType = gait::numerics::Dual<N>;
};
template <int N, typename BinaryOp>
struct ScalarBinaryOpTraits<double, gait::numerics::Dual<N>, BinaryOp> {
  using ReturnType = gait::numerics::Dual<N>;
};

}  // namespace Eigen
