#pragma once
/// Bézier polynomials for virtual constraints (seed 001 §III-C, §III-F, §III-H; SPEC §3, §4).
///
/// A virtual constraint is y = H q − h_d(s), with h_d(s) = Σ_{k=0}^{M} α_k b_{k,M}(s) a Bézier
/// polynomial of degree M in the normalised phase s = (θ − θ⁺)/(θ⁻ − θ⁺), θ = cᵀq + θ₀.
///
/// Storage of coefficients: an Eigen matrix α with one ROW PER OUTPUT and M+1 COLUMNS; α(i, k)
/// is coefficient k of output i (column k = the vector α_k of every output). Wherever a flattened
/// coefficient vector appears it is vec(α) in Eigen's column-major order: index i + p·k for p
/// outputs, i.e. all outputs' α_0 first, then all α_1, ...
///
/// Everything is templated on the scalar so that the optimiser can differentiate through it with
/// Eigen::AutoDiffScalar<Eigen::VectorXd> in s, in θ⁺/θ⁻ and in the coefficients alike. Powers
/// are built by repeated multiplication (never pow) so that the derivative at s = 0 and s = 1
/// is finite for every scalar type.
///
/// Precondition violations (degree < 0, mismatched sizes, θ⁻ = θ⁺, θ̇⁺ = 0) throw
/// std::invalid_argument: they are programming errors, not bad user data.
#include <Eigen/Dense>

#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace gait::control {

template <typename Scalar>
using BezierVector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
template <typename Scalar>
using BezierMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

namespace detail {
/// The double value of a scalar (nested AutoDiffScalar included), for precondition checks only.
template <typename T>
double value_of(const T& x) {
  if constexpr (std::is_arithmetic_v<T>)
    return static_cast<double>(x);
  else
    return value_of(x.value());
}

inline void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument("gait::control: " + message);
}

/// sum += a·b with every AutoDiff intermediate materialised: Eigen's AutoDiffScalar cannot
/// reconcile unevaluated expressions whose derivative vectors differ in size (a constant term
/// has an empty one), so scalar arithmetic here only ever combines plain scalars.
template <typename Scalar, typename Factor>
void add_product(Scalar& sum, const Factor& a, const Scalar& b) {
  const Scalar term = a * b;
  sum = Scalar(sum + term);
}
}  // namespace detail

/// Binomial coefficient C(n, k) in double; exact for n ≤ 50 (all products stay below 2^53).
inline double binomial_coefficient(int n, int k) {
  if (k < 0 || k > n) return 0.0;
  k = std::min(k, n - k);
  double c = 1.0;
  for (int j = 1; j <= k; ++j) c = c * (n - k + j) / j;
  return std::round(c);
}

/// Bernstein basis of degree M at s: b_k(s) = C(M,k) s^k (1 − s)^{M−k}, k = 0..M (size M+1).
/// Sums to 1 for every s (partition of unity). Throws std::invalid_argument if degree < 0.
template <typename Scalar>
BezierVector<Scalar> bernstein_basis(int degree, const Scalar& s) {
  detail::require(degree >= 0, "Bernstein degree must be >= 0, got " + std::to_string(degree));
  const Scalar one_minus_s = Scalar(1.0) - s;
  BezierVector<Scalar> s_power(degree + 1), t_power(degree + 1);
  s_power[0] = Scalar(1.0);
  t_power[0] = Scalar(1.0);
  for (int j = 1; j <= degree; ++j) {
    s_power[j] = Scalar(s_power[j - 1] * s);
    t_power[j] = Scalar(t_power[j - 1] * one_minus_s);
  }
  BezierVector<Scalar> basis(degree + 1);
  for (int k = 0; k <= degree; ++k)
    basis[k] = Scalar(binomial_coefficient(degree, k) * Scalar(s_power[k] * t_power[degree - k]));
  return basis;
}

