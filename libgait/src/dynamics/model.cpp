#include "gait/dynamics/model.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gait::dynamics {

namespace {

std::string vector_text(const Eigen::Vector3d& v) {
  std::ostringstream out;
  out << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return out.str();
}

[[noreturn]] void reject(const std::string& body_name, const std::string& message) {
  throw std::invalid_argument("Model::add_body(\"" + body_name + "\"): " + message);
}

}  // namespace

int joint_nq(JointType type) {
  switch (type) {
    case JointType::revolute:
    case JointType::prismatic: return 1;
    case JointType::planar: return 3;
    case JointType::free_flyer: return 7;
  }
  throw std::invalid_argument("joint_nq: unknown joint type");
}

int joint_nv(JointType type) {
  switch (type) {
    case JointType::revolute:
    case JointType::prismatic: return 1;
    case JointType::planar: return 3;
    case JointType::free_flyer: return 6;
  }
  throw std::invalid_argument("joint_nv: unknown joint type");
}

const char* to_string(JointType type) {
  switch (type) {
    case JointType::revolute: return "revolute";
    case JointType::prismatic: return "prismatic";
    case JointType::planar: return "planar";
    case JointType::free_flyer: return "free_flyer";
  }
  return "unknown";
}

Model::Model(const Eigen::Vector3d& gravity) : gravity_(gravity) {
  if (!gravity.allFinite())
    throw std::invalid_argument("Model: gravity must be finite, got " + vector_text(gravity));
  Body world;
  world.name = "world";
  world.parent = -1;
  bodies_.push_back(world);
}

int Model::add_body(int parent_body, JointType type, const Eigen::Vector3d& axis,
                    const spatial::Transform<double>& joint_placement_in_parent,
                    const spatial::Inertia& inertia, const std::string& name) {
  if (name.empty()) reject(name, "expected a non-empty body name");
  if (has_body(name)) reject(name, "expected a unique body name, \"" + name + "\" already exists");
  if (parent_body < 0 || parent_body >= num_bodies())
    reject(name, "expected a parent body in [0, " + std::to_string(num_bodies() - 1) + "], got " +
                     std::to_string(parent_body));
  const bool uses_axis = type == JointType::revolute || type == JointType::prismatic;
  if (uses_axis && (!axis.allFinite() || std::abs(axis.norm() - 1.0) > 1e-9))
    reject(name, "expected a unit joint axis, got " + vector_text(axis) + " of norm " +
                     std::to_string(axis.norm()));
  const Eigen::Matrix3d& E = joint_placement_in_parent.E;
  if (!E.allFinite() || !joint_placement_in_parent.r.allFinite())
    reject(name, "expected a finite joint placement");
  const double orthonormality_error = (E.transpose() * E - Eigen::Matrix3d::Identity()).norm();
  if (orthonormality_error > 1e-9 || E.determinant() < 0.0)
    reject(name, "expected a proper rotation in the joint placement, got EᵀE − 1 of norm " +
                     std::to_string(orthonormality_error) + " and det " + std::to_string(E.determinant()));
  if (!std::isfinite(inertia.mass) || inertia.mass < 0.0)
    reject(name, "expected a finite non-negative mass, got " + std::to_string(inertia.mass));
  if (!inertia.com.allFinite()) reject(name, "expected a finite centre of mass, got " + vector_text(inertia.com));
  const Eigen::Matrix3d& Ic = inertia.inertia_about_com;
  const double scale = std::max(1.0, Ic.cwiseAbs().maxCoeff());
  if (!Ic.allFinite() || (Ic - Ic.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    reject(name, "expected a finite symmetric rotational inertia");
  const double smallest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(Ic).eigenvalues().minCoeff();
  if (smallest < -1e-12 * scale)
    reject(name, "expected a positive semi-definite rotational inertia, got smallest principal moment " +
                     std::to_string(smallest));

  Body body;
  body.name = name;
  body.parent = parent_body;
  body.joint = type;
  body.axis = uses_axis ? axis : Eigen::Vector3d::UnitZ();
  body.placement = joint_placement_in_parent;
  body.placement_rotates = !E.isIdentity(0.0);
  if (!body.placement_rotates) {
    const auto about = [&](const Eigen::Vector3d& unit) { return body.axis == unit || body.axis == -unit; };
    if (type == JointType::prismatic)
      body.parent_rotation = spatial::RotationStructure::identity;
    else if (type == JointType::planar)
      body.parent_rotation = spatial::RotationStructure::about_y;
    else if (type == JointType::revolute && about(Eigen::Vector3d::UnitX()))
      body.parent_rotation = spatial::RotationStructure::about_x;
    else if (type == JointType::revolute && about(Eigen::Vector3d::UnitY()))
      body.parent_rotation = spatial::RotationStructure::about_y;
    else if (type == JointType::revolute && about(Eigen::Vector3d::UnitZ()))
      body.parent_rotation = spatial::RotationStructure::about_z;
  }
  body.inertia = inertia;
  body.inertia.inertia_about_com = 0.5 * (Ic + Ic.transpose());
  body.spatial_inertia = body.inertia.matrix();
  body.q_index = nq_;
  body.v_index = nv_;
  body.nq = joint_nq(type);
  body.nv = joint_nv(type);
  nq_ += body.nq;
  nv_ += body.nv;
  bodies_.push_back(body);
  return num_bodies() - 1;
}

int Model::add_point(int body, const Eigen::Vector3d& position_in_body, const std::string& name) {
  if (name.empty()) throw std::invalid_argument("Model::add_point: expected a non-empty point name");
  if (has_point(name))
    throw std::invalid_argument("Model::add_point: expected a unique point name, \"" + name + "\" already exists");
  if (body < 0 || body >= num_bodies())
    throw std::invalid_argument("Model::add_point(\"" + name + "\"): expected a body in [0, " +
                                std::to_string(num_bodies() - 1) + "], got " + std::to_string(body));
  if (!position_in_body.allFinite())
    throw std::invalid_argument("Model::add_point(\"" + name + "\"): expected a finite position, got " +
                                vector_text(position_in_body));
  points_.push_back(Point{name, body, position_in_body});
  return num_points() - 1;
}

int Model::body_id(const std::string& name) const {
  for (int i = 0; i < num_bodies(); ++i)
    if (bodies_[static_cast<std::size_t>(i)].name == name) return i;
  throw std::invalid_argument("Model::body_id: no body named \"" + name + "\"");
}

int Model::point_id(const std::string& name) const {
  for (int k = 0; k < num_points(); ++k)
    if (points_[static_cast<std::size_t>(k)].name == name) return k;
  throw std::invalid_argument("Model::point_id: no point named \"" + name + "\"");
}

bool Model::has_body(const std::string& name) const {
  return std::any_of(bodies_.begin(), bodies_.end(), [&](const Body& b) { return b.name == name; });
}

bool Model::has_point(const std::string& name) const {
  return std::any_of(points_.begin(), points_.end(), [&](const Point& p) { return p.name == name; });
}

void Model::throw_bad_body(int i) const {
  throw std::invalid_argument("Model::body: expected an index in [0, " + std::to_string(num_bodies() - 1) +
                              "], got " + std::to_string(i));
}

void Model::throw_bad_point(int k) const {
  throw std::invalid_argument("Model::point: expected an index in [0, " + std::to_string(num_points() - 1) +
                              "], got " + std::to_string(k));
}

bool Model::is_ancestor(int ancestor, int body) const {
  for (int j = body; j >= 0; j = bodies_[static_cast<std::size_t>(j)].parent)
    if (j == ancestor) return true;
  return false;
}

int Model::depth() const {
  int deepest = 0;
  for (int i = 1; i < num_bodies(); ++i) {
    int d = 0;
    for (int j = i; j > 0; j = bodies_[static_cast<std::size_t>(j)].parent) ++d;
    deepest = std::max(deepest, d);
  }
  return deepest;
}

Eigen::VectorXd neutral_configuration(const Model& model) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.nq());
  for (const Body& body : model.bodies())
    if (body.parent >= 0 && body.joint == JointType::free_flyer) q[body.q_index + 6] = 1.0;
  return q;
}

