#pragma once
/// Operational-space dynamics of one task body of a floating-base tree (seed 000, Wensing,
/// Palmer, Orin 2015): the operational-space inertia Λ_t, the dynamically consistent Jacobian
/// pseudoinverse (transposed) J̄ᵀ and the bias b_t in the task-space equation of motion
///
///   Λ_t ẍ_t + b_t = J̄ᵀ Γ                                                 (seed eq. 9, 19)
///
/// where Γ (nv) is the generalised force (actuation Sᵀτ plus, for the task body, the applied
/// spatial force), ẍ_t = [ω̇; p̈] is the task body's "conventional" acceleration in its own
/// frame: angular acceleration and classical acceleration of its origin, both in task-body
/// coordinates (ẍ_t = J_t v̇ + J̇_t v with J_t the body Jacobian, J̇_t v = a_t|v̇=0 + [0; ω × v]).
///
/// Two ways to compute the same quantities:
/// - operational_space(): the O(n d) recursions of seed Table 1 (free tree) and Table 2
///   (contact points held by the big-ground-inertia approximation, a ground mass m_g at each
///   contact), with the tree renumbered so that the task body is body 1 (§4.3);
/// - operational_space_direct(): the O(n³ + m³) reference formulas, seed eqs. 10–13 without
///   contacts and eqs. 20–26 with contacts (contact points exactly stationary).
/// Without contacts the two agree to rounding; with contacts the recursion converges to the
/// direct values like 1/m_g until rounding (∝ m_g ε) takes over; seed eq. 58 balances the two.
///
/// Scope: the model must be a floating-base tree (body 1 a free flyer on the world, every other
/// body below it); the joints on the path from the task body to body 1 must be revolute or
/// prismatic (they are reversed by the renumbering). No external forces other than the contacts.
#include <Eigen/Dense>

#include <optional>
#include <vector>

#include "gait/dynamics/data.hpp"
#include "gait/dynamics/model.hpp"

namespace gait::dynamics {

/// Λ_t (6 × 6, symmetric), J̄ᵀ (6 × nv, columns in the model's v order) and b_t (6).
struct OperationalSpaceQuantities {
  Eigen::Matrix<double, 6, 6> inertia = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian_pseudoinverse_transpose;
  Eigen::Matrix<double, 6, 1> bias = Eigen::Matrix<double, 6, 1>::Zero();
};

/// The immutable part of the recursion: the model renumbered so that the task body is body 1
/// (a free flyer on the world), with the maps between the two numberings, and the contacts.
class OperationalSpaceModel {
 public:
  /// task_body: a body of `model` (1 ≤ task_body < num_bodies()); contact_points: point ids of
  /// `model` held stationary on the ground (Table 2), empty for Table 1. Throws
  /// std::invalid_argument if the model is not a floating-base tree, if a joint on the path
  /// from the task body to the base is planar or a free flyer, or for a bad id.
  OperationalSpaceModel(const Model& model, int task_body, std::vector<int> contact_points = {});

  const Model& model() const { return *model_; }
  /// The renumbered tree: body 1 is the task body; names of bodies and points are kept; bodies
  /// on the path to the old base have their frames moved to their old joint frames.
  const Model& renumbered() const { return renumbered_; }
  int task_body() const { return task_body_; }
  bool is_renumbered() const { return task_body_ != 1; }
  const std::vector<int>& contact_points() const { return contact_points_; }
  /// Seed eq. 58: m_ground = m_min / √ε, m_min the smallest body mass on the paths from the
  /// contact bodies to the task body (all bodies but the task body when there are no contacts).
  double recommended_ground_mass() const { return recommended_ground_mass_; }

  /// Per body of the renumbered tree: the v-columns of its strict descendants (c*(i)).
  const std::vector<std::vector<int>>& descendant_columns() const { return descendant_columns_; }
  /// For each v-coordinate of `model` (except those of the old base), its coordinate in the
  /// renumbered tree and the sign (−1 for reversed joints).
  const std::vector<int>& renumbered_coordinate() const { return renumbered_coordinate_; }
  const std::vector<double>& coordinate_sign() const { return coordinate_sign_; }
  /// Index of the old base (body 1 of `model`) in the renumbered tree, and the transform from
  /// its old frame to its new frame.
  int old_base_in_renumbered() const { return old_base_in_renumbered_; }
  const spatial::Transform<double>& old_base_frame_change() const { return old_base_frame_change_; }
  /// Maps a state of `model` to the renumbered tree; needs `model`'s forward kinematics with v
  /// in `data` (the task body's world pose and twist become the new free-flyer coordinates).
  void map_state(const Data<double>& data, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                 Eigen::VectorXd& q_renumbered, Eigen::VectorXd& v_renumbered) const;

