#pragma once
/// Virtual constraints of one domain with their correction polynomial (seed 001 eqs. 50, 65, 75),
/// templated on the scalar so that the closed loop differentiates through them with
/// Eigen::AutoDiffScalar in q, q̇, the Bézier coefficients, the phase range and the correction
/// memory alike.
///
///   θ = c·q + θ₀,  s = (θ − θ⁺)/(θ⁻ − θ⁺),  ṡ = c·q̇/(θ⁻ − θ⁺)
///   y = H q + y₀ − h_d(s) − h_c(s)                                         (p outputs)
/// h_d is the Bézier polynomial on [0, 1] and its second-order Taylor expansion at the nearer end
/// outside (so a phase that ends late or early does not follow a diverging polynomial; h_d, h_d'
/// and h_d'' stay continuous, h_d''' jumps at s = 0 and s = 1).
///   ẏ = H q̇ − (h_d'(s) + h_c'(s)) ṡ
///   ÿ = J_y q̈ + v,  J_y = H − (h_d' + h_c') cᵀ/(θ⁻ − θ⁺),  v = −(h_d'' + h_c'') ṡ²
/// The correction polynomial lives on σ = (s − s_e)/w (w = correction width, s_e the phase at
/// entry into the domain): h_c = Σ_k c_k b_{k,D}(σ) for σ < 1, 0 for σ ≥ 1, with c₀ = e₀,
/// c₁ = e₀ + w e₀'/D and c_k = 0 otherwise, so that h_c(s_e) = e₀, h_c'(s_e) = e₀' and h_c and
/// its first D − 2 derivatives vanish at σ = 1. e₀ and e₀' = de/ds are the nominal output error
/// H q + y₀ − h_d and its s-derivative right after the transition (correction_memory()).
#include <Eigen/Dense>

#include "gait/control/bezier.hpp"

namespace gait::hzd {

template <class S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

/// The parameter-free structure: H (p × n), y₀ (p), c (n), θ₀, degree M.
struct VirtualConstraintStructure {
  Eigen::MatrixXd output_matrix;   ///< H, p × n
  Eigen::VectorXd output_offset;   ///< y₀, p
  Eigen::VectorXd phase_gradient;  ///< c, n
  double phase_offset = 0.0;       ///< θ₀
  int degree = 1;                  ///< M

