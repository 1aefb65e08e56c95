// Reading the [hybrid] table of a robot file (docs/hybrid-model.md) and the double instantiation
// of the hybrid algorithms.
#include "gait/hybrid/hybrid_model.hpp"

#include <cmath>
#include <set>
#include <sstream>

#include "../robot/toml_reader.hpp"
#include "gait/errors.hpp"

namespace gait::hybrid {

HybridModel::HybridModel(std::shared_ptr<const robot::Robot> robot, std::vector<Domain> domains, std::vector<Reset> resets,
                         std::vector<Relabelling> relabellings, int initial_domain, double baumgarte_alpha,
                         double baumgarte_beta)
    : robot_(std::move(robot)),
      domains_(std::move(domains)),
      resets_(std::move(resets)),
      relabellings_(std::move(relabellings)),
      initial_domain_(initial_domain),
      baumgarte_alpha_(baumgarte_alpha),
      baumgarte_beta_(baumgarte_beta) {
  if (!robot_) throw std::invalid_argument("HybridModel: no robot");
  if (domains_.empty()) throw std::invalid_argument("HybridModel: no domain");
  if (initial_domain_ < 0 || initial_domain_ >= static_cast<int>(domains_.size()))
    throw std::invalid_argument("HybridModel: initial domain out of range");
  const int n = robot_->num_coordinates();
  for (const Domain& d : domains_) {
    if (d.input_matrix.rows() != n || d.input_matrix.cols() != d.num_inputs())
      throw std::invalid_argument("HybridModel: domain '" + d.name + "' input matrix has the wrong size");
    for (const Guard& g : d.guards) {
      if (g.next_domain < 0 || g.next_domain >= static_cast<int>(domains_.size()))
        throw std::invalid_argument("HybridModel: guard '" + g.name + "' leads to no domain");
      if (g.reset >= static_cast<int>(resets_.size()))
        throw std::invalid_argument("HybridModel: guard '" + g.name + "' has an unknown reset");
      if (g.kind == GuardKind::constraint_force && (g.constraint < 0 || g.constraint >= d.num_constraints()))
        throw std::invalid_argument("HybridModel: guard '" + g.name + "' watches no constraint row");
    }
  }
  for (const Reset& r : resets_)
    if (r.relabelling >= static_cast<int>(relabellings_.size()))
      throw std::invalid_argument("HybridModel: reset '" + r.name + "' has an unknown relabelling");
}

const Domain& HybridModel::domain(int index) const {
  if (index < 0 || index >= static_cast<int>(domains_.size()))
    throw std::invalid_argument("HybridModel::domain: index " + std::to_string(index) + " out of range");
  return domains_[static_cast<size_t>(index)];
}

const Reset& HybridModel::reset(int index) const {
  if (index < 0 || index >= static_cast<int>(resets_.size()))
    throw std::invalid_argument("HybridModel::reset: index " + std::to_string(index) + " out of range");
  return resets_[static_cast<size_t>(index)];
}

int HybridModel::domain_index(const std::string& name) const {
  for (size_t i = 0; i < domains_.size(); ++i)
    if (domains_[i].name == name) return static_cast<int>(i);
  return -1;
}

int HybridModel::reset_index(const std::string& name) const {
  for (size_t i = 0; i < resets_.size(); ++i)
    if (resets_[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {

using robot::detail::TableReader;

int parse_axis(TableReader& t, std::string_view key, const std::string& axis) {
  if (axis == "x") return 0;
  if (axis == "y") return 1;
  if (axis == "z") return 2;
  t.fail(key, "axis must be \"x\", \"y\" or \"z\", got \"" + axis + "\"");
}


int require_coordinate(TableReader& t, std::string_view key, const robot::RobotDescription& robot, const std::string& name) {
  const int index = robot.coordinate_index(name);
  if (index < 0) t.fail(key, "unknown coordinate '" + name + "'");
  return index;
}

int require_point(TableReader& t, std::string_view key, const robot::RobotDescription& robot, const std::string& name) {
  const int index = robot.point_index(name);
  if (index < 0) t.fail(key, "unknown point '" + name + "'");
  return index;
}

/// Constraint rows from `{ point = "...", axes = [...], reference = { z = 0.0 } }` or
/// `{ coordinate = "...", value = ... }`; impulsive rows (impact) take no reference or value.
std::vector<Constraint> read_constraint_rows(TableReader& c, const robot::RobotDescription& robot, bool impulsive) {
  std::vector<Constraint> rows;
  const bool is_point = c.has("point"), is_coordinate = c.has("coordinate");
  if (is_point == is_coordinate) c.fail_here("a constraint names exactly one of 'point' or 'coordinate'");
  if (is_point) {
    const std::string point = c.string("point");
    const int index = require_point(c, "point", robot, point);
    std::optional<TableReader> reference;
    if (!impulsive) reference = c.optional_table("reference");
    for (const std::string& axis : c.string_list("axes")) {
      Constraint row;
      row.kind = Constraint::Kind::point;
      row.point = index;
      row.axis = parse_axis(c, "axes", axis);
      row.name = point + "." + axis;
      if (reference && reference->has(axis)) row.value = reference->number(axis);
      rows.push_back(row);
    }
    if (rows.empty()) c.fail("axes", "a point constraint holds at least one axis");
    if (reference) reference->finish();
  } else {
    const std::string coordinate = c.string("coordinate");
    Constraint row;
    row.kind = Constraint::Kind::coordinate;
    row.coordinate = require_coordinate(c, "coordinate", robot, coordinate);
    row.name = coordinate;
    if (!impulsive) row.value = c.number("value");
    rows.push_back(row);
  }
  c.finish();
  return rows;
}

std::vector<Constraint> read_constraint_list(TableReader& parent, std::string_view key,
                                             const robot::RobotDescription& robot, bool impulsive) {
  std::vector<Constraint> rows;
  for (TableReader& c : parent.tables(key, false)) {
    for (const Constraint& row : read_constraint_rows(c, robot, impulsive)) {
      for (const Constraint& other : rows)
        if (other.kind == row.kind && other.point == row.point && other.axis == row.axis &&
            other.coordinate == row.coordinate)
          c.fail_here("constraint row '" + row.name + "' appears twice");
      rows.push_back(row);
    }
  }
  return rows;
}

/// Configurations for checking a relabelling: deterministic, varied, away from symmetric poses.
Eigen::VectorXd probe_configuration(int n, int k) {
  Eigen::VectorXd q(n);
  for (int i = 0; i < n; ++i) q[i] = 0.4 * std::sin(1.3 * (i + 1) + 2.1 * k) + 0.1 * k;
  return q;
}

Relabelling read_relabelling(TableReader& t, const robot::Robot& robot, std::set<std::string>& seen) {
  const robot::RobotDescription& description = robot.description();
  const int n = description.num_coordinates();
  Relabelling relabelling;
  relabelling.name = t.string("name");
  if (!seen.insert(relabelling.name).second) t.fail("name", "duplicate relabelling name '" + relabelling.name + "'");
  relabelling.matrix = Eigen::MatrixXd::Identity(n, n);
  TableReader coordinates = t.table("coordinates");
  for (auto&& [key, node] : coordinates.raw()) {
    const std::string target(key.str());
    const int row = require_coordinate(coordinates, target, description, target);
    const std::string source_text = coordinates.string(target);
    const bool negated = !source_text.empty() && source_text[0] == '-';
    const std::string source = negated ? source_text.substr(1) : source_text;
    const int column = require_coordinate(coordinates, target, description, source);
    relabelling.matrix.row(row).setZero();
    relabelling.matrix(row, column) = negated ? -1.0 : 1.0;
  }
  // Each old coordinate must land somewhere exactly once.
  for (int j = 0; j < n; ++j) {
    if (relabelling.matrix.col(j).cwiseAbs().sum() != 1.0)
      coordinates.fail_here("not a signed permutation: coordinate '" + description.coordinates[j].name + "' is used " +
                            std::to_string(static_cast<int>(relabelling.matrix.col(j).cwiseAbs().sum())) +
                            " times as a source (each must be used once; unlisted coordinates map to themselves)");
  }
  relabelling.point_source.resize(description.points.size());
  for (size_t p = 0; p < description.points.size(); ++p) relabelling.point_source[p] = static_cast<int>(p);
  std::optional<TableReader> points = t.optional_table("points");
  if (points) {
    for (auto&& [key, node] : points->raw()) {
      const std::string target(key.str());
      const int p = require_point(*points, target, description, target);
      relabelling.point_source[static_cast<size_t>(p)] = require_point(*points, target, description, points->string(target));
    }
    std::vector<int> used(description.points.size(), 0);
    for (int source : relabelling.point_source) ++used[static_cast<size_t>(source)];
    for (size_t p = 0; p < used.size(); ++p)
      if (used[p] != 1)
        points->fail_here("the point renaming is not a permutation: point '" + description.points[p].name + "' is used " +
                          std::to_string(used[p]) + " times as a source");
  }
  t.finish();
  // Relabelling only renames: every renamed point must be where its old name was.
  robot::RobotData<double> data(robot);
  for (int k = 0; k < 3; ++k) {
    const Eigen::VectorXd q = probe_configuration(n, k);
    const Eigen::VectorXd q_new = relabelling.matrix * q;
    for (size_t p = 0; p < description.points.size(); ++p) {
      const int source = relabelling.point_source[p];
      const Eigen::Vector3d before = robot::point_position<double>(robot, data, q, source);
      const Eigen::Vector3d after = robot::point_position<double>(robot, data, q_new, static_cast<int>(p));
      const double distance = (after - before).norm();
      if (distance > 1e-9) {
        std::ostringstream reason;
        reason << "relabelling '" << relabelling.name << "' moves the robot: after it, point '" << description.points[p].name
               << "' is " << distance << " m from where point '" << description.points[static_cast<size_t>(source)].name
               << "' was (the coordinate permutation and the point renaming disagree, or the legs differ)";
        if (points) points->fail_here(reason.str());
        coordinates.fail_here(reason.str());
      }
    }
  }
  return relabelling;
}

void read_hold_linkage(TableReader& h, const robot::RobotDescription& robot, Reset& reset) {
  const int n = robot.num_coordinates();
  TableReader set = h.table("set");
  for (auto&& [key, node] : set.raw()) {
    const std::string name(key.str());
    reset.set_coordinates.push_back(require_coordinate(set, name, robot, name));
    reset.set_values.push_back(set.number(name));
  }
  if (reset.set_coordinates.empty()) set.fail_here("names no coordinate to set");
  for (const std::string& name : h.string_list("adjust")) {
    const int index = require_coordinate(h, "adjust", robot, name);
    for (int z : reset.set_coordinates)
      if (z == index) h.fail("adjust", "coordinate '" + name + "' is both set and adjusted");
    reset.adjust_coordinates.push_back(index);
  }
  h.finish();
  const Eigen::MatrixXd& T = robot.transmission;
  const auto nz = static_cast<Eigen::Index>(reset.set_coordinates.size());
  const auto na = static_cast<Eigen::Index>(reset.adjust_coordinates.size());
  Eigen::MatrixXd T_set(T.rows(), nz), T_adjust(T.rows(), na);
  for (Eigen::Index i = 0; i < nz; ++i) T_set.col(i) = T.col(reset.set_coordinates[static_cast<size_t>(i)]);
  for (Eigen::Index i = 0; i < na; ++i) T_adjust.col(i) = T.col(reset.adjust_coordinates[static_cast<size_t>(i)]);
  // Δq_adjust = −K Δq_set with T_adjust K = T_set exactly, so T Δq = 0: the linkage does not move.
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(na, nz);
  if (na > 0) {
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(T_adjust);
    if (qr.rank() < na) h.fail("adjust", "the adjusted coordinates move the linkage dependently (their columns of T are not independent)");
    K = qr.solve(T_set);
  }
  const double residual = (T_adjust * K - T_set).cwiseAbs().maxCoeff();
  if (residual > 1e-12 * (1.0 + T_set.cwiseAbs().maxCoeff()))
    h.fail_here("the transmission is not invertible where it must be: changing the set coordinates moves the linkage "
                "in a way the adjusted coordinates cannot undo (residual " + std::to_string(residual) + ")");
  // q⁺ = q + G (v − S q), G = E_set − E_adjust K, S selects the set coordinates.
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(n, nz), select = Eigen::MatrixXd::Zero(nz, n);
  Eigen::VectorXd values(nz);
  for (Eigen::Index i = 0; i < nz; ++i) {
    G(reset.set_coordinates[static_cast<size_t>(i)], i) = 1.0;
    select(i, reset.set_coordinates[static_cast<size_t>(i)]) = 1.0;
    values[i] = reset.set_values[static_cast<size_t>(i)];
  }
  for (Eigen::Index a = 0; a < na; ++a) G.row(reset.adjust_coordinates[static_cast<size_t>(a)]) -= K.row(a);
  reset.has_position_map = true;
  reset.position_matrix = Eigen::MatrixXd::Identity(n, n) - G * select;
  reset.position_offset = G * values;
}

Reset read_reset(TableReader& t, const robot::RobotDescription& robot, const std::vector<Relabelling>& relabellings,
                 std::set<std::string>& seen) {
  Reset reset;
  reset.name = t.string("name");
  if (!seen.insert(reset.name).second) t.fail("name", "duplicate reset name '" + reset.name + "'");
  if (auto hold = t.optional_table("hold_linkage")) read_hold_linkage(*hold, robot, reset);
  reset.impact = read_constraint_list(t, "impact", robot, true);
  if (auto relabel = t.optional_string("relabel")) {
    for (size_t i = 0; i < relabellings.size(); ++i)
      if (relabellings[i].name == *relabel) reset.relabelling = static_cast<int>(i);
    if (reset.relabelling < 0) t.fail("relabel", "unknown relabelling '" + *relabel + "'");
  }
  t.finish();
  return reset;
}

Guard read_guard(TableReader& t, const robot::RobotDescription& robot, const Domain& domain,
                 const std::vector<std::string>& domain_names, const std::vector<Reset>& resets) {
  Guard guard;
  guard.name = t.string("name");
  const std::string kind = t.string("kind");
  if (kind == "point_position") {
    guard.kind = GuardKind::point_position;
    guard.point = require_point(t, "point", robot, t.string("point"));
    guard.axis = parse_axis(t, "axis", t.string("axis"));
  } else if (kind == "coordinate_value") {
    guard.kind = GuardKind::coordinate_value;
    guard.coordinate = require_coordinate(t, "coordinate", robot, t.string("coordinate"));
  } else if (kind == "constraint_force") {
    guard.kind = GuardKind::constraint_force;
    std::string row_name;
    if (t.has("point")) {
      const std::string point = t.string("point");
      require_point(t, "point", robot, point);
      const std::string axis = t.string("axis");
      parse_axis(t, "axis", axis);
      row_name = point + "." + axis;
    } else if (t.has("coordinate")) {
      row_name = t.string("coordinate");
      require_coordinate(t, "coordinate", robot, row_name);
    } else {
      t.fail_here("a constraint_force guard names the constraint row by 'point' and 'axis', or by 'coordinate'");
    }
    for (int r = 0; r < domain.num_constraints(); ++r)
      if (domain.constraints[static_cast<size_t>(r)].name == row_name) guard.constraint = r;
    if (guard.constraint < 0)
      t.fail(t.has("point") ? "point" : "coordinate",
             "domain '" + domain.name + "' has no constraint row '" + row_name + "' whose force this guard could watch");
  } else {
    t.fail("kind", "unknown guard kind '" + kind + "' (expected point_position, constraint_force or coordinate_value)");
  }
  guard.threshold = t.number("threshold");
  const std::string direction = t.string("direction");
  if (direction == "falling") guard.direction = -1;
  else if (direction == "rising") guard.direction = 1;
  else if (direction == "either") guard.direction = 0;
  else t.fail("direction", "expected \"falling\", \"rising\" or \"either\", got \"" + direction + "\"");
  const std::string next = t.string("next");
  for (size_t i = 0; i < domain_names.size(); ++i)
    if (domain_names[i] == next) guard.next_domain = static_cast<int>(i);
  if (guard.next_domain < 0) t.fail("next", "unknown domain '" + next + "'");
  if (auto reset = t.optional_string("reset")) {
    for (size_t i = 0; i < resets.size(); ++i)
      if (resets[i].name == *reset) guard.reset = static_cast<int>(i);
    if (guard.reset < 0) t.fail("reset", "unknown reset '" + *reset + "'");
  }
  t.finish();
  return guard;
}

}  // namespace

HybridModel load_hybrid_model(const std::string& path) {
  auto robot = std::make_shared<const robot::Robot>(robot::load_robot(path));
  const robot::RobotDescription& description = robot->description();
  const toml::table document = robot::detail::parse_toml_file(path);
  robot::detail::ParseContext context{path, nullptr, &description.parameters};
  TableReader root(document, "", context);
  if (!root.has("hybrid")) root.fail_here("no [hybrid] table: the file describes no hybrid model (see docs/hybrid-model.md)");
  TableReader hybrid = root.table("hybrid");

  double alpha = 0.0, beta = 0.0;
  if (auto baumgarte = hybrid.optional_table("baumgarte")) {
    alpha = baumgarte->optional_number("alpha").value_or(0.0);
    beta = baumgarte->optional_number("beta").value_or(0.0);
    if (alpha < 0.0) baumgarte->fail("alpha", "must be ≥ 0");
    if (beta < 0.0) baumgarte->fail("beta", "must be ≥ 0");
    baumgarte->finish();
  }

  std::vector<Relabelling> relabellings;
  std::set<std::string> relabelling_names;
  for (TableReader& t : hybrid.tables("relabellings", false))
    relabellings.push_back(read_relabelling(t, *robot, relabelling_names));

  std::vector<Reset> resets;
  std::set<std::string> reset_names;
  for (TableReader& t : hybrid.tables("resets", false)) resets.push_back(read_reset(t, description, relabellings, reset_names));

  std::vector<TableReader> domain_tables = hybrid.tables("domains", true);
  if (domain_tables.empty()) hybrid.fail("domains", "at least one domain is needed");
  std::vector<std::string> domain_names;
  for (TableReader& t : domain_tables) {
    const std::string name = t.string("name");
    for (const std::string& other : domain_names)
      if (other == name) t.fail("name", "duplicate domain name '" + name + "'");
    domain_names.push_back(name);
  }
  std::vector<Domain> domains;
  for (TableReader& t : domain_tables) {
    Domain domain;
    domain.name = t.string("name");
    for (const std::string& input : t.string_list("inputs")) {
      int index = -1;
      for (int k = 0; k < robot->num_actuators(); ++k)
        if (description.actuators[static_cast<size_t>(k)].name == input) index = k;
      if (index < 0) t.fail("inputs", "unknown actuator '" + input + "'");
      for (int other : domain.inputs)
        if (other == index) t.fail("inputs", "actuator '" + input + "' listed twice");
      domain.inputs.push_back(index);
    }
    domain.input_matrix = Eigen::MatrixXd::Zero(robot->num_coordinates(), domain.num_inputs());
    for (int k = 0; k < domain.num_inputs(); ++k)
      domain.input_matrix.col(k) = robot->input_matrix().col(domain.inputs[static_cast<size_t>(k)]);
    domain.constraints = read_constraint_list(t, "constraints", description, false);
    for (TableReader& g : t.tables("guards", false)) domain.guards.push_back(read_guard(g, description, domain, domain_names, resets));
    t.finish();
    domains.push_back(std::move(domain));
  }

  const std::string initial = hybrid.string("initial_domain");
  int initial_domain = -1;
  for (size_t i = 0; i < domain_names.size(); ++i)
    if (domain_names[i] == initial) initial_domain = static_cast<int>(i);
  if (initial_domain < 0) hybrid.fail("initial_domain", "unknown domain '" + initial + "'");
  hybrid.finish();
  return HybridModel(robot, std::move(domains), std::move(resets), std::move(relabellings), initial_domain, alpha, beta);
}

template struct HybridData<double>;
template void constraint_kinematics<double>(const HybridModel&, const std::vector<Constraint>&, HybridData<double>&,
                                            const VectorX<double>&, const VectorX<double>&);
template void constrained_dynamics<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                           const VectorX<double>&);
template void constrained_dynamics<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                           const VectorX<double>&, const VectorX<double>&);
template void constrained_dynamics_and_rest<double>(const HybridModel&, int, HybridData<double>&,
                                                   const VectorX<double>&, const VectorX<double>&);
template void dynamics_residuals_with_rest<double>(
    const HybridModel&, int, HybridData<double>&, const VectorX<double>&, const VectorX<double>&, const VectorX<double>&,
    const Eigen::VectorXd&, const Eigen::VectorXd&, const VectorX<double>&, const Eigen::VectorXd&, const Eigen::VectorXd&,
    VectorX<double>&, VectorX<double>&, VectorX<double>&, VectorX<double>&);
template void dynamics_residual<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                        const VectorX<double>&, const VectorX<double>&, const Eigen::VectorXd&,
                                        const Eigen::VectorXd&, VectorX<double>&, VectorX<double>&);
template void guard_values<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                   const VectorX<double>&);
template VectorX<double> guard_values<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                              const VectorX<double>&, const VectorX<double>&);
template void apply_reset<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                  const VectorX<double>&, VectorX<double>&, VectorX<double>&);
template void relabel<double>(const HybridModel&, int, const VectorX<double>&, const VectorX<double>&, VectorX<double>&,
                              VectorX<double>&);

}  // namespace gait::hybrid
