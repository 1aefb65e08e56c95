#pragma once
/// Kinematic-tree description of a robot (immutable once built) and its configuration space.
///
/// Conventions (see docs/dynamics.md):
/// - Body 0 is the fixed world frame. Bodies are added parent-first, so parent(i) < i, and each
///   body i ≥ 1 has exactly one joint to its parent. The body frame is the joint's child frame.
/// - The joint frame of body i sits in its parent's frame at `joint_placement_in_parent`
///   (X_T, a Plücker transform from the parent frame to the joint frame); the joint motion
///   X_J(q_i) follows, so ^iX_λ(i) = X_J(q_i) X_T.
/// - Spatial vectors are [angular; linear] (Featherstone), velocities are body-frame.
/// - Joint types and their coordinates:
///   * revolute  : q = angle about the unit `axis` (joint frame), right-hand rule;  nq = nv = 1.
///   * prismatic : q = displacement along the unit `axis`;                         nq = nv = 1.
///   * planar    : q = (x, z, pitch): the child origin is at (x, 0, z) in the joint frame and the
///                 child axes are the joint axes rotated about +y by `pitch`, right-hand rule,
///                 i.e. positive pitch rotates +z toward +x (and +x toward −z). v = q̇ exactly:
///                 (ẋ, ż) are rates in the joint (parent) frame, not in the child frame.
///                 nq = nv = 3. The sagittal plane is x–z, y is the pitch axis.
///   * free_flyer: q = (x, y, z, qx, qy, qz, qw): origin position in the joint frame and the
///                 unit quaternion of the child orientation (child-to-parent rotation R);
///                 v = (ω, v) in the child (body) frame: ṗ = R v, Ṙ = R ω̂. nq = 7, nv = 6.
///   The axis argument is ignored for planar and free_flyer joints.
#include <Eigen/Dense>

#include <string>
#include <vector>

#include "gait/spatial/spatial.hpp"

namespace gait::dynamics {

template <class S> using VectorX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S> using MatrixX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

enum class JointType { revolute, prismatic, planar, free_flyer };

/// Configuration and velocity dimensions of one joint: revolute/prismatic 1/1, planar 3/3,
/// free_flyer 7/6.
int joint_nq(JointType type);
int joint_nv(JointType type);
/// "revolute", "prismatic", "planar", "free_flyer".
const char* to_string(JointType type);

struct Body {
  std::string name;
  int parent = -1;
  JointType joint = JointType::revolute;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();        ///< unit, joint frame (revolute/prismatic)
  spatial::Transform<double> placement;                    ///< X_T: parent frame → joint frame
  spatial::Inertia inertia;                                ///< about the body frame, body axes
  Eigen::Matrix<double, 6, 6> spatial_inertia = Eigen::Matrix<double, 6, 6>::Zero();  ///< inertia.matrix()
  bool placement_rotates = false;  ///< placement.E is not the identity (a shortcut for the recursions)
  /// Structure of the rotation of ^iX_λ(i) = X_J X_T (about one axis for a revolute joint about
  /// a coordinate axis with an unrotated placement; lets inertia transforms skip zeros).
  spatial::RotationStructure parent_rotation = spatial::RotationStructure::general;
  int q_index = 0, v_index = 0;  ///< first coordinate of this joint in q and in v
  int nq = 0, nv = 0;
};

/// A named point fixed in a body (contact point, foot, hip marker...).
struct Point {
  std::string name;
  int body = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< in the body frame
};

class Model {
 public:
  /// gravity: the gravitational acceleration in world coordinates (m/s²), e.g. (0, 0, −9.81).
  explicit Model(const Eigen::Vector3d& gravity);

  /// Adds a body below parent_body (0 = world) with its joint and returns its index (≥ 1).
  /// Throws std::invalid_argument (stating what was expected and what came) for an unknown
  /// parent, a non-unit axis of a revolute/prismatic joint, a non-orthonormal placement
  /// rotation, a negative or non-finite mass, a non-symmetric or indefinite rotational inertia,
  /// or an empty or duplicate name.
  int add_body(int parent_body, JointType type, const Eigen::Vector3d& axis,
               const spatial::Transform<double>& joint_placement_in_parent,
               const spatial::Inertia& inertia, const std::string& name);
  /// Adds a named point on a body (0 = world allowed) and returns its index (≥ 0).
  /// Throws std::invalid_argument for an unknown body or an empty or duplicate name.
  int add_point(int body, const Eigen::Vector3d& position_in_body, const std::string& name);