  int num_outputs() const { return static_cast<int>(output_matrix.rows()); }
  int num_coordinates() const { return static_cast<int>(output_matrix.cols()); }
};

/// Bézier coefficients α (p × (M + 1)) and the phase range of one domain, in scalar S.
template <class S>
struct VirtualConstraintParameters {
  Matrix<S> alpha;
  S theta_plus{0.0};
  S theta_minus{1.0};
};

/// Correction memory: e₀ (p), e₀' (p), s_e; `active` = false evaluates the nominal constraint.
template <class S>
struct CorrectionMemory {
  bool active = false;
  Vector<S> error;
  Vector<S> error_slope;
  S s_entry{0.0};
  double width = 0.5;  ///< w > 0
  int degree = 4;      ///< D ≥ 3
};

template <class S>
struct VirtualConstraintEvaluation {
  S theta{0.0}, s{0.0}, s_dot{0.0};
  Vector<S> y, y_dot;        ///< p
  Matrix<S> jacobian;        ///< J_y, p × n
  Vector<S> velocity_term;   ///< v, p
  Vector<S> nominal_error;   ///< H q + y₀ − h_d(s) (without the correction), p
};

namespace detail {
template <class S>
S dot(const Eigen::VectorXd& c, const Vector<S>& v) {
  S sum(0.0);
  for (Eigen::Index k = 0; k < c.size(); ++k)
    if (c[k] != 0.0) {
      const S term = c[k] * v[k];
      sum = S(sum + term);
    }
  return sum;
}
}  // namespace detail

/// Evaluates y, ẏ, J_y and v at (q, q̇) (both n). Throws std::invalid_argument for size
/// mismatches or an empty phase range (programming errors).
template <class S>
void evaluate_virtual_constraints(const VirtualConstraintStructure& structure,
                                  const VirtualConstraintParameters<S>& parameters,
                                  const CorrectionMemory<S>& correction, const Vector<S>& q,
                                  const Vector<S>& dq, VirtualConstraintEvaluation<S>& out) {
  const int p = structure.num_outputs();
  const int n = structure.num_coordinates();
  control::detail::require(q.size() == n && dq.size() == n, "virtual constraints: q or dq has the wrong size");
  control::detail::require(parameters.alpha.rows() == p && parameters.alpha.cols() == structure.degree + 1,
                           "virtual constraints: alpha has the wrong shape");
  const S span = S(parameters.theta_minus - parameters.theta_plus);
  control::detail::require(control::detail::value_of(span) != 0.0, "virtual constraints: empty phase range");
  const S inv_span = S(1.0 / span);
  out.theta = S(detail::dot(structure.phase_gradient, q) + structure.phase_offset);
  out.s = S((out.theta - parameters.theta_plus) * inv_span);
  out.s_dot = S(detail::dot(structure.phase_gradient, dq) * inv_span);

  const control::Bezier<S> curve(parameters.alpha);
  Vector<S> h, h1, h2;
  const double s_value = control::detail::value_of(out.s);
  if (s_value >= 0.0 && s_value <= 1.0) {
    h = curve.value(out.s);
    h1 = curve.d_ds(out.s);
    h2 = curve.d2_ds2(out.s);
  } else {
    // Outside [0, 1] the polynomial would swing far away (a late touchdown, an early liftoff):
    // continue with its second-order Taylor expansion at the end instead, which keeps h_d, h_d'
    // and h_d'' (hence the inputs) continuous.
    const double end = s_value > 1.0 ? 1.0 : 0.0;
    const S s_end = S(end + 0.0 * out.s);
    const Vector<S> h_end = curve.value(s_end);
    const Vector<S> h1_end = curve.d_ds(s_end);
    h2 = curve.d2_ds2(s_end);
    const S ds = S(out.s - end);
    const S half_ds2 = S(0.5 * S(ds * ds));
    h.resize(p);
    h1.resize(p);
    for (int i = 0; i < p; ++i) {
      const S a = S(h1_end[i] * ds);
      const S b = S(h2[i] * half_ds2);
      h[i] = S(S(h_end[i] + a) + b);
      const S c = S(h2[i] * ds);
      h1[i] = S(h1_end[i] + c);
    }
  }

  out.nominal_error.resize(p);
  for (int i = 0; i < p; ++i) {
    S hq(structure.output_offset[i]);
    for (int k = 0; k < n; ++k)
      if (structure.output_matrix(i, k) != 0.0) {
        const S term = structure.output_matrix(i, k) * q[k];
        hq = S(hq + term);
      }
    out.nominal_error[i] = S(hq - h[i]);
  }

  if (correction.active) {
    control::detail::require(correction.error.size() == p && correction.error_slope.size() == p,
                             "virtual constraints: correction memory has the wrong size");
    const double w = correction.width;
    const S sigma = S((out.s - correction.s_entry) / w);
    if (control::detail::value_of(sigma) < 1.0) {
      Matrix<S> coefficients = Matrix<S>::Zero(p, correction.degree + 1);
      const double c1_factor = w / correction.degree;
      for (int i = 0; i < p; ++i) {
        coefficients(i, 0) = correction.error[i];
        const S slope_term = S(c1_factor * correction.error_slope[i]);
        coefficients(i, 1) = S(correction.error[i] + slope_term);
      }
      const control::Bezier<S> blend(coefficients);
      const Vector<S> c0 = blend.value(sigma);
      const Vector<S> c1 = blend.d_ds(sigma);
      const Vector<S> c2 = blend.d2_ds2(sigma);
      for (int i = 0; i < p; ++i) {
        h[i] = S(h[i] + c0[i]);
        const S d1 = S(c1[i] / w);
        h1[i] = S(h1[i] + d1);
        const S d2 = S(c2[i] / (w * w));
        h2[i] = S(h2[i] + d2);
      }
    }
  }

  out.y.resize(p);
  out.y_dot.resize(p);
  out.velocity_term.resize(p);
  out.jacobian.resize(p, n);
  const S s_dot_squared = S(out.s_dot * out.s_dot);
  for (int i = 0; i < p; ++i) {
    S hq(structure.output_offset[i]), hdq(0.0);
    for (int k = 0; k < n; ++k)
      if (structure.output_matrix(i, k) != 0.0) {
        const S a = structure.output_matrix(i, k) * q[k];
        hq = S(hq + a);
        const S b = structure.output_matrix(i, k) * dq[k];
        hdq = S(hdq + b);
      }
    out.y[i] = S(hq - h[i]);
    const S rate = S(h1[i] * out.s_dot);
    out.y_dot[i] = S(hdq - rate);
    out.velocity_term[i] = S(-(h2[i] * s_dot_squared));
    const S slope = S(h1[i] * inv_span);
    for (int k = 0; k < n; ++k) {
      const double c = structure.phase_gradient[k];
      if (c == 0.0)
        out.jacobian(i, k) = S(structure.output_matrix(i, k));
      else
        out.jacobian(i, k) = S(structure.output_matrix(i, k) - S(c * slope));
    }
  }
}

/// The correction memory that cancels the nominal output error at the state (q⁺, q̇⁺) right
/// after a transition: e₀ = H q⁺ + y₀ − h_d(s⁺), e₀' = (H q̇⁺ − h_d'(s⁺) ṡ⁺)/ṡ⁺, s_e = s⁺.
/// If |ṡ⁺| < min_phase_rate (the phase does not advance: no correction can be planned over s),
/// e₀' is computed with ṡ⁺ replaced by ±min_phase_rate.
template <class S>
void correction_memory(const VirtualConstraintStructure& structure, const VirtualConstraintParameters<S>& parameters,
                       const Vector<S>& q, const Vector<S>& dq, double min_phase_rate, Vector<S>& error,
                       Vector<S>& error_slope, S& s_entry) {
  CorrectionMemory<S> nominal;
  VirtualConstraintEvaluation<S> e;
  evaluate_virtual_constraints(structure, parameters, nominal, q, dq, e);
  S rate = e.s_dot;
  const double rate_value = control::detail::value_of(rate);
  if (std::abs(rate_value) < min_phase_rate) rate = S(rate_value < 0.0 ? -min_phase_rate : min_phase_rate);
  const S inv_rate = S(1.0 / rate);
  error = e.y;
  error_slope.resize(e.y.size());
  for (Eigen::Index i = 0; i < e.y.size(); ++i) error_slope[i] = S(e.y_dot[i] * inv_rate);
  s_entry = e.s;
}

}  // namespace gait::hzd
