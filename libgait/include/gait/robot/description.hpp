#pragma once
/// What a robot file says, checked and resolved but not yet turned into dynamics: the linkage,
/// the generalised coordinates, the transmission q_link = T q + c, rotors, actuators, springs,
/// friction, boom and limits, each physical number with its provenance. The file format is
/// documented key by key in docs/robot-files.md; gait::robot::Robot builds the dynamics from it.
///
/// All values are SI (m, kg, kg·m², s, N, N·m, rad). Linear combinations are over the
/// generalised coordinates q (n = coordinates.size()).
#include <Eigen/Dense>

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace gait::robot {

/// Where a number comes from: S stated in a source, D derived from stated values, E engineering
/// estimate (to be replaced by identified values, which needs only an edit of the file).
enum class Provenance { stated, derived, estimated };
/// "S", "D", "E".
const char* to_string(Provenance provenance);

/// One labelled number (or vector) of the file: the key path where it was read, its label and the
/// free-text note of the file, if any.
struct ProvenanceRecord {
  std::string key;
  Provenance source = Provenance::estimated;
  std::string note;
};

/// value(q) = coefficients · q + offset, a scalar affine function of the generalised coordinates.
struct LinearCombination {
  Eigen::VectorXd coefficients;  ///< n
  double offset = 0.0;
  double value(const Eigen::VectorXd& q) const { return coefficients.dot(q) + offset; }
};

/// Joint of a linkage body. Free-flyer joints are not accepted by robot files: the affine
/// transmission needs as many configuration as velocity coordinates.
enum class JointKind { revolute, prismatic, planar };
const char* to_string(JointKind kind);

struct CoordinateDescription {
  std::string name;
  bool actuated = false;  ///< some actuator's input column has a nonzero entry on it
  std::string description;
};

struct BodyDescription {
  std::string name;
  std::string parent;      ///< "world" or an earlier body
  int parent_index = -1;   ///< index into bodies, −1 for the world
  JointKind joint = JointKind::revolute;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitY();   ///< unit, revolute/prismatic only
  Eigen::Vector3d placement = Eigen::Vector3d::Zero();  ///< joint origin in the parent frame
  double placement_pitch = 0.0;  ///< joint frame rotated about +y relative to the parent (rad)
  std::optional<double> length;  ///< distance from the joint to the distal end (m), > 0
  Eigen::Vector3d end_direction = -Eigen::Vector3d::UnitZ();  ///< unit, body frame
  double mass = 0.0;                                     ///< kg, > 0
  Eigen::Vector3d com = Eigen::Vector3d::Zero();         ///< body frame, m
  Eigen::Matrix3d inertia_about_com = Eigen::Matrix3d::Zero();  ///< kg·m², positive definite
  /// The distal end, length · end_direction (zero when no length is given).
  Eigen::Vector3d end() const { return length ? Eigen::Vector3d(*length * end_direction) : Eigen::Vector3d::Zero(); }
};

struct PointDescription {
  std::string name;
  std::string body;
  int body_index = 0;  ///< index into bodies
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< body frame, m
};

/// One scalar coordinate of the linkage as the dynamics engine orders them: body order, and for a
/// planar joint (x, z, pitch), named <body>_x, <body>_z, <body>_pitch; otherwise the body name.
struct LinkageCoordinate {
  std::string name;
  int body_index = 0;
  int component = 0;  ///< 0 for revolute/prismatic; 0, 1, 2 = x, z, pitch for planar
};

/// A rotating mass of the drivetrain (rotor, pulley) whose angle is a linear combination of q:
/// it adds ½ inertia (c·q̇)² to the kinetic energy, i.e. inertia c cᵀ to the mass matrix.
struct RotorDescription {
  std::string name;
  double inertia = 0.0;        ///< kg·m², > 0
  LinearCombination angle;     ///< rad
};

/// A torque source. Its own coordinate (e.g. the motor angle) is drive(q); by virtual work its
/// torque u enters the generalised forces as drive.coefficients · u (one column of B).
struct ActuatorDescription {
  std::string name;
  LinearCombination drive;
  std::optional<double> torque_limit;  ///< |u| ≤ limit (N·m or N), absent = unlimited
};

/// A spring-damper on the deflection s = deflection(q):
/// τ_s = −(stiffness (s − rest) + damping ṡ), applied as deflection.coefficients · τ_s.
/// A unilateral spring only pushes while compressed, i.e. while compression_sign (s − rest) > 0;
/// otherwise it exerts nothing (its hard stop is modelled by a reset of the hybrid model).
struct SpringDescription {
  std::string name;
  LinearCombination deflection;
  double stiffness = 0.0;  ///< ≥ 0
  double damping = 0.0;    ///< ≥ 0
  double rest = 0.0;
  bool unilateral = false;
  int compression_sign = 1;  ///< +1: compressed when s > rest; −1: when s < rest
};

/// Friction on the coordinate s = coordinate(q): τ_f = −(viscous ṡ + coulomb tanh(ṡ / smoothing_velocity)).
struct FrictionDescription {
  std::string name;
  LinearCombination coordinate;
  double viscous = 0.0;               ///< ≥ 0
  double coulomb = 0.0;               ///< ≥ 0
  double smoothing_velocity = 1e-3;   ///< > 0, rad/s or m/s
};

/// Planar approximation of a support boom carried at a point of the robot: translational_mass is
/// added to the kinetic energy of that point (½ m_t |ṗ|²) and weight_mass to its weight (m_w g).
struct BoomDescription {
  std::string point;
  int point_index = 0;
  double translational_mass = 0.0;  ///< ≥ 0
  double weight_mass = 0.0;         ///< ≥ 0
  std::optional<double> radius;     ///< informational (m)
};

/// lower ≤ coordinate(q) ≤ upper: workspace, joint and spring ranges for the gait optimiser.
struct LimitDescription {
  std::string name;
  LinearCombination coordinate;
  double lower = 0.0, upper = 0.0;
};

struct RobotDescription {
  std::string name;
  std::string file;  ///< path the description was read from
  Eigen::Vector3d gravity = Eigen::Vector3d::Zero();  ///< world frame, m/s²
  std::vector<CoordinateDescription> coordinates;
  std::vector<BodyDescription> bodies;
  std::vector<PointDescription> points;
  std::vector<LinkageCoordinate> linkage_coordinates;
  Eigen::MatrixXd transmission;         ///< T, linkage_coordinates.size() × n
  Eigen::VectorXd transmission_offset;  ///< c, linkage_coordinates.size()
  std::map<std::string, LinearCombination> defined_coordinates;  ///< [transmission.define]
  std::vector<RotorDescription> rotors;
  std::vector<ActuatorDescription> actuators;
  std::vector<SpringDescription> springs;
  std::vector<FrictionDescription> friction;
  std::optional<BoomDescription> boom;
  std::vector<LimitDescription> limits;
  std::map<std::string, bool> switches;
  std::map<std::string, double> parameters;
  std::vector<ProvenanceRecord> provenance;

  int num_coordinates() const { return static_cast<int>(coordinates.size()); }
  /// Index of a generalised coordinate, body or point by name; −1 when unknown.
  int coordinate_index(const std::string& name) const;
  int body_index(const std::string& name) const;
  int point_index(const std::string& name) const;
  /// Whether linkage coordinate i is a length (it drives a prismatic joint or a planar joint's x
  /// or z), not an angle.
  bool is_length_linkage_coordinate(size_t i) const;
  /// The unit of generalised coordinate j: "m" when it drives any length linkage coordinate,
  /// otherwise "rad".
  std::string coordinate_unit(int j) const;
};

/// Reads and validates a robot file (docs/robot-files.md). The [hybrid] table is not read here
/// (see gait::hybrid::load_hybrid_model) but must be a table if present.
/// Throws gait::NoInputError if the file does not exist or cannot be read, gait::DataError for a
/// TOML syntax error, an unknown, missing or mistyped key, a non-physical value (mass ≤ 0,
/// inertia not positive definite, length ≤ 0, negative stiffness, damping or friction, …), a
/// reference to an unknown coordinate, parameter, body or point, or a transmission under which
/// some motion of the generalised coordinates moves neither the linkage nor a rotor (singular
/// mass matrix). Messages read "<file>:<line>: <key path>: <reason>".
RobotDescription parse_robot_file(const std::string& path);

}  // namespace gait::robot
