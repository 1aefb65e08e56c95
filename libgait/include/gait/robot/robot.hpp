#pragma once
/// A robot in generalised coordinates q (n): the linkage built by the dynamics engine, reached
/// through the affine transmission q_link = T q + c, plus drivetrain rotors, springs, friction
/// and a boom. Equation of motion (the sign convention used everywhere in gait):
///
///     D(q) q̈ + H(q, q̇) = B u + Jᵀ λ,
///     D = Tᵀ M_link(Tq + c) T + Σ_rotors J_r c_r c_rᵀ + m_boom J_bᵀ J_b,
///     H = Tᵀ (C_link v + G_link) + m_boom J_bᵀ J̇_b q̇ − m_weight J_bᵀ g − τ_spring − τ_friction
///       = coriolis + gravity − spring − friction,
///
/// with v = T q̇, J_b the Jacobian of the boom point, g the gravity vector and λ constraint
/// forces (see gait/hybrid). Energies: kinetic ½ q̇ᵀ D q̇, gravitational (linkage plus boom
/// weight, zero at the world origin), spring ½ k (s − rest)² while a spring is engaged.
///
/// Robot is immutable; RobotData<S> is the workspace the algorithms write. Every algorithm is a
/// template on the scalar (double instantiated in libgait; Eigen::AutoDiffScalar works through
/// detail/robot.hxx, included here).
#include <Eigen/Dense>

#include <string>
#include <vector>

#include "gait/dynamics/algorithms.hpp"
#include "gait/dynamics/data.hpp"
#include "gait/dynamics/model.hpp"
#include "gait/robot/description.hpp"

namespace gait::robot {

template <class S> using VectorX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S> using MatrixX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S> using Vector3 = Eigen::Matrix<S, 3, 1>;
template <class S> using Matrix3X = Eigen::Matrix<S, 3, Eigen::Dynamic>;
template <class S> using Matrix2X = Eigen::Matrix<S, 2, Eigen::Dynamic>;

class Robot {
 public:
  /// Builds the linkage from a parsed description. Throws gait::DataError (naming the file) if the
  /// dynamics engine rejects a body or point.
  explicit Robot(RobotDescription description);

  const RobotDescription& description() const { return description_; }
  const std::string& name() const { return description_.name; }
  const dynamics::Model& linkage() const { return linkage_; }

  int num_coordinates() const { return description_.num_coordinates(); }     ///< n
  int num_linkage_coordinates() const { return linkage_.nv(); }               ///< n_link
  int num_actuators() const { return static_cast<int>(description_.actuators.size()); }  ///< m
  int num_points() const { return static_cast<int>(description_.points.size()); }

  /// Generalised coordinate names, in order.
  const std::vector<std::string>& coordinate_names() const { return coordinate_names_; }
  /// Index of a coordinate, point or actuator by name; throws gait::DataError if unknown.
  int coordinate_index(const std::string& name) const;
  int point_index(const std::string& name) const;
  int actuator_index(const std::string& name) const;

  const Eigen::MatrixXd& transmission() const { return description_.transmission; }          ///< T, n_link × n
  const Eigen::VectorXd& transmission_offset() const { return description_.transmission_offset; }  ///< c
  /// B (n × m): column k is actuator k's drive coefficients (virtual work).
  const Eigen::MatrixXd& input_matrix() const { return input_matrix_; }
  /// Σ J_r c_r c_rᵀ (n × n), the constant rotor part of D.
  const Eigen::MatrixXd& rotor_inertia() const { return rotor_inertia_; }
  /// Sum of the linkage body masses (kg); the boom is not included.
  double linkage_mass() const { return linkage_mass_; }
  /// True if every joint keeps the robot in the x–z plane (revolute about ±y, prismatic in x–z,
  /// planar), so that the y rows of point Jacobians vanish.
  bool is_planar() const { return planar_; }

 private:
  RobotDescription description_;
  dynamics::Model linkage_;
  std::vector<std::string> coordinate_names_;
  Eigen::MatrixXd input_matrix_;
  Eigen::MatrixXd rotor_inertia_;
  double linkage_mass_ = 0.0;
  bool planar_ = true;
};

/// Reads, validates and builds a robot file. Throws as parse_robot_file and Robot::Robot.
Robot load_robot(const std::string& path);

/// Workspace of the robot algorithms, sized once for a robot.
template <class S>
struct RobotData {
  explicit RobotData(const Robot& robot);