void normalize_configuration(const Model& model, Eigen::VectorXd& q) {
  detail::require_size("normalize_configuration", "q", model.nq(), q.size());
  for (const Body& body : model.bodies())
    if (body.parent >= 0 && body.joint == JointType::free_flyer) {
      auto quat = q.segment<4>(body.q_index + 3);
      const double norm = quat.norm();
      if (!(norm > 0.0)) throw std::invalid_argument("normalize_configuration: zero quaternion in body " + body.name);
      quat /= norm;
    }
}

Eigen::VectorXd difference(const Model& model, const Eigen::VectorXd& q0, const Eigen::VectorXd& q1) {
  detail::require_size("difference", "q0", model.nq(), q0.size());
  detail::require_size("difference", "q1", model.nq(), q1.size());
  Eigen::VectorXd v(model.nv());
  for (const Body& body : model.bodies()) {
    if (body.parent < 0) continue;
    if (body.joint != JointType::free_flyer) {
      v.segment(body.v_index, body.nv) = q1.segment(body.q_index, body.nq) - q0.segment(body.q_index, body.nq);
      continue;
    }
    Eigen::Vector4d a = q0.segment<4>(body.q_index + 3).normalized();
    const Eigen::Vector4d b = q1.segment<4>(body.q_index + 3).normalized();
    Eigen::Vector4d a_conjugate = a;
    a_conjugate.head<3>() *= -1.0;
    Eigen::Vector4d relative = detail::quaternion_multiply<double>(a_conjugate, b);
    if (relative[3] < 0.0) relative = -relative;  // the shorter of the two rotations
    const double sin_half = relative.head<3>().norm();
    const double theta = 2.0 * std::atan2(sin_half, relative[3]);
    // φ = θ n; for small angles θ / sin(θ/2) → 2.
    const Eigen::Vector3d phi =
        sin_half < 1e-12 ? Eigen::Vector3d(2.0 * relative.head<3>()) : Eigen::Vector3d(theta / sin_half * relative.head<3>());
    const Eigen::Matrix3d R0 = detail::quaternion_to_rotation<double>(q0, body.q_index + 3);
    const Eigen::Vector3d displacement = R0.transpose() * (q1.segment<3>(body.q_index) - q0.segment<3>(body.q_index));
    v.segment<3>(body.v_index) = phi;
    v.segment<3>(body.v_index + 3) = detail::so3_left_jacobian<double>(phi).lu().solve(displacement);
  }
  return v;
}

}  // namespace gait::dynamics