/// r-th s-derivative of the degree-M Bernstein basis (size M+1):
///   d^r b_{k,M}/ds^r = M!/(M−r)! Σ_{j=0}^{r} (−1)^{r−j} C(r,j) b_{k−j, M−r}(s),
/// with b_{i,N} = 0 outside 0 ≤ i ≤ N; identically zero when r > M. order = 0 is the basis.
/// Throws std::invalid_argument if degree < 0 or order < 0.
template <typename Scalar>
BezierVector<Scalar> bernstein_basis_derivative(int degree, const Scalar& s, int order) {
  detail::require(degree >= 0, "Bernstein degree must be >= 0, got " + std::to_string(degree));
  detail::require(order >= 0, "derivative order must be >= 0, got " + std::to_string(order));
  BezierVector<Scalar> result(degree + 1);
  for (int k = 0; k <= degree; ++k) result[k] = Scalar(0.0);
  if (order > degree) return result;
  if (order == 0) return bernstein_basis(degree, s);
  const int lower = degree - order;
  const BezierVector<Scalar> low = bernstein_basis(lower, s);
  double falling_factorial = 1.0;
  for (int j = 0; j < order; ++j) falling_factorial *= (degree - j);
  for (int k = 0; k <= degree; ++k) {
    Scalar sum(0.0);
    for (int j = 0; j <= order; ++j) {
      const int i = k - j;
      if (i < 0 || i > lower) continue;
      const double weight = ((order - j) % 2 == 0 ? 1.0 : -1.0) * binomial_coefficient(order, j);
      detail::add_product(sum, weight, low[i]);
    }
    result[k] = Scalar(falling_factorial * sum);
  }
  return result;
}

/// A vector-valued Bézier polynomial h(s) = Σ_k α_k b_{k,M}(s) (p outputs, degree M).
/// Endpoint properties: h(0) = α_0, h(1) = α_M, h'(0) = M(α_1 − α_0), h'(1) = M(α_M − α_{M−1}).
template <typename Scalar>
class Bezier {
 public:
  using Vector = BezierVector<Scalar>;
  using Matrix = BezierMatrix<Scalar>;

  /// coefficients: p × (M+1), row i = output i, column k = α_k (see file comment).
  /// Throws std::invalid_argument if it has no column or no row.
  explicit Bezier(Matrix coefficients) : coefficients_(std::move(coefficients)) {
    detail::require(coefficients_.cols() >= 1 && coefficients_.rows() >= 1,
                    "Bezier coefficients must be p x (M+1) with p, M+1 >= 1, got " +
                        std::to_string(coefficients_.rows()) + " x " +
                        std::to_string(coefficients_.cols()));
  }

  int degree() const { return static_cast<int>(coefficients_.cols()) - 1; }
  Eigen::Index outputs() const { return coefficients_.rows(); }
  const Matrix& coefficients() const { return coefficients_; }

  /// d^r h/ds^r at s (size p); order 0 is the value.
  Vector derivative(const Scalar& s, int order) const {
    return combine(bernstein_basis_derivative(degree(), s, order));
  }
  Vector value(const Scalar& s) const { return combine(bernstein_basis(degree(), s)); }
  Vector d_ds(const Scalar& s) const { return derivative(s, 1); }
  Vector d2_ds2(const Scalar& s) const { return derivative(s, 2); }

  /// ∂(d^r h/ds^r)/∂vec(α): p × p(M+1), equal to b^{(r)}(s)ᵀ ⊗ I_p (h is linear in α, so this
  /// does not depend on α). Column i + p·k is the derivative with respect to α(i, k).
  Matrix coefficient_jacobian(const Scalar& s, int order = 0) const {
    const Vector basis = bernstein_basis_derivative(degree(), s, order);
    const Eigen::Index p = outputs();
    Matrix jacobian = Matrix::Zero(p, p * (degree() + 1));
    for (int k = 0; k <= degree(); ++k)
      for (Eigen::Index i = 0; i < p; ++i) jacobian(i, i + p * k) = basis[k];
    return jacobian;
  }

  /// The derivative h'(s) as a Bézier polynomial of degree M−1 with coefficients M(α_{k+1} − α_k).
  /// Throws std::invalid_argument for degree 0 (its derivative has no Bézier form of degree −1).
  Bezier derivative_curve() const {
    detail::require(degree() >= 1, "derivative_curve of a degree-0 Bezier polynomial");
    Matrix d(outputs(), degree());
    for (int k = 0; k < degree(); ++k)
      d.col(k) = (coefficients_.col(k + 1) - coefficients_.col(k)) * Scalar(double(degree()));
    return Bezier(std::move(d));
  }

  /// The same curve written with degree M + times (degree elevation, applied `times` times):
  ///   α'_k = (k/(M+1)) α_{k−1} + (1 − k/(M+1)) α_k,  k = 0..M+1.
  Bezier elevated(int times = 1) const {
    detail::require(times >= 0, "degree elevation count must be >= 0");
    Matrix current = coefficients_;
    for (int t = 0; t < times; ++t) {
      const int m = static_cast<int>(current.cols()) - 1;
      Matrix next(current.rows(), m + 2);
      for (int k = 0; k <= m + 1; ++k) {
        const double w = double(k) / double(m + 1);
        for (Eigen::Index i = 0; i < current.rows(); ++i) {
          Scalar entry(0.0);
          if (k >= 1) detail::add_product(entry, w, current(i, k - 1));
          if (k <= m) detail::add_product(entry, 1.0 - w, current(i, k));
          next(i, k) = entry;
        }
      }
      current = std::move(next);
    }
    return Bezier(std::move(current));
  }

