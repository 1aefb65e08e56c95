// Reading and validating robot files (docs/robot-files.md). Every failure names the file, the key
// path, the line and the reason; nothing is defaulted silently (optional keys have documented
// defaults).
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/robot/description.hpp"
#include "toml_reader.hpp"

namespace gait::robot {

const char* to_string(Provenance provenance) {
  switch (provenance) {
    case Provenance::stated: return "S";
    case Provenance::derived: return "D";
    case Provenance::estimated: return "E";
  }
  return "?";
}

const char* to_string(JointKind kind) {
  switch (kind) {
    case JointKind::revolute: return "revolute";
    case JointKind::prismatic: return "prismatic";
    case JointKind::planar: return "planar";
  }
  return "?";
}

int RobotDescription::coordinate_index(const std::string& name) const {
  for (size_t i = 0; i < coordinates.size(); ++i)
    if (coordinates[i].name == name) return static_cast<int>(i);
  return -1;
}

bool RobotDescription::is_length_linkage_coordinate(size_t i) const {
  const auto& lc = linkage_coordinates.at(i);
  const auto& body = bodies.at(static_cast<size_t>(lc.body_index));
  return body.joint == JointKind::prismatic || (body.joint == JointKind::planar && lc.component < 2);
}

std::string RobotDescription::coordinate_unit(int j) const {
  for (size_t i = 0; i < linkage_coordinates.size(); ++i)
    if (is_length_linkage_coordinate(i) && transmission(static_cast<Eigen::Index>(i), j) != 0.0) return "m";
  return "rad";
}

int RobotDescription::body_index(const std::string& name) const {
  for (size_t i = 0; i < bodies.size(); ++i)
    if (bodies[i].name == name) return static_cast<int>(i);
  return -1;
}

int RobotDescription::point_index(const std::string& name) const {
  for (size_t i = 0; i < points.size(); ++i)
    if (points[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {

using detail::ParseContext;
using detail::TableReader;

constexpr double kUnitTolerance = 1e-9;

bool is_name(const std::string& s) {
  if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  return std::all_of(s.begin(), s.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

/// Reads a `name` key that must be an identifier, unique within `seen`, and not a reserved word.
std::string read_name(TableReader& t, std::set<std::string>& seen, const std::string& what) {
  const std::string name = t.string("name");
  if (!is_name(name)) t.fail("name", what + " name '" + name + "' must be an identifier (letters, digits, _)");
  if (name == "offset" || name == "pi" || name == "world")
    t.fail("name", "'" + name + "' is reserved and cannot name a " + what);
  if (!seen.insert(name).second) t.fail("name", "duplicate " + what + " name '" + name + "'");
  return name;
}

double read_positive(TableReader& t, std::string_view key, const std::string& what) {
  const double value = t.quantity(key);
  if (!(value > 0.0)) t.fail(key, what + " must be > 0, got " + std::to_string(value));
  return value;
}

double read_nonnegative(TableReader& t, std::string_view key, const std::string& what, double default_value) {
  if (!t.has(key)) {
    t.mark_used(key);
    return default_value;
  }
  const double value = t.quantity(key);
  if (value < 0.0) t.fail(key, what + " must be ≥ 0, got " + std::to_string(value));
  return value;
}

Eigen::Vector3d read_unit(TableReader& t, std::string_view key) {
  const Eigen::Vector3d v = t.vector3(key);
  if (std::abs(v.norm() - 1.0) > kUnitTolerance)
    t.fail(key, "must be a unit vector, its norm is " + std::to_string(v.norm()));
  return v;
}

std::string describe_direction(const Eigen::VectorXd& direction, const std::vector<CoordinateDescription>& coordinates) {
  std::ostringstream out;
  bool first = true;
  for (int i = 0; i < direction.size(); ++i) {
    if (std::abs(direction[i]) < 1e-9) continue;
    if (!first) out << ", ";
    out << coordinates[i].name << " = " << direction[i];
    first = false;
  }
  return out.str();
}

void read_switches(TableReader& root, RobotDescription& robot) {
  auto table = root.optional_table("switches");
  if (!table) return;
  for (auto&& [key, node] : table->raw()) {
    const std::string name(key.str());
    table->mark_used(name);
    if (!is_name(name)) table->fail(name, "switch name must be an identifier");
    const toml::table* entry = node.as_table();
    if (!entry) table->fail(name, "expected { value = true|false, source = \"S\"|\"D\"|\"E\" }, got " + detail::describe_type(node));
    TableReader s(*entry, table->child_path(name), root.context());
    const bool value = s.boolean("value");
    const std::string label = s.string("source");
    const auto provenance = detail::parse_provenance(label);
    if (!provenance) s.fail("source", "provenance label must be \"S\", \"D\" or \"E\", got \"" + label + "\"");
    const std::string note = s.optional_string("note").value_or("");
    s.finish();
    robot.switches[name] = value;
    robot.provenance.push_back({s.path(), *provenance, note});
  }
}

void read_parameters(TableReader& root, RobotDescription& robot) {
  auto table = root.optional_table("parameters");
  if (!table) return;
  for (auto&& [key, node] : table->raw()) {
    const std::string name(key.str());
    table->mark_used(name);
    if (!is_name(name) || name == "pi" || name == "offset")
      table->fail(name, "parameter name must be an identifier other than pi and offset");
    const toml::table* entry = node.as_table();
    if (!entry)
      table->fail(name, "expected { value = number, source = \"S\"|\"D\"|\"E\" } or { switch = name, if_true = number, "
                        "if_false = number, source = ... }, got " + detail::describe_type(node));
    if (entry->contains("switch")) {
      TableReader p(*entry, table->child_path(name), root.context());
      const std::string switch_name = p.string("switch");
      const auto it = robot.switches.find(switch_name);
      if (it == robot.switches.end()) p.fail("switch", "unknown switch '" + switch_name + "' (define it in [switches])");
      const double if_true = p.number("if_true"), if_false = p.number("if_false");
      const std::string label = p.string("source");
      const auto provenance = detail::parse_provenance(label);
      if (!provenance) p.fail("source", "provenance label must be \"S\", \"D\" or \"E\", got \"" + label + "\"");
      const std::string note = p.optional_string("note").value_or("");
      p.finish();
      robot.parameters[name] = it->second ? if_true : if_false;
      robot.provenance.push_back({p.path(), *provenance, note});
    } else {
      robot.parameters[name] = table->quantity(name);
    }
  }
}

void read_coordinates(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  for (auto& c : root.tables("coordinates", true)) {
    CoordinateDescription coordinate;
    coordinate.name = read_name(c, seen, "coordinate");
    coordinate.actuated = c.optional_boolean("actuated").value_or(false);
    coordinate.description = c.optional_string("description").value_or("");
    c.finish();
    robot.coordinates.push_back(coordinate);
  }
  if (robot.coordinates.empty()) root.fail("coordinates", "at least one generalised coordinate is needed");
}

Eigen::Matrix3d read_inertia(TableReader& b) {
  const toml::node* node = b.get("inertia");
  if (!node) b.fail_here("missing required key 'inertia'");
  const toml::table* t = node->as_table();
  const toml::node* value = t ? t->get("value") : nullptr;
  Eigen::Matrix3d inertia;
  if (value && value->is_array()) {
    const Eigen::VectorXd v = b.quantity_vector("inertia", 6);  // Ixx, Iyy, Izz, Ixy, Ixz, Iyz
    inertia << v[0], v[3], v[4], v[3], v[1], v[5], v[4], v[5], v[2];
  } else {
    inertia = b.quantity("inertia") * Eigen::Matrix3d::Identity();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(inertia);
  const Eigen::Vector3d moments = eigen.eigenvalues();
  if (!(moments.minCoeff() > 0.0)) {
    std::ostringstream reason;
    reason << "rotational inertia about the centre of mass must be positive definite, its principal moments are "
           << moments.transpose();
    b.fail("inertia", reason.str());
  }
  const double tolerance = 1e-12 * moments.maxCoeff();
  if (moments[0] + moments[1] < moments[2] - tolerance) {
    std::ostringstream reason;
    reason << "principal moments " << moments.transpose()
           << " violate the triangle inequality I1 + I2 ≥ I3: no rigid body has this inertia";
    b.fail("inertia", reason.str());
  }
  return inertia;
}

void read_bodies(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  for (auto& b : root.tables("bodies", true)) {
    BodyDescription body;
    body.name = read_name(b, seen, "body");
    body.parent = b.string("parent");
    if (body.parent == "world") {
      body.parent_index = -1;
    } else {
      body.parent_index = robot.body_index(body.parent);
      if (body.parent_index < 0)
        b.fail("parent", "unknown body '" + body.parent + "' (list bodies parent first; \"world\" is the fixed frame)");
    }
    const std::string joint = b.string("joint");
    if (joint == "revolute") body.joint = JointKind::revolute;
    else if (joint == "prismatic") body.joint = JointKind::prismatic;
    else if (joint == "planar") body.joint = JointKind::planar;
    else if (joint == "free_flyer")
      b.fail("joint", "free_flyer joints are not supported in robot files: the transmission q_link = T q + c needs as "
                      "many configuration as velocity coordinates (use planar for a floating base in the x–z plane)");
    else b.fail("joint", "unknown joint type '" + joint + "' (expected revolute, prismatic or planar)");
    if (body.joint == JointKind::planar) {
      if (b.has("axis")) b.fail("axis", "a planar joint moves in x, z and pitch about +y: it takes no axis");
    } else {
      body.axis = read_unit(b, "axis");
    }
    if (auto length = b.optional_quantity("length")) {
      if (!(*length > 0.0)) b.fail("length", "link length must be > 0, got " + std::to_string(*length));
      body.length = *length;
    }
    if (auto direction = b.optional_vector3("end_direction")) {
      if (std::abs(direction->norm() - 1.0) > kUnitTolerance)
        b.fail("end_direction", "must be a unit vector, its norm is " + std::to_string(direction->norm()));
      body.end_direction = *direction;
    }
    // Placement of the joint in the parent frame.
    const toml::node* placement = b.get("placement");
    if (!placement) {
      body.placement.setZero();
    } else if (placement->is_string()) {
      const std::string where = *placement->value<std::string>();
      if (where == "origin") {
        body.placement.setZero();
      } else if (where == "parent_end") {
        if (body.parent_index < 0) b.fail("placement", "\"parent_end\" needs a parent body, not the world");
        const BodyDescription& parent = robot.bodies[body.parent_index];
        if (!parent.length) b.fail("placement", "\"parent_end\": parent body '" + parent.name + "' has no length");
        body.placement = parent.end();
      } else {
        b.fail("placement", "expected \"origin\", \"parent_end\" or { translation = ..., pitch = ... }, got \"" + where + "\"");
      }
    } else if (placement->is_table()) {
      TableReader p = b.table("placement");
      body.placement = p.quantity_vector("translation", 3);
      body.placement_pitch = p.optional_quantity("pitch").value_or(0.0);
      p.finish();
    } else {
      b.fail("placement", "expected \"origin\", \"parent_end\" or a table, got " + detail::describe_type(*placement));
    }
    body.mass = read_positive(b, "mass", "mass");
    body.com = b.quantity_vector("com", 3);
    body.inertia_about_com = read_inertia(b);
    b.finish();
    robot.bodies.push_back(body);
  }
}

void read_points(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  for (auto& p : root.tables("points", false)) {
    PointDescription point;
    point.name = read_name(p, seen, "point");
    point.body = p.string("body");
    point.body_index = robot.body_index(point.body);
    if (point.body_index < 0) p.fail("body", "unknown body '" + point.body + "'");
    const BodyDescription& body = robot.bodies[point.body_index];
    const toml::node* position = p.get("position");
    if (!position) p.fail_here("missing required key 'position' (\"origin\", \"end\" or a quantity)");
    if (position->is_string()) {
      const std::string where = *position->value<std::string>();
      if (where == "origin") {
        point.position.setZero();
      } else if (where == "end") {
        if (!body.length) p.fail("position", "\"end\": body '" + body.name + "' has no length");
        point.position = body.end();
      } else {
        p.fail("position", "expected \"origin\", \"end\" or { value = [x, y, z], source = ... }, got \"" + where + "\"");
      }
    } else {
      point.position = p.quantity_vector("position", 3);
    }
    p.finish();
    robot.points.push_back(point);
  }
}

void build_linkage_coordinates(RobotDescription& robot) {
  for (size_t i = 0; i < robot.bodies.size(); ++i) {
    const BodyDescription& body = robot.bodies[i];
    if (body.joint == JointKind::planar) {
      for (int k = 0; k < 3; ++k) {
        static const char* suffix[3] = {"_x", "_z", "_pitch"};
        robot.linkage_coordinates.push_back({body.name + suffix[k], static_cast<int>(i), k});
      }
    } else {
      robot.linkage_coordinates.push_back({body.name, static_cast<int>(i), 0});
    }
  }
}

detail::CombinationResolver generalised_resolver(const RobotDescription& robot, bool with_defined) {
  return [&robot, with_defined](const std::string& name) -> std::optional<LinearCombination> {
    const int n = robot.num_coordinates();
    const int index = robot.coordinate_index(name);
    if (index >= 0) return LinearCombination{Eigen::VectorXd::Unit(n, index), 0.0};
    if (with_defined) {
      const auto it = robot.defined_coordinates.find(name);
      if (it != robot.defined_coordinates.end()) return it->second;
    }
    return std::nullopt;
  };
}

void read_transmission(TableReader& root, RobotDescription& robot) {
  const int n = robot.num_coordinates();
  const int n_link = static_cast<int>(robot.linkage_coordinates.size());
  TableReader transmission = root.table("transmission");
  if (auto define = transmission.optional_table("define")) {
    const auto resolve = generalised_resolver(robot, false);
    for (auto&& [key, node] : define->raw()) {
      const std::string name(key.str());
      if (!is_name(name) || name == "offset" || name == "pi")
        define->fail(name, "defined coordinate name must be an identifier other than offset and pi");
      if (robot.coordinate_index(name) >= 0)
        define->fail(name, "'" + name + "' is already a generalised coordinate");
      robot.defined_coordinates[name] = define->combination(name, n, resolve);
    }
    define->finish();
  }
  TableReader joints = transmission.table("joints");
  transmission.finish();
  robot.transmission = Eigen::MatrixXd::Zero(n_link, n);
  robot.transmission_offset = Eigen::VectorXd::Zero(n_link);
  const auto resolve = generalised_resolver(robot, true);
  for (int r = 0; r < n_link; ++r) {
    const std::string& name = robot.linkage_coordinates[r].name;
    if (!joints.has(name))
      joints.fail_here("missing row for linkage coordinate '" + name + "' (every linkage joint coordinate needs one)");
    const LinearCombination row = joints.combination(name, n, resolve);
    if (row.coefficients.cwiseAbs().maxCoeff() == 0.0)
      joints.fail(name, "linkage coordinate '" + name + "' does not depend on any generalised coordinate");
    robot.transmission.row(r) = row.coefficients.transpose();
    robot.transmission_offset[r] = row.offset;
  }
  for (auto&& [key, node] : joints.raw()) {
    const std::string name(key.str());
    const bool known = std::any_of(robot.linkage_coordinates.begin(), robot.linkage_coordinates.end(),
                                   [&](const LinkageCoordinate& c) { return c.name == name; });
    if (!known) {
      std::string list;
      for (const auto& c : robot.linkage_coordinates) list += (list.empty() ? "" : ", ") + c.name;
      joints.fail(name, "unknown linkage coordinate '" + name + "' (the bodies define: " + list + ")");
    }
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(robot.transmission);
  if (lu.rank() < n_link)
    joints.fail_here("the linkage coordinates are not independent functions of the generalised coordinates (rank of T is " +
                     std::to_string(lu.rank()) + ", expected " + std::to_string(n_link) + ")");
}

void read_rotors(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  const auto resolve = generalised_resolver(robot, true);
  for (auto& r : root.tables("rotors", false)) {
    RotorDescription rotor;
    rotor.name = read_name(r, seen, "rotor");
    rotor.inertia = read_positive(r, "inertia", "rotor inertia");
    rotor.angle = r.combination("angle", robot.num_coordinates(), resolve);
    if (rotor.angle.coefficients.cwiseAbs().maxCoeff() == 0.0) r.fail("angle", "rotor angle does not depend on any coordinate");
    r.finish();
    robot.rotors.push_back(rotor);
  }
}

void read_actuators(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  const auto resolve = generalised_resolver(robot, true);
  std::vector<TableReader> tables = root.tables("actuators", false);
  for (auto& a : tables) {
    ActuatorDescription actuator;
    actuator.name = read_name(a, seen, "actuator");
    actuator.drive = a.combination("drive", robot.num_coordinates(), resolve);
    if (actuator.drive.coefficients.cwiseAbs().maxCoeff() == 0.0) a.fail("drive", "actuator drives no coordinate");
    if (auto limit = a.optional_quantity("torque_limit")) {
      if (!(*limit > 0.0)) a.fail("torque_limit", "torque limit must be > 0, got " + std::to_string(*limit));
      actuator.torque_limit = *limit;
    }
    a.finish();
    robot.actuators.push_back(actuator);
  }
  // The coordinates' `actuated` flags must agree with the input matrix.
  std::vector<TableReader> coordinate_tables = root.tables("coordinates", true);
  for (int i = 0; i < robot.num_coordinates(); ++i) {
    bool driven = false;
    for (const auto& actuator : robot.actuators) driven = driven || actuator.drive.coefficients[i] != 0.0;
    if (driven != robot.coordinates[i].actuated)
      coordinate_tables[i].fail("actuated", "coordinate '" + robot.coordinates[i].name + "' is marked actuated = " +
                                                (robot.coordinates[i].actuated ? "true" : "false") + " but " +
                                                (driven ? "an actuator drives it" : "no actuator drives it"));
  }
}

void read_springs(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  const auto resolve = generalised_resolver(robot, true);
  for (auto& s : root.tables("springs", false)) {
    SpringDescription spring;
    spring.name = read_name(s, seen, "spring");
    spring.deflection = s.combination("deflection", robot.num_coordinates(), resolve);
    spring.stiffness = s.quantity("stiffness");
    if (spring.stiffness < 0.0) s.fail("stiffness", "stiffness must be ≥ 0, got " + std::to_string(spring.stiffness));
    spring.damping = read_nonnegative(s, "damping", "damping", 0.0);
    spring.rest = s.quantity("rest");
    spring.unilateral = s.optional_boolean("unilateral").value_or(false);
    if (auto compression = s.optional_string("compression")) {
      if (*compression == "positive") spring.compression_sign = 1;
      else if (*compression == "negative") spring.compression_sign = -1;
      else s.fail("compression", "expected \"positive\" or \"negative\", got \"" + *compression + "\"");
    } else if (spring.unilateral) {
      s.fail_here("a unilateral spring needs 'compression' = \"positive\" or \"negative\" (which side of rest it pushes on)");
    }
    s.finish();
    robot.springs.push_back(spring);
  }
}

void read_friction(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  const auto resolve = generalised_resolver(robot, true);
  for (auto& f : root.tables("friction", false)) {
    FrictionDescription friction;
    friction.name = read_name(f, seen, "friction");
    friction.coordinate = f.combination("coordinate", robot.num_coordinates(), resolve);
    friction.viscous = read_nonnegative(f, "viscous", "viscous friction", 0.0);
    friction.coulomb = read_nonnegative(f, "coulomb", "Coulomb friction", 0.0);
    if (auto v = f.optional_number("smoothing_velocity")) {
      if (!(*v > 0.0)) f.fail("smoothing_velocity", "must be > 0, got " + std::to_string(*v));
      friction.smoothing_velocity = *v;
    }
    f.finish();
    robot.friction.push_back(friction);
  }
}

void read_boom(TableReader& root, RobotDescription& robot) {
  auto b = root.optional_table("boom");
  if (!b) return;
  BoomDescription boom;
  boom.point = b->string("point");
  boom.point_index = robot.point_index(boom.point);
  if (boom.point_index < 0) b->fail("point", "unknown point '" + boom.point + "'");
  boom.translational_mass = read_nonnegative(*b, "translational_mass", "boom translational mass", 0.0);
  boom.weight_mass = read_nonnegative(*b, "weight_mass", "boom weight mass", 0.0);
  if (auto radius = b->optional_quantity("radius")) {
    if (!(*radius > 0.0)) b->fail("radius", "boom radius must be > 0, got " + std::to_string(*radius));
    boom.radius = *radius;
  }
  b->finish();
  robot.boom = boom;
}

void read_limits(TableReader& root, RobotDescription& robot) {
  std::set<std::string> seen;
  const auto resolve = generalised_resolver(robot, true);
  for (auto& l : root.tables("limits", false)) {
    LimitDescription limit;
    limit.name = read_name(l, seen, "limit");
    limit.coordinate = l.combination("coordinate", robot.num_coordinates(), resolve);
    limit.lower = l.quantity("lower");
    limit.upper = l.quantity("upper");
    if (!(limit.lower < limit.upper))
      l.fail("upper", "upper limit " + std::to_string(limit.upper) + " must exceed lower limit " + std::to_string(limit.lower));
    l.finish();
    robot.limits.push_back(limit);
  }
}

/// Every direction of q̇ must move some inertia: the linkage (through T) or a rotor. Otherwise
/// D = Tᵀ M T + Σ J c cᵀ is singular.
void check_inertia_reaches_every_coordinate(TableReader& root, const RobotDescription& robot) {
  const int n = robot.num_coordinates();
  Eigen::MatrixXd moved(robot.transmission.rows() + static_cast<int>(robot.rotors.size()), n);
  moved.topRows(robot.transmission.rows()) = robot.transmission;
  for (size_t k = 0; k < robot.rotors.size(); ++k)
    moved.row(robot.transmission.rows() + static_cast<int>(k)) = robot.rotors[k].angle.coefficients.transpose();
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(moved);
  if (lu.rank() < n) {
    const Eigen::MatrixXd kernel = lu.kernel();
    Eigen::VectorXd direction = kernel.col(0);
    direction /= direction.cwiseAbs().maxCoeff();
    root.fail("transmission", "the transmission is not invertible where it must be: the motion (" +
                                  describe_direction(direction, robot.coordinates) +
                                  ") moves neither the linkage nor any rotor, so the mass matrix would be singular");
  }
}

}  // namespace

RobotDescription parse_robot_file(const std::string& path) {
  const toml::table document = detail::parse_toml_file(path);
  RobotDescription robot;
  robot.file = path;
  ParseContext context{path, &robot.provenance, &robot.parameters};
  TableReader root(document, "", context);

  TableReader header = root.table("robot");
  robot.name = header.string("name");
  header.optional_string("description");
  robot.gravity = header.quantity_vector("gravity", 3);
  header.finish();

  read_switches(root, robot);
  context.parameters = nullptr;  // parameters are plain numbers, not expressions of each other
  read_parameters(root, robot);
  context.parameters = &robot.parameters;
  read_coordinates(root, robot);
  read_bodies(root, robot);
  read_points(root, robot);
  build_linkage_coordinates(robot);
  read_transmission(root, robot);
  read_rotors(root, robot);
  read_actuators(root, robot);
  read_springs(root, robot);
  read_friction(root, robot);
  read_boom(root, robot);
  read_limits(root, robot);
  if (const toml::node* hybrid = root.get("hybrid"); hybrid && !hybrid->is_table())
    root.fail("hybrid", "expected a table, got " + detail::describe_type(*hybrid));
  root.finish();
  check_inertia_reaches_every_coordinate(root, robot);
  return robot;
}

}  // namespace gait::robot