 private:
  const Model* model_;
  Model renumbered_;
  int task_body_;
  std::vector<int> contact_points_;
  double recommended_ground_mass_ = 0.0;
  std::vector<std::vector<int>> descendant_columns_;
  std::vector<int> renumbered_coordinate_;
  std::vector<double> coordinate_sign_;
  std::vector<int> host_q_index_;  ///< per old body: q index of the renumbered body carrying its joint
  int old_base_in_renumbered_ = 1;
  spatial::Transform<double> old_base_frame_change_;
};

/// Workspace of operational_space(), sized once (the recursion allocates nothing).
struct OperationalSpaceData {
  explicit OperationalSpaceData(const OperationalSpaceModel& model);

  Data<double> original;    ///< forward kinematics of the original model (renumbered case)
  Data<double> renumbered;  ///< kinematics of the renumbered tree
  Eigen::VectorXd q_renumbered, v_renumbered;
  std::vector<Eigen::Matrix<double, 6, 6>> articulated_inertia;  ///< I^A_i (Ĩ^A_i with contacts)
  std::vector<Eigen::Matrix<double, 6, 1>> articulated_bias;     ///< β^A_i
  std::vector<Eigen::Matrix<double, 6, Eigen::Dynamic>> coupling;  ///< B_ik, columns k ∈ c*(i)
  Eigen::Matrix<double, 6, Eigen::Dynamic> renumbered_pseudoinverse;  ///< J̄ᵀ in renumbered coordinates
  Eigen::Matrix<double, 6, Eigen::Dynamic> old_base_jacobian;  ///< body Jacobian of the old base
  OperationalSpaceQuantities result;
};

/// The recursive algorithm (seed Table 1; Table 2 when the model has contact points, with the
/// ground mass m_g in kg at every contact, default recommended_ground_mass()). q (nq) and
/// v (nv) are the original model's; with contacts v should keep the contact points still.
/// Writes data.result and returns it. Throws std::invalid_argument on wrong sizes or a
/// non-positive ground mass.
const OperationalSpaceQuantities& operational_space(const OperationalSpaceModel& model, OperationalSpaceData& data,
                                                    const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                                    std::optional<double> ground_mass = std::nullopt);

/// The direct reference: H = crba, nle = rnea(q, v, 0), J_t = body Jacobian of the task body,
/// J_c = stacked point Jacobians of the contacts (world frame), and
///   without contacts: Λ = (J_t H⁻¹ J_tᵀ)⁻¹, J̄ᵀ = Λ J_t H⁻¹, b = J̄ᵀ nle − Λ J̇_t v;
///   with contacts: Λ_c = (J_c H⁻¹ J_cᵀ)⁻¹, N_c = 1 − H⁻¹ J_cᵀ Λ_c J_c,
///     Λ = (J_t N_c H⁻¹ J_tᵀ)⁻¹, J̄ᵀ = Λ J_t N_c H⁻¹,
///     b = J̄ᵀ nle − Λ J̇_t v + Λ J_t H⁻¹ J_cᵀ Λ_c J̇_c v.
/// Works on any tree (no renumbering needed). Allocates. Throws std::invalid_argument on wrong
/// sizes or ids.
OperationalSpaceQuantities operational_space_direct(const Model& model, Data<double>& data, const Eigen::VectorXd& q,
                                                    const Eigen::VectorXd& v, int task_body,
                                                    const std::vector<int>& contact_points = {});

/// J̇_t v of the conventional task acceleration: the task body's spatial acceleration at v̇ = 0
/// plus [0; ω × v] (task-body coordinates). Runs forward_kinematics(q, v, 0) on data.
Eigen::Matrix<double, 6, 1> task_bias_acceleration(const Model& model, Data<double>& data, const Eigen::VectorXd& q,
                                                   const Eigen::VectorXd& v, int task_body);

}  // namespace gait::dynamics
