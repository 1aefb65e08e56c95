#pragma once
/// Workspace of the dynamics algorithms: every buffer they write, sized once from a Model so
/// that the double-precision algorithms allocate nothing when called (checked by
/// tests/test_dynamics_allocation.cpp, which counts operator new calls).
///
/// Per-body arrays are indexed by body (entry 0 is the world and stays at its neutral value).
/// All spatial quantities of body i are expressed in body i's frame.
#include <Eigen/Dense>

#include <vector>

#include "gait/dynamics/model.hpp"
#include "gait/spatial/spatial.hpp"

namespace gait::dynamics {

/// Motion subspace of one joint, 6 × nv_i (at most 6 columns: no heap storage).
template <class S> using MotionSubspace = Eigen::Matrix<S, 6, Eigen::Dynamic, Eigen::ColMajor, 6, 6>;
/// Small square matrix of one joint, nv_i × nv_i, at most 6 × 6, no heap storage.
template <class S> using JointMatrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, 6, 6>;
/// Small vector of one joint, nv_i, at most 6, no heap storage.
template <class S> using JointVector = Eigen::Matrix<S, Eigen::Dynamic, 1, Eigen::ColMajor, 6, 1>;

template <class S>
struct Data {
  using Vec6 = spatial::Vec6<S>;
  using Mat6 = spatial::Mat6<S>;
  using Transform = spatial::Transform<S>;

  explicit Data(const Model& model);

  int nq = 0, nv = 0;

  // Kinematics (forward_kinematics).
  std::vector<Transform> joint_transform;   ///< X_J(q_i): joint frame → body frame
  std::vector<Transform> parent_to_body;    ///< ^iX_λ(i) = X_J X_T
  std::vector<Transform> world_to_body;     ///< ^iX_0
  std::vector<MotionSubspace<S>> motion_subspace;  ///< S_i (6 × nv_i), body coordinates
  std::vector<Vec6> v;                      ///< body spatial velocity
  std::vector<Vec6> joint_velocity;         ///< v_J = S_i q̇_i
  std::vector<Vec6> velocity_product;       ///< c_i = Ṡ_i q̇_i + v_i × v_J
  std::vector<Vec6> a;                      ///< body spatial acceleration (gravity excluded)

  // Inverse dynamics (rnea, nonlinear_effects).
  std::vector<Vec6> a_gravity;              ///< a_i − a_g: acceleration with the gravity offset
  std::vector<Vec6> f;                      ///< force transmitted from the parent to body i

  // Composite-rigid-body algorithm.
  std::vector<Mat6> composite_inertia;      ///< I^c_i of the subtree rooted at i
  std::vector<MotionSubspace<S>> force_columns;  ///< F = I^c_i S_i during the back substitution

  // Articulated-body algorithm.
  std::vector<Mat6> articulated_inertia;    ///< I^A_i
  std::vector<Vec6> articulated_bias;       ///< p^A_i
  std::vector<MotionSubspace<S>> U;         ///< U_i = I^A_i S_i
  std::vector<JointMatrix<S>> D_inverse;    ///< (S_iᵀ U_i)⁻¹
  std::vector<JointVector<S>> u;            ///< τ_i − S_iᵀ p^A_i

  VectorX<S> tau;   ///< rnea output (nv)
  VectorX<S> nle;   ///< nonlinear_effects output (nv)
  VectorX<S> ddq;   ///< aba output (nv)
  MatrixX<S> M;     ///< crba output (nv × nv)
};

}  // namespace gait::dynamics

#include "gait/dynamics/detail/data.hxx"
