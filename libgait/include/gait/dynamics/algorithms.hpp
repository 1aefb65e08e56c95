#pragma once
/// Rigid-body dynamics of a kinematic tree (Featherstone, Rigid Body Dynamics Algorithms 2008;
/// seed 000 §2): forward kinematics, point and body Jacobians, the recursive Newton–Euler
/// algorithm (inverse dynamics), the composite-rigid-body algorithm (mass matrix), the
/// articulated-body algorithm (forward dynamics) and energies.
///
/// The equation of motion is  M(q) v̇ + C(q, v) v + G(q) = τ,  with v̇ = a the generalised
/// acceleration (nv) and τ the generalised force (nv); for a free flyer τ is the body-frame
/// wrench (moment; force) on the base.
///
/// Every function is a template on the scalar S (double is explicitly instantiated in
/// libgait; Eigen::AutoDiffScalar works through detail/algorithms.hxx, included here). The
/// scalar is deduced from the Data argument, so q, v, a, τ may be any expression convertible to
/// VectorX<S>. Results are stored in Data and returned by const reference (valid until the next
/// call that writes the same member). Wrong vector sizes throw std::invalid_argument stating
/// the expected and the actual size; unknown point or body ids throw std::invalid_argument.
/// With S = double nothing allocates (Jacobian outputs must be pre-sized to avoid a resize).
#include <type_traits>

#include "gait/dynamics/data.hpp"
#include "gait/dynamics/model.hpp"

namespace gait::dynamics {

/// An input vector of scalar S that does not take part in deducing S.
template <class S> using InVector = std::type_identity_t<VectorX<S>>;

/// Placements: data.joint_transform, parent_to_body, world_to_body, motion_subspace (q: nq).
template <class S>
void forward_kinematics(const Model& model, Data<S>& data, const InVector<S>& q);
/// Placements and body velocities data.v, joint_velocity, velocity_product (v: nv).
template <class S>
void forward_kinematics(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v);
/// Placements, velocities and body spatial accelerations data.a (a = v̇: nv), gravity excluded:
/// a_i = ^iX_λ a_λ + S_i a_i + c_i, with a_0 = 0.
template <class S>
void forward_kinematics(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                        const InVector<S>& a);

/// World position of a point (m), after forward_kinematics(q).
template <class S>
spatial::Vec3<S> point_position(const Model& model, const Data<S>& data, int point_id);
/// World-frame linear velocity of a point (m/s), after forward_kinematics(q, v).
template <class S>
spatial::Vec3<S> point_velocity(const Model& model, const Data<S>& data, int point_id);
/// World-frame classical linear acceleration of a point (m/s²), after forward_kinematics(q, v, a).
template <class S>
spatial::Vec3<S> point_acceleration(const Model& model, const Data<S>& data, int point_id);

/// Point Jacobian J (3 × nv): world-frame linear velocity of the point = J v. Runs
/// forward_kinematics(q). J is resized if needed.
template <class S>
void point_jacobian(const Model& model, Data<S>& data, const InVector<S>& q, int point_id,
                    Eigen::Matrix<S, 3, Eigen::Dynamic>& J);
/// J̇ v (3): the world-frame linear acceleration of the point at v̇ = 0, gravity excluded, so
/// that the point acceleration is J v̇ + J̇ v. Runs forward_kinematics(q, v, 0) (overwrites
/// data.a with the velocity-product accelerations).
template <class S>
spatial::Vec3<S> point_jdot_v(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                              int point_id);
/// Body Jacobian J (6 × nv): the spatial velocity of `body` in its own frame = J v (angular;
/// linear at the body origin). Runs forward_kinematics(q). J is resized if needed.
template <class S>
void body_jacobian(const Model& model, Data<S>& data, const InVector<S>& q, int body,
                   Eigen::Matrix<S, 6, Eigen::Dynamic>& J);

/// Inverse dynamics (recursive Newton–Euler): τ = M(q) a + C(q, v) v + G(q) (nv), gravity
/// included. Writes data.tau (and kinematics, a_gravity, f).
template <class S>
const VectorX<S>& rnea(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                       const InVector<S>& a);
/// C(q, v) v + G(q) = rnea(q, v, 0) (nv). Writes data.nle.
template <class S>
const VectorX<S>& nonlinear_effects(const Model& model, Data<S>& data, const InVector<S>& q,
                                    const InVector<S>& v);
/// Joint-space mass matrix M(q) (nv × nv, full symmetric), composite-rigid-body algorithm.
/// Writes data.M (and parent_to_body, world_to_body, composite_inertia).
template <class S>
const MatrixX<S>& crba(const Model& model, Data<S>& data, const InVector<S>& q);
/// Forward dynamics (articulated-body algorithm): v̇ = M(q)⁻¹ (τ − C(q, v) v − G(q)) (nv).
/// Writes data.ddq (and placements, velocities, the articulated quantities, data.a_gravity =
/// the body accelerations minus gravity). It does not update data.world_to_body.
template <class S>
const VectorX<S>& aba(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v,
                      const InVector<S>& tau);

/// Kinetic energy ½ vᵀ M(q) v = ½ Σ v_iᵀ I_i v_i (J). Runs forward_kinematics(q, v).
template <class S>
S kinetic_energy(const Model& model, Data<S>& data, const InVector<S>& q, const InVector<S>& v);
/// Gravitational potential energy −Σ m_i g·c_i (J), c_i the world centre of mass of body i
/// (zero at the world origin). Runs forward_kinematics(q).
template <class S>
S potential_energy(const Model& model, Data<S>& data, const InVector<S>& q);
/// World centre of mass of the whole robot (m). Runs forward_kinematics(q). Throws
/// std::invalid_argument if the total mass is zero.
template <class S>
spatial::Vec3<S> center_of_mass(const Model& model, Data<S>& data, const InVector<S>& q);
/// Sum of the body masses (kg).
double total_mass(const Model& model);

}  // namespace gait::dynamics

#include "gait/dynamics/detail/algorithms.hxx"
