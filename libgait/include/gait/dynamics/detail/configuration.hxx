#pragma once
// Configuration-space templates (integrate, configuration_rate) and the quaternion helpers the
// free-flyer joint uses. Included by model.hpp so that any scalar type can instantiate them.
// Constants are plain doubles, never S(c): an Eigen::AutoDiffScalar built from a constant has
// empty derivatives, which Eigen cannot combine with a derivative expression.
#include <cmath>
#include <stdexcept>
#include <string>

namespace gait::dynamics {
namespace detail {

inline void require_size(const char* function, const char* what, Eigen::Index expected, Eigen::Index actual) {
  if (expected != actual)
    throw std::invalid_argument(std::string(function) + ": " + what + " must have size " +
                                std::to_string(expected) + ", got " + std::to_string(actual));
}

/// Rotation matrix of the quaternion (x, y, z, w) = q[offset..offset+3], divided by |q|² so that
/// a quaternion which drifted off the unit sphere still gives an orthonormal matrix.
template <class S, class Vector>
spatial::Mat3<S> quaternion_to_rotation(const Vector& q, Eigen::Index offset) {
  const S x = q[offset], y = q[offset + 1], z = q[offset + 2], w = q[offset + 3];
  const S s = 2.0 / (x * x + y * y + z * z + w * w);
  spatial::Mat3<S> R;
  R << 1.0 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),  //
      s * (x * y + z * w), 1.0 - s * (x * x + z * z), s * (y * z - x * w),    //
      s * (x * z - y * w), s * (y * z + x * w), 1.0 - s * (x * x + y * y);
  return R;
}

/// Hamilton product p ⊗ q of quaternions stored (x, y, z, w).
template <class S>
Eigen::Matrix<S, 4, 1> quaternion_multiply(const Eigen::Matrix<S, 4, 1>& p, const Eigen::Matrix<S, 4, 1>& q) {
  const spatial::Vec3<S> pv = p.template head<3>(), qv = q.template head<3>();
  Eigen::Matrix<S, 4, 1> out;
  out.template head<3>() = p[3] * qv + q[3] * pv + spatial::cross(pv, qv);
  out[3] = p[3] * q[3] - pv.dot(qv);
  return out;
}

/// Unit quaternion (x, y, z, w) of the rotation vector φ (angle |φ| about φ/|φ|).
template <class S>
Eigen::Matrix<S, 4, 1> quaternion_exp(const spatial::Vec3<S>& phi) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const S theta2 = phi.squaredNorm();
  S sin_half_over_theta, cos_half;
  if (theta2 < 1e-12) {  // Taylor series: exact derivatives at φ = 0 as well
    sin_half_over_theta = 0.5 - theta2 / 48.0;
    cos_half = 1.0 - theta2 / 8.0;
  } else {
    const S theta = sqrt(theta2);
    sin_half_over_theta = sin(theta / 2.0) / theta;
    cos_half = cos(theta / 2.0);
  }
  Eigen::Matrix<S, 4, 1> out;
  out.template head<3>() = sin_half_over_theta * phi;
  out[3] = cos_half;
  return out;
}

/// Left Jacobian of SO(3), V(φ) = I + (1 − cos θ)/θ² φ̂ + (θ − sin θ)/θ³ φ̂²: the translation of
/// exp of the twist (φ, ρ) is V(φ) ρ.
template <class S>
spatial::Mat3<S> so3_left_jacobian(const spatial::Vec3<S>& phi) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const S theta2 = phi.squaredNorm();
  S a, b;
  if (theta2 < 1e-8) {
    a = 0.5 - theta2 / 24.0;
    b = 1.0 / 6.0 - theta2 / 120.0;
  } else {
    const S theta = sqrt(theta2);
    a = (1.0 - cos(theta)) / theta2;
    b = (theta - sin(theta)) / (theta2 * theta);
  }
  const spatial::Mat3<S> hat = spatial::skew<S>(phi);
  return spatial::Mat3<S>::Identity() + a * hat + b * hat * hat;
}

}  // namespace detail

template <class S>
VectorX<S> integrate(const Model& model, const VectorX<S>& q, const VectorX<S>& v, const S& dt) {
  detail::require_size("integrate", "q", model.nq(), q.size());
  detail::require_size("integrate", "v", model.nv(), v.size());
  VectorX<S> out = q;
  for (int i = 1; i < model.num_bodies(); ++i) {
    const Body& body = model.body(i);
    if (body.joint != JointType::free_flyer) {
      for (int k = 0; k < body.nv; ++k) out[body.q_index + k] = q[body.q_index + k] + v[body.v_index + k] * dt;
      continue;
    }
    const spatial::Vec3<S> phi = v.template segment<3>(body.v_index) * dt;
    const spatial::Vec3<S> rho = v.template segment<3>(body.v_index + 3) * dt;
    const spatial::Mat3<S> R = detail::quaternion_to_rotation<S>(q, body.q_index + 3);
    out.template segment<3>(body.q_index) =
        q.template segment<3>(body.q_index) + R * (detail::so3_left_jacobian<S>(phi) * rho);
    Eigen::Matrix<S, 4, 1> quat = q.template segment<4>(body.q_index + 3);
    using std::sqrt;
    quat /= sqrt(quat.squaredNorm());
    Eigen::Matrix<S, 4, 1> moved = detail::quaternion_multiply<S>(quat, detail::quaternion_exp<S>(phi));
    moved /= sqrt(moved.squaredNorm());
    out.template segment<4>(body.q_index + 3) = moved;
  }
  return out;
}

template <class S>
VectorX<S> configuration_rate(const Model& model, const VectorX<S>& q, const VectorX<S>& v) {
  detail::require_size("configuration_rate", "q", model.nq(), q.size());
  detail::require_size("configuration_rate", "v", model.nv(), v.size());
  VectorX<S> rate(model.nq());
  for (int i = 1; i < model.num_bodies(); ++i) {
    const Body& body = model.body(i);
    if (body.joint != JointType::free_flyer) {
      for (int k = 0; k < body.nv; ++k) rate[body.q_index + k] = v[body.v_index + k];
      continue;
    }
    const spatial::Mat3<S> R = detail::quaternion_to_rotation<S>(q, body.q_index + 3);
    rate.template segment<3>(body.q_index) = R * v.template segment<3>(body.v_index + 3);
    Eigen::Matrix<S, 4, 1> omega;
    omega << v[body.v_index], v[body.v_index + 1], v[body.v_index + 2], S(0);
    const Eigen::Matrix<S, 4, 1> quat = q.template segment<4>(body.q_index + 3);
    rate.template segment<4>(body.q_index + 3) = 0.5 * detail::quaternion_multiply<S>(quat, omega);
  }
  return rate;
}

}  // namespace gait::dynamics