  /// Index of a body by name ("world" is 0); throws std::invalid_argument if unknown.
  int body_id(const std::string& name) const;
  /// Index of a point by name; throws std::invalid_argument if unknown.
  int point_id(const std::string& name) const;
  bool has_body(const std::string& name) const;
  bool has_point(const std::string& name) const;

  int nq() const { return nq_; }
  int nv() const { return nv_; }
  /// Number of bodies including the world: valid body indices are 0 .. num_bodies() − 1.
  int num_bodies() const { return static_cast<int>(bodies_.size()); }
  /// Number of moving bodies, num_bodies() − 1.
  int num_moving_bodies() const { return num_bodies() - 1; }
  int num_points() const { return static_cast<int>(points_.size()); }

  /// Body i (0 ≤ i < num_bodies(); body 0 is the world: no joint, zero inertia). Throws
  /// std::invalid_argument when out of range.
  const Body& body(int i) const {
    if (i < 0 || i >= num_bodies()) throw_bad_body(i);
    return bodies_[static_cast<std::size_t>(i)];
  }
  const Point& point(int k) const {
    if (k < 0 || k >= num_points()) throw_bad_point(k);
    return points_[static_cast<std::size_t>(k)];
  }
  const std::vector<Body>& bodies() const { return bodies_; }
  const std::vector<Point>& points() const { return points_; }
  /// Gravitational acceleration, world frame (m/s²).
  const Eigen::Vector3d& gravity() const { return gravity_; }
  /// True if `ancestor` is on the path from `body` to the world (a body is its own ancestor).
  bool is_ancestor(int ancestor, int body) const;
  /// Depth of the tree: the largest number of joints between the world and a body.
  int depth() const;

 private:
  [[noreturn]] void throw_bad_body(int i) const;
  [[noreturn]] void throw_bad_point(int k) const;

  Eigen::Vector3d gravity_;
  std::vector<Body> bodies_;
  std::vector<Point> points_;
  int nq_ = 0, nv_ = 0;
};

/// The zero configuration: all joint coordinates 0, free-flyer quaternions (0, 0, 0, 1).
Eigen::VectorXd neutral_configuration(const Model& model);

/// q ⊕ v dt: the configuration reached from q by moving with the constant velocity v for dt.
/// Euclidean joints add v dt; a free flyer follows the constant body twist (the SE(3)
/// exponential), so its quaternion stays unit. Throws std::invalid_argument on wrong sizes.
template <class S>
VectorX<S> integrate(const Model& model, const VectorX<S>& q, const VectorX<S>& v, const S& dt);
inline Eigen::VectorXd integrate(const Model& model, const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                 double dt) {
  return integrate<double>(model, q, v, dt);
}

/// q1 ⊖ q0: the velocity v (nv) with integrate(q0, v, 1) = q1 (inverse of integrate; the
/// rotation part of a free flyer takes the shortest way). Throws on wrong sizes.
Eigen::VectorXd difference(const Model& model, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1);

/// q̇ (nq) for the velocity v (nv) at q: Euclidean joints q̇ = v; a free flyer ṗ = R v_linear
/// and the quaternion rate ½ q ⊗ (ω, 0). For integrating (q, v) with a generic ODE solver.
template <class S>
VectorX<S> configuration_rate(const Model& model, const VectorX<S>& q, const VectorX<S>& v);
inline Eigen::VectorXd configuration_rate(const Model& model, const Eigen::VectorXd& q,
                                          const Eigen::VectorXd& v) {
  return configuration_rate<double>(model, q, v);
}

/// Rescales every free-flyer quaternion in q to unit length (after a generic ODE step).
void normalize_configuration(const Model& model, Eigen::VectorXd& q);

}  // namespace gait::dynamics

#include "gait/dynamics/detail/configuration.hxx"