 private:
  Vector combine(const Vector& basis) const {
    Vector out(outputs());
    for (Eigen::Index i = 0; i < outputs(); ++i) {
      Scalar sum(0.0);
      for (int k = 0; k <= degree(); ++k) detail::add_product(sum, coefficients_(i, k), basis[k]);
      out[i] = sum;
    }
    return out;
  }

  Matrix coefficients_;
};

/// Phase variable linear in the configuration, θ(q) = cᵀq + θ₀, normalised over a phase as
/// s(q) = (θ(q) − θ⁺)/(θ⁻ − θ⁺) so that s = 0 at the start (θ⁺) and s = 1 at the end (θ⁻).
/// Example (seed 001 eq. 49): θ = π − q_LA,st − q_Tor has c = −e_LA,st − e_Tor, θ₀ = π.
template <typename Scalar>
struct LinearPhase {
  BezierVector<Scalar> c;           ///< n: ∂θ/∂q
  Scalar offset = Scalar(0.0);      ///< θ₀
  Scalar theta_plus = Scalar(0.0);  ///< θ⁺, phase value at s = 0
  Scalar theta_minus = Scalar(1.0); ///< θ⁻, phase value at s = 1

  Scalar span() const {
    const Scalar d = Scalar(theta_minus - theta_plus);
    detail::require(detail::value_of(d) != 0.0, "phase range is empty (theta_minus == theta_plus)");
    return d;
  }
  Scalar theta(const BezierVector<Scalar>& q) const {
    check_size(q);
    Scalar sum = offset;
    for (Eigen::Index k = 0; k < q.size(); ++k) detail::add_product(sum, c[k], q[k]);
    return sum;
  }
  /// s(q); ṡ = cᵀq̇/(θ⁻ − θ⁺); s̈ = cᵀq̈/(θ⁻ − θ⁺); ∂s/∂q = c/(θ⁻ − θ⁺) (n).
  Scalar s(const BezierVector<Scalar>& q) const {
    const Scalar shifted = theta(q) - theta_plus;
    const Scalar d = span();
    return Scalar(shifted / d);
  }
  Scalar s_dot(const BezierVector<Scalar>& qdot) const {
    check_size(qdot);
    Scalar sum(0.0);
    for (Eigen::Index k = 0; k < qdot.size(); ++k) detail::add_product(sum, c[k], qdot[k]);
    const Scalar d = span();
    return Scalar(sum / d);
  }
  Scalar s_ddot(const BezierVector<Scalar>& qddot) const { return s_dot(qddot); }
  BezierVector<Scalar> ds_dq() const {
    const Scalar d = span();
    const Scalar inv = Scalar(Scalar(1.0) / d);
    return c * inv;
  }

 private:
  void check_size(const BezierVector<Scalar>& v) const {
    detail::require(v.size() == c.size(), "configuration vector has size " +
                                              std::to_string(v.size()) + ", phase expects " +
                                              std::to_string(c.size()));
  }
};

/// h_d(s(q)) and the chain-rule terms the input–output linearisation needs.
/// With J = ∂h_d/∂q = h'(s) ∂s/∂qᵀ, the second time derivative is
///   d²h_d/dt² = h''(s) ṡ² + h'(s) s̈ = J q̈ + velocity_term,  velocity_term = h''(s) ṡ².
template <typename Scalar>
struct PhaseBezierEvaluation {
  Scalar s{0.0};                        ///< s(q)
  Scalar s_dot{0.0};                    ///< ṡ
  BezierVector<Scalar> value;           ///< p: h_d(s)
  BezierVector<Scalar> d_ds;            ///< p: h'(s)
  BezierVector<Scalar> d2_ds2;          ///< p: h''(s)
  BezierMatrix<Scalar> jacobian_q;      ///< p × n: ∂h_d/∂q
  BezierVector<Scalar> rate;            ///< p: dh_d/dt = h'(s) ṡ
  BezierVector<Scalar> velocity_term;   ///< p: h''(s) ṡ² (the q̇-quadratic part of d²h_d/dt²)