  dynamics::Data<S> linkage;
  VectorX<S> transmission_offset;  ///< c in the scalar S
  VectorX<S> q_link, dq_link;      ///< T q + c, T q̇ (n_link)
  Matrix3X<S> link_jacobian;       ///< a point Jacobian in linkage coordinates (3 × n_link)

  MatrixX<S> mass_matrix;  ///< D (n × n)
  VectorX<S> bias;         ///< H = coriolis + gravity − spring − friction (n)
  VectorX<S> coriolis;     ///< velocity-product part of H (n)
  VectorX<S> gravity;      ///< ∂V_gravity/∂q (n)
  VectorX<S> spring;       ///< generalised spring forces τ_spring (n), enter H with a minus sign
  VectorX<S> friction;     ///< generalised friction forces τ_friction (n), enter H with a minus sign
};

/// D(q) (n × n) into data.mass_matrix. q: n. Throws std::invalid_argument on a wrong size.
template <class S>
const MatrixX<S>& mass_matrix(const Robot& robot, RobotData<S>& data, const VectorX<S>& q);

/// H(q, q̇) (n) into data.bias, with its parts data.coriolis, gravity, spring, friction.
template <class S>
const VectorX<S>& bias_forces(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq);

/// Both D and H (the common case); returns nothing, read data.mass_matrix and data.bias.
template <class S>
void compute_dynamics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq);

/// D(q) q̈ + H(q, q̇) (n) by one recursive Newton–Euler pass (no mass matrix): the generalised
/// forces that the inputs, springs excluded, and contact forces must supply for the accelerations q̈.
template <class S>
VectorX<S> inverse_dynamics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq,
                            const VectorX<S>& ddq);

/// τ_spring (n): Σ_springs c_s (−k (s − rest) − b ṡ) over engaged springs, s = c_s·q + o_s.
template <class S>
VectorX<S> spring_forces(const Robot& robot, const VectorX<S>& q, const VectorX<S>& dq);
/// τ_friction (n): Σ −c_f (viscous ṡ + coulomb tanh(ṡ / smoothing_velocity)), ṡ = c_f·q̇.
template <class S>
VectorX<S> friction_forces(const Robot& robot, const VectorX<S>& dq);

/// ½ q̇ᵀ D q̇ (J), computed from the linkage, rotor and boom energies (not from D).
template <class S>
S kinetic_energy(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq);
/// Linkage potential plus −m_weight g·p_boom (J), zero at the world origin.
template <class S>
S gravitational_energy(const Robot& robot, RobotData<S>& data, const VectorX<S>& q);
/// Σ ½ k (s − rest)² over engaged springs (J).
template <class S>
S spring_energy(const Robot& robot, const VectorX<S>& q);

/// World position (m) of point `point` (index into description().points).
template <class S>
Vector3<S> point_position(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, int point);
/// World velocity (m/s) of a point.
template <class S>
Vector3<S> point_velocity(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq,
                          int point);
/// Point Jacobian in generalised coordinates, J (3 × n): ṗ = J q̇ (J = J_link T).
template <class S>
void point_jacobian(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, int point, Matrix3X<S>& J);
/// The x and z rows of point_jacobian (2 × n), for planar robots.
template <class S>
void planar_point_jacobian(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, int point, Matrix2X<S>& J);
/// J̇ q̇ (3): the point acceleration at q̈ = 0, so that p̈ = J q̈ + J̇ q̇ (T is constant).
template <class S>
Vector3<S> point_jdot_dq(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq,
                         int point);
/// point_position, point_jacobian and point_jdot_dq together, from one kinematics pass (what a
/// contact constraint needs).
template <class S>
void point_kinematics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq, int point,
                      Vector3<S>& position, Matrix3X<S>& J, Vector3<S>& jdot_dq);

}  // namespace gait::robot

#include "gait/robot/detail/robot.hxx"
