#pragma once
// Implementation of Data<S>'s constructor (included by data.hpp).

namespace gait::dynamics {

namespace detail {
/// The motion subspace of a joint at its neutral configuration. Constant for every joint type
/// except planar, whose translational columns turn with the pitch.
template <class S>
MotionSubspace<S> neutral_motion_subspace(const Body& body) {
  MotionSubspace<S> s = MotionSubspace<S>::Zero(6, body.nv);
  switch (body.joint) {
    case JointType::revolute:
      s.template block<3, 1>(0, 0) = body.axis.template cast<S>();
      break;
    case JointType::prismatic:
      s.template block<3, 1>(3, 0) = body.axis.template cast<S>();
      break;
    case JointType::planar:
      s(3, 0) = S(1);  // ẋ
      s(5, 1) = S(1);  // ż
      s(1, 2) = S(1);  // pitch rate about y
      break;
    case JointType::free_flyer:
      s.setIdentity(6, 6);
      break;
  }
  return s;
}
}  // namespace detail

template <class S>
Data<S>::Data(const Model& model) : nq(model.nq()), nv(model.nv()) {
  const auto n = static_cast<std::size_t>(model.num_bodies());
  joint_transform.assign(n, Transform::identity());
  parent_to_body.assign(n, Transform::identity());
  world_to_body.assign(n, Transform::identity());
  v.assign(n, Vec6::Zero());
  joint_velocity.assign(n, Vec6::Zero());
  velocity_product.assign(n, Vec6::Zero());
  a.assign(n, Vec6::Zero());
  a_gravity.assign(n, Vec6::Zero());
  f.assign(n, Vec6::Zero());
  composite_inertia.assign(n, Mat6::Zero());
  articulated_inertia.assign(n, Mat6::Zero());
  articulated_bias.assign(n, Vec6::Zero());
  motion_subspace.resize(n);
  force_columns.resize(n);
  U.resize(n);
  D_inverse.resize(n);
  u.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Body& body = model.body(static_cast<int>(i));
    const int nvi = i == 0 ? 0 : body.nv;
    motion_subspace[i] = i == 0 ? MotionSubspace<S>::Zero(6, 0) : detail::neutral_motion_subspace<S>(body);
    force_columns[i] = MotionSubspace<S>::Zero(6, nvi);
    U[i] = MotionSubspace<S>::Zero(6, nvi);
    D_inverse[i] = JointMatrix<S>::Zero(nvi, nvi);
    u[i] = JointVector<S>::Zero(nvi);
  }
  tau = VectorX<S>::Zero(nv);
  nle = VectorX<S>::Zero(nv);
  ddq = VectorX<S>::Zero(nv);
  M = MatrixX<S>::Zero(nv, nv);
}

}  // namespace gait::dynamics