  /// d²h_d/dt² for an acceleration q̈ (n).
  BezierVector<Scalar> second_time_derivative(const BezierVector<Scalar>& qddot) const {
    BezierVector<Scalar> out = velocity_term;
    for (Eigen::Index i = 0; i < out.size(); ++i)
      for (Eigen::Index j = 0; j < qddot.size(); ++j) detail::add_product(out[i], jacobian_q(i, j), qddot[j]);
    return out;
  }
};

/// Evaluates h_d(s(q)) with its q- and t-derivatives at (q, q̇). Throws std::invalid_argument on
/// size mismatch or an empty phase range.
template <typename Scalar>
PhaseBezierEvaluation<Scalar> evaluate_on_phase(const Bezier<Scalar>& curve,
                                                const LinearPhase<Scalar>& phase,
                                                const BezierVector<Scalar>& q,
                                                const BezierVector<Scalar>& qdot) {
  PhaseBezierEvaluation<Scalar> e;
  e.s = phase.s(q);
  e.s_dot = phase.s_dot(qdot);
  e.value = curve.value(e.s);
  e.d_ds = curve.d_ds(e.s);
  e.d2_ds2 = curve.d2_ds2(e.s);
  const BezierVector<Scalar> ds_dq = phase.ds_dq();
  e.jacobian_q = e.d_ds * ds_dq.transpose();
  e.rate = e.d_ds * e.s_dot;
  const Scalar s_dot_squared = Scalar(e.s_dot * e.s_dot);
  e.velocity_term = e.d2_ds2 * s_dot_squared;
  return e;
}

/// The first two coefficient columns that make a phase start on its zero-dynamics manifold
/// (SPEC §4, hybrid invariance on the orbit): with y⁺ = H q⁺ and ẏ⁺ = H q̇⁺ after a transition,
///   α_0 = y⁺,   α_1 = α_0 + ẏ⁺ (θ⁻ − θ⁺)/(M θ̇⁺),
/// so that h_d(0) = y⁺ and dh_d/dt(0) = h'(0) θ̇⁺/(θ⁻ − θ⁺) = ẏ⁺.
template <typename Scalar>
struct LeadingCoefficients {
  BezierVector<Scalar> alpha0;  ///< p
  BezierVector<Scalar> alpha1;  ///< p
};

/// α_0, α_1 from the post-transition output value y⁺ (p) and velocity ẏ⁺ (p), the phase range
/// θ⁺, θ⁻, the post-transition phase rate θ̇⁺ and the degree M ≥ 1.
/// Throws std::invalid_argument if M < 1, θ⁻ = θ⁺, θ̇⁺ = 0 or the sizes differ.
template <typename Scalar>
LeadingCoefficients<Scalar> leading_coefficients_from_transition(
    const BezierVector<Scalar>& y_plus, const BezierVector<Scalar>& ydot_plus,
    const Scalar& theta_plus, const Scalar& theta_minus, const Scalar& theta_dot_plus, int degree) {
  detail::require(degree >= 1, "hybrid invariance needs degree >= 1");
  detail::require(y_plus.size() == ydot_plus.size(), "y_plus and ydot_plus differ in size");
  detail::require(detail::value_of(theta_minus) != detail::value_of(theta_plus),
                  "phase range is empty (theta_minus == theta_plus)");
  detail::require(detail::value_of(theta_dot_plus) != 0.0,
                  "phase rate after the transition is zero: theta is not monotone there");
  // Each AutoDiff intermediate is materialised: Eigen cannot reconcile two unevaluated AutoDiff
  // expressions whose derivative vectors differ in size (one of them a constant).
  const Scalar span = theta_minus - theta_plus;
  const Scalar denominator = double(degree) * theta_dot_plus;
  const Scalar factor = span / denominator;
  return {y_plus, y_plus + ydot_plus * factor};
}

/// Inverse of leading_coefficients_from_transition: the output value and velocity at s = 0,
///   y⁺ = α_0,  ẏ⁺ = M (α_1 − α_0) θ̇⁺/(θ⁻ − θ⁺).
template <typename Scalar>
struct OutputState {
  BezierVector<Scalar> value;     ///< p
  BezierVector<Scalar> velocity;  ///< p
};

template <typename Scalar>
OutputState<Scalar> transition_state_from_leading_coefficients(
    const BezierVector<Scalar>& alpha0, const BezierVector<Scalar>& alpha1,
    const Scalar& theta_plus, const Scalar& theta_minus, const Scalar& theta_dot_plus, int degree) {
  detail::require(degree >= 1, "hybrid invariance needs degree >= 1");
  detail::require(alpha0.size() == alpha1.size(), "alpha0 and alpha1 differ in size");
  detail::require(detail::value_of(theta_minus) != detail::value_of(theta_plus),
                  "phase range is empty (theta_minus == theta_plus)");
  const Scalar span = theta_minus - theta_plus;
  const Scalar numerator = double(degree) * theta_dot_plus;
  const Scalar factor = numerator / span;
  return {alpha0, (alpha1 - alpha0) * factor};
}

