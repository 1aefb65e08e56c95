#pragma once
// Templated implementations of gait/dynamics/algorithms.hpp. Any scalar with Eigen NumTraits
// (double, Eigen::AutoDiffScalar) instantiates them; double is instantiated in libgait.
#include <cmath>
#include <stdexcept>
#include <string>

#include "gait/numerics/constant_product.hpp"

namespace gait::dynamics {
namespace detail {

template <class S>
spatial::Vec6<S> spatial_gravity(const Model& model) {
  spatial::Vec6<S> g = spatial::Vec6<S>::Zero();
  g.template tail<3>() = model.gravity().template cast<S>();
  return g;
}

inline void require_point(const Model& model, const char* function, int point_id) {
  if (point_id < 0 || point_id >= model.num_points())
    throw std::invalid_argument(std::string(function) + ": expected a point id in [0, " +
                                std::to_string(model.num_points() - 1) + "], got " + std::to_string(point_id));
}

inline void require_body(const Model& model, const char* function, int body) {
  if (body < 0 || body >= model.num_bodies())
    throw std::invalid_argument(std::string(function) + ": expected a body id in [0, " +
                                std::to_string(model.num_bodies() - 1) + "], got " + std::to_string(body));
}

/// out += S_i x_i (x_i = x.segment(index, S.cols())): the joint's spatial motion for the rates x.
template <class S>
void add_subspace_motion(const MotionSubspace<S>& subspace, const VectorX<S>& x, int index, spatial::Vec6<S>& out) {
  for (Eigen::Index k = 0; k < subspace.cols(); ++k) out += subspace.col(k) * x[index + k];
}

/// X_J(q_i) and, for the planar joint, its configuration-dependent motion subspace.
template <class S>
void update_joint(const Body& body, const VectorX<S>& q, spatial::Transform<S>& XJ, MotionSubspace<S>& subspace) {
  using std::cos;
  using std::sin;
  switch (body.joint) {
    case JointType::revolute: {
      // E = R(u, θ)ᵀ = c 1 + (1 − c) u uᵀ − s û.
      const S angle = q[body.q_index];
      const S c = cos(angle), s = sin(angle), one_minus_c = 1.0 - c;
      const spatial::Vec3<S> u = body.axis.template cast<S>();
      XJ.E.noalias() = one_minus_c * (u * u.transpose());
      XJ.E.diagonal().array() += c;
      XJ.E(0, 1) += s * u.z();
      XJ.E(1, 0) -= s * u.z();
      XJ.E(0, 2) -= s * u.y();
      XJ.E(2, 0) += s * u.y();
      XJ.E(1, 2) += s * u.x();
      XJ.E(2, 1) -= s * u.x();
      XJ.r.setZero();
      break;
    }
    case JointType::prismatic:
      XJ.E.setIdentity();
      XJ.r = body.axis.template cast<S>() * q[body.q_index];
      break;
    case JointType::planar: {
      const S c = cos(q[body.q_index + 2]), s = sin(q[body.q_index + 2]);
      XJ.E << c, S(0), -s, S(0), S(1), S(0), s, S(0), c;
      XJ.r << q[body.q_index], S(0), q[body.q_index + 1];
      // Translational columns: the joint-frame x and z axes in child coordinates, E e_x, E e_z.
      subspace(3, 0) = c;
      subspace(5, 0) = s;
      subspace(3, 1) = -s;
      subspace(5, 1) = c;
      break;
    }
    case JointType::free_flyer:
      XJ.E = quaternion_to_rotation<S>(q, body.q_index + 3).transpose();
      XJ.r = q.template segment<3>(body.q_index);
      break;
  }
}

/// Placements of every body and, with v, velocities and velocity-product accelerations.
template <class S>
void kinematics_pass(const Model& model, Data<S>& data, const VectorX<S>& q, const VectorX<S>* v,
                     bool world_placements) {
  for (int i = 1; i < model.num_bodies(); ++i) {
    const Body& body = model.body(i);
    const auto iu = static_cast<std::size_t>(i);
    const auto parent = static_cast<std::size_t>(body.parent);
    update_joint(body, q, data.joint_transform[iu], data.motion_subspace[iu]);
    spatial::Transform<S>& X = data.parent_to_body[iu];
    const spatial::Transform<S>& XJ = data.joint_transform[iu];
    X.r = body.placement.r.template cast<S>();
    if (body.placement_rotates) {
      numerics::times_constant(XJ.E, body.placement.E, X.E);
      if (body.joint != JointType::revolute) {
        spatial::Vec3<S> offset;
        numerics::constant_transpose_times(body.placement.E, XJ.r, offset);
        X.r += offset;
      }
    } else {
      X.E = XJ.E;
      if (body.joint != JointType::revolute) X.r += XJ.r;
    }
    if (world_placements)
      data.world_to_body[iu] = body.parent == 0 ? X : X * data.world_to_body[parent];
    if (v == nullptr) continue;
    spatial::Vec6<S>& vJ = data.joint_velocity[iu];
    vJ.setZero();
    add_subspace_motion(data.motion_subspace[iu], *v, body.v_index, vJ);
    spatial::Vec6<S>& vi = data.v[iu];
    if (body.parent == 0)
      vi = vJ;
    else
      vi = X.apply_motion(data.v[parent]) + vJ;
    spatial::Vec6<S>& c = data.velocity_product[iu];
    c = spatial::cross_motion<S>(vi, vJ);
    if (body.joint == JointType::planar) {
      // Ṡ q̇: the translational columns turn with the pitch, d/dt (E ṗ) = −ω_J × (E ṗ).
      const spatial::Vec3<S> wJ = vJ.template head<3>(), linJ = vJ.template tail<3>();
      c.template tail<3>() -= spatial::cross(wJ, linJ);
    }
  }
}

/// out_i = ^iX_λ out_λ + S_i a_i + c_i with out_0 = root; a == nullptr means a = 0.
template <class S>
void acceleration_pass(const Model& model, Data<S>& data, const VectorX<S>* a, const spatial::Vec6<S>& root,
                       std::vector<spatial::Vec6<S>>& out) {
  out[0] = root;
  for (int i = 1; i < model.num_bodies(); ++i) {
    const Body& body = model.body(i);
    const auto iu = static_cast<std::size_t>(i);
    spatial::Vec6<S>& ai = out[iu];
    ai = data.parent_to_body[iu].apply_motion(out[static_cast<std::size_t>(body.parent)]) + data.velocity_product[iu];
    if (a != nullptr) add_subspace_motion(data.motion_subspace[iu], *a, body.v_index, ai);
  }
}

/// The RNEA's sweeps from the kinematics already in data (kinematics_pass done): τ for the
/// accelerations a (nullptr: a = 0). Without `velocities` they read the placements only and give
/// the RNEA at v = 0, so that one kinematics pass serves the gravity and the full nonlinear effects.
template <class S>
void rnea_sweeps(const Model& model, Data<S>& data, const VectorX<S>* a, bool velocities, VectorX<S>& tau) {
  const spatial::Vec6<S> root(-spatial_gravity<S>(model));
  if (velocities) {
    acceleration_pass(model, data, a, root, data.a_gravity);
  } else {
    data.a_gravity[0] = root;
    for (int i = 1; i < model.num_bodies(); ++i) {
      const Body& body = model.body(i);
      const auto iu = static_cast<std::size_t>(i);
      data.a_gravity[iu] = data.parent_to_body[iu].apply_motion(data.a_gravity[static_cast<std::size_t>(body.parent)]);
      if (a != nullptr) add_subspace_motion(data.motion_subspace[iu], *a, body.v_index, data.a_gravity[iu]);
    }
  }
  for (int i = 1; i < model.num_bodies(); ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const Eigen::Matrix<double, 6, 6>& I = model.body(i).spatial_inertia;
    numerics::constant_times(I, data.a_gravity[iu], data.f[iu]);
    if (!velocities) continue;
    spatial::Vec6<S> momentum;
    numerics::constant_times(I, data.v[iu], momentum);
    data.f[iu] += spatial::cross_force<S>(data.v[iu], momentum);
  }
  for (int i = model.num_bodies() - 1; i >= 1; --i) {
    const Body& body = model.body(i);
    const auto iu = static_cast<std::size_t>(i);
    const MotionSubspace<S>& subspace = data.motion_subspace[iu];
    for (Eigen::Index k = 0; k < subspace.cols(); ++k) tau[body.v_index + k] = subspace.col(k).dot(data.f[iu]);
    if (body.parent > 0)
      data.f[static_cast<std::size_t>(body.parent)] += data.parent_to_body[iu].inverse_apply_force(data.f[iu]);
  }
}

template <class S>
void rnea_pass(const Model& model, Data<S>& data, const VectorX<S>& q, const VectorX<S>& v, const VectorX<S>* a,
               VectorX<S>& tau) {
  require_size("rnea", "q", model.nq(), q.size());
  require_size("rnea", "v", model.nv(), v.size());
  if (a != nullptr) require_size("rnea", "a", model.nv(), a->size());
  kinematics_pass(model, data, q, &v, true);
  rnea_sweeps(model, data, a, true, tau);
}

/// M(q) from the placements already in data (kinematics_pass done), the rest of crba().
template <class S>
const MatrixX<S>& crba_from_placements(const Model& model, Data<S>& data);

/// The classical acceleration of a body-fixed point from the body's spatial velocity and
/// acceleration (body coordinates): a_lin + α × p + ω × (v_lin + ω × p), in world coordinates.
template <class S>
spatial::Vec3<S> classical_point_acceleration(const Data<S>& data, int body, const spatial::Vec3<S>& p,
                                              const spatial::Vec6<S>& acceleration) {
  const auto bu = static_cast<std::size_t>(body);
  const spatial::Vec3<S> w = data.v[bu].template head<3>();
  const spatial::Vec3<S> velocity = data.v[bu].template tail<3>() + spatial::cross(w, p);
  const spatial::Vec3<S> local =
      acceleration.template tail<3>() + spatial::cross(acceleration.template head<3>(), p) + spatial::cross(w, velocity);
  return data.world_to_body[bu].E.transpose() * local;
}

}  // namespace detail

template <class S>
void forward_kinematics(const Model& model, Data<S>& data, const InVector<S>& q) {
  detail::require_size("forward_kinematics", "q", model.nq(), q.size());
  detail::kinematics_pass<S>(model, data, q, nullptr, true);
}

template <class S>
void forward_kinematics(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v) {
  detail::require_size("forward_kinematics", "q", model.nq(), q.size());
  detail::require_size("forward_kinematics", "v", model.nv(), v.size());
  detail::kinematics_pass<S>(model, data, q, &v, true);
}

template <class S>
void forward_kinematics(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                        const InVector<S>& a) {
  detail::require_size("forward_kinematics", "q", model.nq(), q.size());
  detail::require_size("forward_kinematics", "v", model.nv(), v.size());
  detail::require_size("forward_kinematics", "a", model.nv(), a.size());
  detail::kinematics_pass<S>(model, data, q, &v, true);
  detail::acceleration_pass<S>(model, data, &a, spatial::Vec6<S>::Zero(), data.a);
}

template <class S>
spatial::Vec3<S> point_position(const Model& model, const Data<S>& data, int point_id) {
  detail::require_point(model, "point_position", point_id);
  const Point& point = model.point(point_id);
  const spatial::Vec3<S> p = point.position.template cast<S>();
  if (point.body == 0) return p;
  const auto& X = data.world_to_body[static_cast<std::size_t>(point.body)];
  return X.r + X.E.transpose() * p;
}

template <class S>
spatial::Vec3<S> point_velocity(const Model& model, const Data<S>& data, int point_id) {
  detail::require_point(model, "point_velocity", point_id);
  const Point& point = model.point(point_id);
  if (point.body == 0) return spatial::Vec3<S>::Zero();
  const auto bu = static_cast<std::size_t>(point.body);
  const spatial::Vec3<S> p = point.position.template cast<S>();
  const spatial::Vec3<S> local = data.v[bu].template tail<3>() + spatial::cross(data.v[bu].template head<3>(), p);
  return data.world_to_body[bu].E.transpose() * local;
}

template <class S>
spatial::Vec3<S> point_acceleration(const Model& model, const Data<S>& data, int point_id) {
  detail::require_point(model, "point_acceleration", point_id);
  const Point& point = model.point(point_id);
  if (point.body == 0) return spatial::Vec3<S>::Zero();
  return detail::classical_point_acceleration<S>(data, point.body, point.position.template cast<S>(),
                                                 data.a[static_cast<std::size_t>(point.body)]);
}

namespace detail {
/// J̇ v of a point from the velocities already in data (forward_kinematics(q, v) done): its
/// acceleration at v̇ = 0.
template <class S>
spatial::Vec3<S> point_jdot_v_from_velocities(const Model& model, Data<S>& data, int point_id) {
  acceleration_pass<S>(model, data, nullptr, spatial::Vec6<S>::Zero(), data.a);
  return point_acceleration<S>(model, data, point_id);
}

/// The point Jacobian from the placements already in data (forward_kinematics done).
template <class S>
void point_jacobian_from_placements(const Model& model, const Data<S>& data, int point_id,
                                    Eigen::Matrix<S, 3, Eigen::Dynamic>& J) {
  J.setZero(3, model.nv());
  const spatial::Vec3<S> p = point_position<S>(model, data, point_id);
  for (int j = model.point(point_id).body; j > 0; j = model.body(j).parent) {
    const auto ju = static_cast<std::size_t>(j);
    const MotionSubspace<S>& subspace = data.motion_subspace[ju];
    for (Eigen::Index k = 0; k < subspace.cols(); ++k) {
      const spatial::Vec6<S> column = data.world_to_body[ju].inverse_apply_motion(subspace.col(k));
      J.col(model.body(j).v_index + k) = column.template tail<3>() + spatial::cross(column.template head<3>(), p);
    }
  }
}

/// The body Jacobian from the placements already in data (forward_kinematics done).
template <class S>
void body_jacobian_from_placements(const Model& model, const Data<S>& data, int body,
                                   Eigen::Matrix<S, 6, Eigen::Dynamic>& J) {
  J.setZero(6, model.nv());
  for (int j = body; j > 0; j = model.body(j).parent) {
    const auto ju = static_cast<std::size_t>(j);
    const spatial::Transform<S> X =
        data.world_to_body[static_cast<std::size_t>(body)] * data.world_to_body[ju].inverse();
    const MotionSubspace<S>& subspace = data.motion_subspace[ju];
    for (Eigen::Index k = 0; k < subspace.cols(); ++k)
      J.col(model.body(j).v_index + k) = X.apply_motion(subspace.col(k));
  }
}
}  // namespace detail

template <class S>
void point_jacobian(const Model& model, Data<S>& data, const InVector<S>& q, int point_id,
                    Eigen::Matrix<S, 3, Eigen::Dynamic>& J) {
  detail::require_point(model, "point_jacobian", point_id);
  forward_kinematics<S>(model, data, q);
  detail::point_jacobian_from_placements<S>(model, data, point_id, J);
}

template <class S>
spatial::Vec3<S> point_jdot_v(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                              int point_id) {
  detail::require_point(model, "point_jdot_v", point_id);
  forward_kinematics<S>(model, data, q, v);
  return detail::point_jdot_v_from_velocities<S>(model, data, point_id);
}

template <class S>
void body_jacobian(const Model& model, Data<S>& data, const InVector<S>& q, int body,
                   Eigen::Matrix<S, 6, Eigen::Dynamic>& J) {
  detail::require_body(model, "body_jacobian", body);
  forward_kinematics<S>(model, data, q);
  detail::body_jacobian_from_placements<S>(model, data, body, J);
}

template <class S>
const VectorX<S>& rnea(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                       const InVector<S>& a) {
  detail::rnea_pass<S>(model, data, q, v, &a, data.tau);
  return data.tau;
}

template <class S>
const VectorX<S>& nonlinear_effects(const Model& model, Data<S>& data, const InVector<S>& q,
                                    const InVector<S>& v) {
  detail::rnea_pass<S>(model, data, q, v, nullptr, data.nle);
  return data.nle;
}

template <class S>
const MatrixX<S>& crba(const Model& model, Data<S>& data, const InVector<S>& q) {
  detail::require_size("crba", "q", model.nq(), q.size());
  // World placements too: callers go on to point Jacobians at the same q (a robot's boom).
  detail::kinematics_pass<S>(model, data, q, nullptr, true);
  return detail::crba_from_placements<S>(model, data);
}

namespace detail {

template <class S>
const MatrixX<S>& crba_from_placements(const Model& model, Data<S>& data) {
  for (int i = 1; i < model.num_bodies(); ++i)
    data.composite_inertia[static_cast<std::size_t>(i)] = model.body(i).spatial_inertia.template cast<S>();
  data.M.setZero(model.nv(), model.nv());
  for (int i = model.num_bodies() - 1; i >= 1; --i) {
    const Body& body = model.body(i);
    const auto iu = static_cast<std::size_t>(i);
    MotionSubspace<S>& F = data.force_columns[iu];
    F.noalias() = data.composite_inertia[iu] * data.motion_subspace[iu];
    {
      // Sᵀ I S is symmetric in exact arithmetic; symmetrise so that M is symmetric to the bit.
      const JointMatrix<S> diagonal = data.motion_subspace[iu].transpose() * F;
      data.M.block(body.v_index, body.v_index, body.nv, body.nv) = 0.5 * (diagonal + diagonal.transpose());
    }
    for (int j = i; model.body(j).parent > 0;) {
      for (Eigen::Index k = 0; k < F.cols(); ++k)
        F.col(k) = data.parent_to_body[static_cast<std::size_t>(j)].inverse_apply_force(spatial::Vec6<S>(F.col(k)));
      j = model.body(j).parent;
      const Body& ancestor = model.body(j);
      auto block = data.M.block(ancestor.v_index, body.v_index, ancestor.nv, body.nv);
      block.noalias() = data.motion_subspace[static_cast<std::size_t>(j)].transpose() * F;
      data.M.block(body.v_index, ancestor.v_index, body.nv, ancestor.nv) = block.transpose();
    }
    if (body.parent > 0)
      data.composite_inertia[static_cast<std::size_t>(body.parent)] +=
          data.parent_to_body[iu].inverse_apply_inertia(data.composite_inertia[iu], body.parent_rotation);
  }
  return data.M;
}

}  // namespace detail

namespace detail {

/// ABA inward step for a joint of NV velocity coordinates: U, D⁻¹, u of body i, and the
/// articulated inertia and bias it hands to its parent. Fixed sizes so that Eigen unrolls.
template <int NV, class S>
void aba_inward(const Model& model, Data<S>& data, const VectorX<S>& tau, int i) {
  const Body& body = model.body(i);
  const auto iu = static_cast<std::size_t>(i);
  const spatial::Mat6<S>& IA = data.articulated_inertia[iu];
  const spatial::Vec6<S>& pA = data.articulated_bias[iu];
  const Eigen::Matrix<S, 6, NV> subspace = data.motion_subspace[iu].template leftCols<NV>();
  Eigen::Matrix<S, 6, NV> U;
  U.noalias() = IA * subspace;
  Eigen::Matrix<S, NV, NV> D;
  D.noalias() = subspace.transpose() * U;
  Eigen::Matrix<S, NV, NV> D_inverse;
  if constexpr (NV == 1)
    D_inverse(0, 0) = 1.0 / D(0, 0);
  else if constexpr (NV <= 4)
    D_inverse = D.inverse();  // closed form
  else
    D_inverse = D.llt().solve(Eigen::Matrix<S, NV, NV>::Identity());
  Eigen::Matrix<S, NV, 1> u = tau.template segment<NV>(body.v_index);
  u.noalias() -= subspace.transpose() * pA;
  data.U[iu] = U;
  data.D_inverse[iu] = D_inverse;
  data.u[iu] = u;
  if (body.parent == 0) return;
  Eigen::Matrix<S, 6, NV> UD;
  UD.noalias() = U * D_inverse;
  spatial::Mat6<S> Ia = IA;
  Ia.noalias() -= UD * U.transpose();
  spatial::Vec6<S> pa = pA;
  pa.noalias() += Ia * data.velocity_product[iu];
  pa.noalias() += UD * u;
  const auto parent = static_cast<std::size_t>(body.parent);
  data.articulated_inertia[parent] += data.parent_to_body[iu].inverse_apply_inertia(Ia, body.parent_rotation);
  data.articulated_bias[parent] += data.parent_to_body[iu].inverse_apply_force(pa);
}

/// ABA outward step: q̈_i = D⁻¹ (u − Uᵀ a'), a_i = a' + S q̈_i with a' = ^iX_λ a_λ + c_i.
template <int NV, class S>
void aba_outward(const Model& model, Data<S>& data, int i) {
  const Body& body = model.body(i);
  const auto iu = static_cast<std::size_t>(i);
  spatial::Vec6<S>& ai = data.a_gravity[iu];
  ai = data.parent_to_body[iu].apply_motion(data.a_gravity[static_cast<std::size_t>(body.parent)]) +
       data.velocity_product[iu];
  Eigen::Matrix<S, NV, 1> rhs = data.u[iu].template head<NV>();
  rhs.noalias() -= data.U[iu].template leftCols<NV>().transpose() * ai;
  Eigen::Matrix<S, NV, 1> qdd;
  qdd.noalias() = data.D_inverse[iu].template topLeftCorner<NV, NV>() * rhs;
  data.ddq.template segment<NV>(body.v_index) = qdd;
  ai.noalias() += data.motion_subspace[iu].template leftCols<NV>() * qdd;
}

}  // namespace detail

template <class S>
const VectorX<S>& aba(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                      const InVector<S>& tau) {
  detail::require_size("aba", "q", model.nq(), q.size());
  detail::require_size("aba", "v", model.nv(), v.size());
  detail::require_size("aba", "tau", model.nv(), tau.size());
  detail::kinematics_pass<S>(model, data, q, &v, false);
  for (int i = 1; i < model.num_bodies(); ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const Eigen::Matrix<double, 6, 6>& I = model.body(i).spatial_inertia;
    data.articulated_inertia[iu] = I.template cast<S>();
    spatial::Vec6<S> momentum;
    numerics::constant_times(I, data.v[iu], momentum);
    data.articulated_bias[iu] = spatial::cross_force<S>(data.v[iu], momentum);
  }
  for (int i = model.num_bodies() - 1; i >= 1; --i) {
    switch (model.body(i).nv) {
      case 1: detail::aba_inward<1>(model, data, tau, i); break;
      case 3: detail::aba_inward<3>(model, data, tau, i); break;
      default: detail::aba_inward<6>(model, data, tau, i); break;
    }
  }
  data.a_gravity[0] = -detail::spatial_gravity<S>(model);
  for (int i = 1; i < model.num_bodies(); ++i) {
    switch (model.body(i).nv) {
      case 1: detail::aba_outward<1>(model, data, i); break;
      case 3: detail::aba_outward<3>(model, data, i); break;
      default: detail::aba_outward<6>(model, data, i); break;
    }
  }
  return data.ddq;
}

template <class S>
S kinetic_energy(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v) {
  forward_kinematics<S>(model, data, q, v);
  S energy = S(0);
  for (int i = 1; i < model.num_bodies(); ++i) {
    const auto& vi = data.v[static_cast<std::size_t>(i)];
    energy += 0.5 * vi.dot(model.body(i).spatial_inertia.template cast<S>() * vi);
  }
  return energy;
}

template <class S>
S potential_energy(const Model& model, Data<S>& data, const InVector<S>& q) {
  forward_kinematics<S>(model, data, q);
  const spatial::Vec3<S> g = model.gravity().template cast<S>();
  S energy = S(0);
  for (int i = 1; i < model.num_bodies(); ++i) {
    const Body& body = model.body(i);
    const auto& X = data.world_to_body[static_cast<std::size_t>(i)];
    const spatial::Vec3<S> com = X.r + X.E.transpose() * body.inertia.com.template cast<S>();
    energy -= body.inertia.mass * g.dot(com);
  }
  return energy;
}

template <class S>
spatial::Vec3<S> center_of_mass(const Model& model, Data<S>& data, const InVector<S>& q) {
  const double mass = total_mass(model);
  if (!(mass > 0.0)) throw std::invalid_argument("center_of_mass: the model has zero total mass");
  forward_kinematics<S>(model, data, q);
  spatial::Vec3<S> weighted = spatial::Vec3<S>::Zero();
  for (int i = 1; i < model.num_bodies(); ++i) {
    const Body& body = model.body(i);
    const auto& X = data.world_to_body[static_cast<std::size_t>(i)];
    weighted += (X.r + X.E.transpose() * body.inertia.com.template cast<S>()) * body.inertia.mass;
  }
  return weighted / mass;
}

// Instantiated once in libgait for double.
extern template struct Data<double>;
extern template void forward_kinematics<double>(const Model&, Data<double>&, const InVector<double>&);
extern template void forward_kinematics<double>(const Model&, Data<double>&, const InVector<double>&,
                                                const InVector<double>&);
extern template void forward_kinematics<double>(const Model&, Data<double>&, const InVector<double>&,
                                                const InVector<double>&, const InVector<double>&);
extern template spatial::Vec3<double> point_position<double>(const Model&, const Data<double>&, int);
extern template spatial::Vec3<double> point_velocity<double>(const Model&, const Data<double>&, int);
extern template spatial::Vec3<double> point_acceleration<double>(const Model&, const Data<double>&, int);
extern template void point_jacobian<double>(const Model&, Data<double>&, const InVector<double>&, int,
                                            Eigen::Matrix<double, 3, Eigen::Dynamic>&);
extern template spatial::Vec3<double> point_jdot_v<double>(const Model&, Data<double>&, const InVector<double>&,
                                                           const InVector<double>&, int);
extern template void body_jacobian<double>(const Model&, Data<double>&, const InVector<double>&, int,
                                           Eigen::Matrix<double, 6, Eigen::Dynamic>&);
extern template const VectorX<double>& rnea<double>(const Model&, Data<double>&, const InVector<double>&,
                                                    const InVector<double>&, const InVector<double>&);
extern template const VectorX<double>& nonlinear_effects<double>(const Model&, Data<double>&,
                                                                 const InVector<double>&, const InVector<double>&);
extern template const MatrixX<double>& crba<double>(const Model&, Data<double>&, const InVector<double>&);
extern template const VectorX<double>& aba<double>(const Model&, Data<double>&, const InVector<double>&,
                                                   const InVector<double>&, const InVector<double>&);
extern template double kinetic_energy<double>(const Model&, Data<double>&, const InVector<double>&,
                                              const InVector<double>&);
extern template double potential_energy<double>(const Model&, Data<double>&, const InVector<double>&);
extern template spatial::Vec3<double> center_of_mass<double>(const Model&, Data<double>&, const InVector<double>&);

}  // namespace gait::dynamics
