#include "gait/robot/robot.hpp"

#include <cmath>
#include <stdexcept>

#include "gait/errors.hpp"
#include "gait/spatial/spatial.hpp"

namespace gait::robot {

namespace {

dynamics::JointType engine_joint(JointKind kind) {
  switch (kind) {
    case JointKind::revolute: return dynamics::JointType::revolute;
    case JointKind::prismatic: return dynamics::JointType::prismatic;
    case JointKind::planar: return dynamics::JointType::planar;
  }
  throw std::logic_error("engine_joint: unknown joint kind");
}

bool keeps_sagittal_plane(const BodyDescription& body) {
  constexpr double tolerance = 1e-12;
  if (std::abs(body.placement.y()) > tolerance) return false;
  switch (body.joint) {
    case JointKind::planar: return true;
    case JointKind::revolute: return std::abs(std::abs(body.axis.y()) - 1.0) < tolerance;
    case JointKind::prismatic: return std::abs(body.axis.y()) < tolerance;
  }
  return false;
}

}  // namespace

Robot::Robot(RobotDescription description) : description_(std::move(description)), linkage_(description_.gravity) {
  const int n = description_.num_coordinates();
  std::vector<int> engine_body(description_.bodies.size(), 0);
  for (size_t i = 0; i < description_.bodies.size(); ++i) {
    const BodyDescription& body = description_.bodies[i];
    const spatial::Transform<double> placement =
        spatial::rotation_y(body.placement_pitch) * spatial::translation(body.placement);
    spatial::Inertia inertia;
    inertia.mass = body.mass;
    inertia.com = body.com;
    inertia.inertia_about_com = body.inertia_about_com;
    int parent = body.parent_index < 0 ? 0 : engine_body[static_cast<size_t>(body.parent_index)];
    try {
      if (body.joint == JointKind::planar) {
        // A planar joint is, by definition, x and z translations in the parent (joint) frame
        // followed by pitch about +y. Built as that chain through two massless bodies, it relies
        // only on the engine's revolute and prismatic joints, which also run with AutoDiff scalars
        // mixing empty and sized derivative vectors; the engine's planar joint did not (see
        // docs/robot-files.md).
        const spatial::Inertia massless;
        parent = linkage_.add_body(parent, dynamics::JointType::prismatic, Eigen::Vector3d::UnitX(), placement,
                                   massless, body.name + "__x");
        parent = linkage_.add_body(parent, dynamics::JointType::prismatic, Eigen::Vector3d::UnitZ(),
                                   spatial::Transform<double>::identity(), massless, body.name + "__z");
        engine_body[i] = linkage_.add_body(parent, dynamics::JointType::revolute, Eigen::Vector3d::UnitY(),
                                           spatial::Transform<double>::identity(), inertia, body.name);
      } else {
        engine_body[i] = linkage_.add_body(parent, engine_joint(body.joint), body.axis, placement, inertia, body.name);
      }
    } catch (const std::invalid_argument& e) {
      throw DataError(description_.file + ": bodies[" + std::to_string(i) + "] (" + body.name +
                      "): rejected by the dynamics engine: " + e.what());
    }
    planar_ = planar_ && keeps_sagittal_plane(body);
    linkage_mass_ += body.mass;
  }
  for (size_t k = 0; k < description_.points.size(); ++k) {
    const PointDescription& point = description_.points[k];
    try {
      const int id = linkage_.add_point(engine_body[static_cast<size_t>(point.body_index)], point.position, point.name);
      if (id != static_cast<int>(k)) throw std::logic_error("Robot: point ids must follow the file order");
    } catch (const std::invalid_argument& e) {
      throw DataError(description_.file + ": points[" + std::to_string(k) + "] (" + point.name +
                      "): rejected by the dynamics engine: " + e.what());
    }
    planar_ = planar_ && std::abs(point.position.y()) < 1e-12;
  }
  // The description orders linkage coordinates by body, as the engine does; check it agrees.
  if (linkage_.nv() != static_cast<int>(description_.linkage_coordinates.size()) || linkage_.nq() != linkage_.nv())
    throw std::logic_error("Robot: linkage coordinates disagree with the dynamics engine");
  for (size_t r = 0; r < description_.linkage_coordinates.size(); ++r) {
    const LinkageCoordinate& c = description_.linkage_coordinates[r];
    const bool planar = description_.bodies[static_cast<size_t>(c.body_index)].joint == JointKind::planar;
    // A planar body's coordinates sit on its x, z and pitch bodies: the last is the body itself.
    const dynamics::Body& body = linkage_.body(engine_body[static_cast<size_t>(c.body_index)] - (planar ? 2 - c.component : 0));
    if (body.v_index != static_cast<int>(r))
      throw std::logic_error("Robot: linkage coordinate " + c.name + " is not at index " + std::to_string(r));
  }

  for (const auto& coordinate : description_.coordinates) coordinate_names_.push_back(coordinate.name);
  input_matrix_ = Eigen::MatrixXd::Zero(n, num_actuators());
  for (int k = 0; k < num_actuators(); ++k) input_matrix_.col(k) = description_.actuators[k].drive.coefficients;
  rotor_inertia_ = Eigen::MatrixXd::Zero(n, n);
  for (const RotorDescription& rotor : description_.rotors)
    rotor_inertia_ += rotor.inertia * rotor.angle.coefficients * rotor.angle.coefficients.transpose();
}

int Robot::coordinate_index(const std::string& name) const {
  const int index = description_.coordinate_index(name);
  if (index < 0) throw DataError(description_.file + ": robot '" + description_.name + "' has no coordinate '" + name + "'");
  return index;
}

int Robot::point_index(const std::string& name) const {
  const int index = description_.point_index(name);
  if (index < 0) throw DataError(description_.file + ": robot '" + description_.name + "' has no point '" + name + "'");
  return index;
}

int Robot::actuator_index(const std::string& name) const {
  for (int k = 0; k < num_actuators(); ++k)
    if (description_.actuators[k].name == name) return k;
  throw DataError(description_.file + ": robot '" + description_.name + "' has no actuator '" + name + "'");
}

Robot load_robot(const std::string& path) { return Robot(parse_robot_file(path)); }

template struct RobotData<double>;
template const MatrixX<double>& mass_matrix<double>(const Robot&, RobotData<double>&, const VectorX<double>&);
template const VectorX<double>& bias_forces<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                    const VectorX<double>&);
template void compute_dynamics<double>(const Robot&, RobotData<double>&, const VectorX<double>&, const VectorX<double>&);
template VectorX<double> inverse_dynamics<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                  const VectorX<double>&, const VectorX<double>&);
template VectorX<double> spring_forces<double>(const Robot&, const VectorX<double>&, const VectorX<double>&);
template VectorX<double> friction_forces<double>(const Robot&, const VectorX<double>&);
template double kinetic_energy<double>(const Robot&, RobotData<double>&, const VectorX<double>&, const VectorX<double>&);
template double gravitational_energy<double>(const Robot&, RobotData<double>&, const VectorX<double>&);
template double spring_energy<double>(const Robot&, const VectorX<double>&);
template Vector3<double> point_position<double>(const Robot&, RobotData<double>&, const VectorX<double>&, int);
template Vector3<double> point_velocity<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                const VectorX<double>&, int);
template void point_jacobian<double>(const Robot&, RobotData<double>&, const VectorX<double>&, int, Matrix3X<double>&);
template void planar_point_jacobian<double>(const Robot&, RobotData<double>&, const VectorX<double>&, int,
                                            Matrix2X<double>&);
template Vector3<double> point_jdot_dq<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                               const VectorX<double>&, int);
template void point_kinematics<double>(const Robot&, RobotData<double>&, const VectorX<double>&, const VectorX<double>&,
                                       int, Vector3<double>&, Matrix3X<double>&, Vector3<double>&);

}  // namespace gait::robot