/// Options of a correction polynomial: it acts on [s_start, s_blend) and is zero from s_blend on.
/// degree D ≥ 3; the polynomial and its first D − 2 derivatives vanish at s_blend (D = 3: C¹,
/// D = 4, the default: C², so the commanded acceleration stays continuous).
struct CorrectionOptions {
  double s_start = 0.0;
  double s_blend = 0.5;
  int degree = 4;
};

/// Correction polynomial h_c (seed 001 eq. 75): the output used after a transition is
/// y_c = H q − h_d(s) − h_c(s), where h_c cancels the nominal output error e(s) = H q − h_d(s)
/// in value and s-derivative at s_start, and is identically zero for s ≥ s_blend.
/// Form: with σ = (s − s_start)/(s_blend − s_start), h_c = Σ_{k=0}^{D} c_k b_{k,D}(σ) for σ < 1,
/// c_0 = e_0, c_1 = e_0 + (s_blend − s_start) e'_0 / D, c_2..c_D = 0; h_c = 0 for σ ≥ 1.
/// For s < s_start the polynomial is extended (not clipped).
template <typename Scalar>
class CorrectionPolynomial {
 public:
  using Vector = BezierVector<Scalar>;

  /// error: e_0 (p), the nominal output error at s_start; error_ds: e'_0 = de/ds at s_start (p).
  /// Throws std::invalid_argument if sizes differ, degree < 3 or s_blend <= s_start.
  CorrectionPolynomial(const Vector& error, const Vector& error_ds, CorrectionOptions options = {})
      : options_(options), curve_(make_coefficients(error, error_ds, options)) {}

  /// Same, from the error rate ė_0 = de/dt and the phase rate ṡ⁺ (e'_0 = ė_0 / ṡ⁺).
  /// Throws std::invalid_argument if ṡ⁺ = 0.
  static CorrectionPolynomial from_rate(const Vector& error, const Vector& error_rate,
                                        const Scalar& s_dot_plus, CorrectionOptions options = {}) {
    detail::require(detail::value_of(s_dot_plus) != 0.0, "phase rate s_dot_plus is zero");
    const Scalar inv = Scalar(Scalar(1.0) / s_dot_plus);
    return CorrectionPolynomial(error, Vector(error_rate * inv), options);
  }

  const CorrectionOptions& options() const { return options_; }
  /// Coefficients c_k in σ (p × (D+1)).
  const BezierMatrix<Scalar>& coefficients() const { return curve_.coefficients(); }
  /// Number of derivatives (beyond the value) that vanish at s_blend: D − 2.
  int smoothness_order() const { return options_.degree - 2; }

  /// d^r h_c/ds^r at s (p); order 0 is the value.
  Vector derivative(const Scalar& s, int order) const {
    const double width = options_.s_blend - options_.s_start;
    const Scalar sigma = Scalar((s - options_.s_start) / width);
    if (detail::value_of(sigma) >= 1.0) return Vector::Zero(curve_.outputs());
    return curve_.derivative(sigma, order) * Scalar(std::pow(width, -order));
  }
  Vector value(const Scalar& s) const { return derivative(s, 0); }
  Vector d_ds(const Scalar& s) const { return derivative(s, 1); }
  Vector d2_ds2(const Scalar& s) const { return derivative(s, 2); }

 private:
  static Bezier<Scalar> make_coefficients(const Vector& error, const Vector& error_ds,
                                          const CorrectionOptions& o) {
    detail::require(error.size() == error_ds.size(), "error and error_ds differ in size");
    detail::require(o.degree >= 3, "correction polynomial degree must be >= 3 (C1 at s_blend)");
    detail::require(o.s_blend > o.s_start, "s_blend must exceed s_start");
    BezierMatrix<Scalar> c = BezierMatrix<Scalar>::Zero(error.size(), o.degree + 1);
    c.col(0) = error;
    c.col(1) = error + error_ds * Scalar((o.s_blend - o.s_start) / o.degree);
    return Bezier<Scalar>(std::move(c));
  }

  CorrectionOptions options_;
  Bezier<Scalar> curve_;
};

extern template class Bezier<double>;
extern template class CorrectionPolynomial<double>;

}  // namespace gait::control
