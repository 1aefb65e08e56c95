#include "gait_table_hdf5.hpp"

#include "gait/errors.hpp"
#include "gait/io/atomic_file.hpp"
#include "gait/io/hdf5.hpp"

namespace gait::io {

namespace detail {

namespace {

using h5::Id;
using h5::Place;

std::vector<std::string> velocity_units(const std::vector<std::string>& units) {
  std::vector<std::string> result;
  for (const auto& unit : units) result.push_back(unit.empty() ? "1/s" : unit + "/s");
  return result;
}

// ------------------------------------------------------------------------------------------
// Writing

/// A time-series or labelled-column dataset: `column_names`, per-column `units`, and `unit`.
void write_columns(const h5::Writer& w, const Place& parent, const std::string& name, const Eigen::MatrixXd& m,
                   const std::vector<std::string>& columns, const std::vector<std::string>& units) {
  Id dataset = w.matrix(parent, name, m);
  const Place at{dataset.get(), parent.child(name)};
  w.attr_strings(at, "column_names", columns);
  w.attr_strings(at, "units", units);
  w.attr_string(at, "unit", h5::common_unit(units));
}

void write_named_vector(const h5::Writer& w, const Place& parent, const std::string& name, const NamedVector& v,
                        bool even_if_empty = false) {
  if (v.empty() && !even_if_empty) return;
  Id dataset = w.vector(parent, name, v.values);
  const Place at{dataset.get(), parent.child(name)};
  w.attr_strings(at, "names", v.names);
  w.attr_strings(at, "units", v.units);
  w.attr_string(at, "unit", h5::common_unit(v.units));
}

void write_eigenvalues(const h5::Writer& w, const Place& parent, const std::string& name,
                       const Eigen::VectorXcd& values) {
  if (values.size() == 0) return;
  Id dataset = w.complex_vector(parent, name, values);
  const Place at{dataset.get(), parent.child(name)};
  w.attr_strings(at, "column_names", {"re", "im"});
  w.attr_string(at, "unit", "1");
}

void write_square(const h5::Writer& w, const Place& parent, const std::string& name, const Eigen::MatrixXd& m,
                  const std::vector<std::string>& row_names, const std::vector<std::string>& column_names) {
  if (m.size() == 0) return;
  Id dataset = w.matrix(parent, name, m);
  const Place at{dataset.get(), parent.child(name)};
  w.attr_strings(at, "row_names", row_names);
  w.attr_strings(at, "column_names", column_names);
}

void write_identity(const h5::Writer& w, const Place& root, const Identity& identity) {
  {
    Id group = w.create_group(root, "robot");
    const Place at{group.get(), root.child("robot")};
    w.attr_string(at, "name", identity.robot_name);
    w.text(at, "file_text", identity.robot_file_text);
  }
  Id group = w.create_group(root, "problem");
  const Place at{group.get(), root.child("problem")};
  w.attr_string(at, "name", identity.problem_name);
  w.text(at, "file_text", identity.problem_file_text);
}

void write_layout(const h5::Writer& w, const Place& root, const Layout& layout) {
  Id group = w.create_group(root, "layout");
  const Place at{group.get(), root.child("layout")};
  w.attr_strings(at, "coordinate_names", layout.coordinate_names);
  w.attr_strings(at, "coordinate_units", layout.coordinate_units);
  w.attr_strings(at, "input_names", layout.input_names);
  w.attr_strings(at, "input_units", layout.input_units);
  w.attr_strings(at, "ground_force_names", layout.ground_force_names);
  w.attr_strings(at, "ground_force_units", layout.ground_force_units);
  w.attr_strings(at, "stick_point_names", layout.stick_point_names);
  std::vector<std::string> from, to, groups;
  for (const auto& link : layout.stick_links) {
    from.push_back(link.from);
    to.push_back(link.to);
    groups.push_back(link.group);
  }
  w.attr_strings(at, "stick_link_from", from);
  w.attr_strings(at, "stick_link_to", to);
  w.attr_strings(at, "stick_link_groups", groups);
}

void write_domains(const h5::Writer& w, const Place& root, const GaitTable& table) {
  Id domains = w.create_group(root, "domains");
  const Place domains_at{domains.get(), root.child("domains")};
  std::vector<std::string> order;
  for (const auto& domain : table.domains) order.push_back(domain.name);
  w.attr_strings(domains_at, "order", order);
  for (const auto& domain : table.domains) {
    Id group = w.create_group(domains_at, domain.name);
    const Place at{group.get(), domains_at.child(domain.name)};
    w.attr_double(at, "theta_plus", domain.theta_plus);
    w.attr_double(at, "theta_minus", domain.theta_minus);
    w.attr_int(at, "degree", domain.degree());
    w.attr_double(at, "phase_offset", domain.phase.offset);
    w.attr_string(at, "phase_unit", domain.phase.unit);
    {
      Id alpha = w.matrix(at, "alpha", domain.alpha);
      const Place alpha_at{alpha.get(), at.child("alpha")};
      w.attr_strings(alpha_at, "output_names", domain.output_names);
      w.attr_strings(alpha_at, "units", domain.output_units);
      w.attr_string(alpha_at, "unit", h5::common_unit(domain.output_units));
    }
    {
      Id c = w.vector(at, "phase_coefficients", domain.phase.coefficients);
      const Place c_at{c.get(), at.child("phase_coefficients")};
      w.attr_strings(c_at, "coordinate_names", table.layout.coordinate_names);
    }
    if (domain.subphases.empty()) continue;
    Id subphases = w.create_group(at, "subphases");
    const Place subphases_at{subphases.get(), at.child("subphases")};
    std::vector<std::string> sub_order;
    for (const auto& sub : domain.subphases) sub_order.push_back(sub.name);
    w.attr_strings(subphases_at, "order", sub_order);
    for (const auto& sub : domain.subphases) {
      Id sub_group = w.create_group(subphases_at, sub.name);
      const Place sub_at{sub_group.get(), subphases_at.child(sub.name)};
      w.attr_double(sub_at, "theta_begin", sub.theta_begin);
      w.attr_double(sub_at, "theta_end", sub.theta_end);
      write_named_vector(w, sub_at, "parameters", sub.parameters);
    }
  }
}

void write_limits(const h5::Writer& w, const Place& root, const Limits& limits) {
  if (limits.empty()) return;
  Id group = w.create_group(root, "limits");
  const Place at{group.get(), root.child("limits")};
  w.attr_strings(at, "names", limits.names);
  w.attr_strings(at, "units", limits.units);
  w.vector(at, "lower", limits.lower);
  w.vector(at, "upper", limits.upper);
}

void write_poincare(const h5::Writer& w, const Place& parent, const std::string& name, const PoincareAnalysis& map) {
  Id group = w.create_group(parent, name);
  const Place at{group.get(), parent.child(name)};
  w.attr_strings(at, "state_names", map.state_names);
  w.attr_double(at, "spectral_radius", map.spectral_radius);
  write_square(w, at, "jacobian", map.jacobian, map.state_names, map.state_names);
  write_square(w, at, "jacobian_fd", map.jacobian_fd, map.state_names, map.state_names);
  write_eigenvalues(w, at, "eigenvalues", map.eigenvalues);
}

void write_stability(const h5::Writer& w, const Place& root, const GaitTable& table) {
  if (!table.fixed_point && !table.restricted_map && !table.full_order_map) return;
  Id group = w.create_group(root, "stability");
  const Place at{group.get(), root.child("stability")};
  if (table.fixed_point) {
    const FixedPoint& fp = *table.fixed_point;
    Id fp_group = w.create_group(at, "fixed_point");
    const Place fp_at{fp_group.get(), at.child("fixed_point")};
    w.attr_string(fp_at, "section", fp.section);
    write_named_vector(w, fp_at, "state", NamedVector{fp.state_names, fp.state, fp.state_units}, true);
  }
  if (table.restricted_map) write_poincare(w, at, "restricted", *table.restricted_map);
  if (table.full_order_map) write_poincare(w, at, "full_order", *table.full_order_map);
}

void write_lqr(const h5::Writer& w, const Place& root, const LqrDesign& lqr) {
  Id group = w.create_group(root, "lqr");
  const Place at{group.get(), root.child("lqr")};
  w.attr_strings(at, "state_names", lqr.state_names);
  w.attr_strings(at, "parameter_names", lqr.parameter_names);
  w.attr_double(at, "spectral_radius", lqr.spectral_radius);
  w.attr_double(at, "riccati_residual", lqr.riccati_residual);
  w.attr_string(at, "convention", "beta[k] = K dx[k]; dx[k+1] = A dx[k] + B beta[k]");
  const auto write_matrix = [&](const std::string& name, const Eigen::MatrixXd& m,
                                const std::vector<std::string>& rows, const std::vector<std::string>& cols) {
    Id dataset = w.matrix(at, name, m);
    const Place m_at{dataset.get(), at.child(name)};
    w.attr_strings(m_at, "row_names", rows);
    w.attr_strings(m_at, "column_names", cols);
  };
  write_matrix("K", lqr.gain, lqr.parameter_names, lqr.state_names);
  write_matrix("Q", lqr.Q, lqr.state_names, lqr.state_names);
  write_matrix("R", lqr.R, lqr.parameter_names, lqr.parameter_names);
  if (lqr.A.size() != 0) write_matrix("A", lqr.A, lqr.state_names, lqr.state_names);
  if (lqr.B.size() != 0) write_matrix("B", lqr.B, lqr.state_names, lqr.parameter_names);
  write_eigenvalues(w, at, "closed_loop_eigenvalues", lqr.closed_loop_eigenvalues);
}

void write_solver(const h5::Writer& w, const Place& root, const SolverStats& solver) {
  Id group = w.create_group(root, "solver");
  const Place at{group.get(), root.child("solver")};
  w.attr_string(at, "name", solver.name);
  w.attr_string(at, "status", solver.status);
  w.attr_int(at, "iterations", solver.iterations);
  w.attr_int(at, "function_evaluations", solver.function_evaluations);
  w.attr_int(at, "gradient_evaluations", solver.gradient_evaluations);
  w.attr_double(at, "wall_time", solver.wall_time);
  w.attr_double(at, "objective", solver.objective);
  w.attr_double(at, "constraint_violation", solver.constraint_violation);
}

void write_trajectories(const h5::Writer& w, const Place& root, const GaitTable& table) {
  if (table.trajectories.empty()) return;
  const Layout& layout = table.layout;
  Id group = w.create_group(root, "trajectories");
  const Place at{group.get(), root.child("trajectories")};
  std::vector<std::string> order;
  for (const auto& segment : table.trajectories) order.push_back(segment.name);
  w.attr_strings(at, "order", order);
  std::vector<std::string> dq_names;
  for (const auto& name : layout.coordinate_names) dq_names.push_back("d" + name);
  for (const auto& segment : table.trajectories) {
    Id seg_group = w.create_group(at, segment.name);
    const Place seg{seg_group.get(), at.child(segment.name)};
    w.attr_string(seg, "domain", segment.domain);
    {
      Id t = w.vector(seg, "t", segment.t);
      const Place t_at{t.get(), seg.child("t")};
      w.attr_string(t_at, "unit", "s");
      w.attr_string(t_at, "description", "time since the start of the step");
    }
    write_columns(w, seg, "q", segment.q, layout.coordinate_names, layout.coordinate_units);
    write_columns(w, seg, "dq", segment.dq, dq_names, velocity_units(layout.coordinate_units));
    if (segment.u.size() != 0) write_columns(w, seg, "u", segment.u, layout.input_names, layout.input_units);
    if (segment.ground_force.size() != 0)
      write_columns(w, seg, "ground_force", segment.ground_force, layout.ground_force_names,
                    layout.ground_force_units);
    if (segment.y.size() != 0) {
      const Domain* domain = table.find_domain(segment.domain);
      write_columns(w, seg, "y", segment.y, domain->output_names, domain->output_units);
    }
    if (segment.stick_x.size() != 0) {
      const Eigen::Index samples = segment.stick_x.rows(), points = segment.stick_x.cols();
      std::vector<double> buffer(static_cast<std::size_t>(samples * points * 2));
      for (Eigen::Index i = 0; i < samples; ++i)
        for (Eigen::Index j = 0; j < points; ++j) {
          buffer[static_cast<std::size_t>((i * points + j) * 2)] = segment.stick_x(i, j);
          buffer[static_cast<std::size_t>((i * points + j) * 2 + 1)] = segment.stick_z(i, j);
        }
      Id stick = w.doubles(seg, "stick_points",
                           {static_cast<hsize_t>(samples), static_cast<hsize_t>(points), 2}, buffer.data());
      const Place stick_at{stick.get(), seg.child("stick_points")};
      w.attr_strings(stick_at, "point_names", layout.stick_point_names);
      w.attr_strings(stick_at, "component_names", {"x", "z"});
      w.attr_string(stick_at, "unit", "m");
    }
  }
}

// ------------------------------------------------------------------------------------------
// Reading

NamedVector read_named_vector(const h5::Reader& r, const Place& parent, const std::string& name) {
  NamedVector v;
  if (!r.has_link(parent, name)) return v;
  Id dataset = r.open_dataset(parent, name);
  const Place at{dataset.get(), parent.child(name)};
  v.values = r.vector(at);
  v.names = r.attr_strings(at, "names");
  v.units = r.attr_strings(at, "units");
  if (v.names.size() != static_cast<std::size_t>(v.values.size()) ||
      v.units.size() != static_cast<std::size_t>(v.values.size()))
    r.fail(at.path, "attributes 'names' and 'units' must have one entry per value");
  return v;
}

/// A column dataset with its column names checked against the expected ones.
Eigen::MatrixXd read_columns(const h5::Reader& r, const Place& parent, const std::string& name,
                             const std::vector<std::string>& expected_columns) {
  Id dataset = r.open_dataset(parent, name);
  const Place at{dataset.get(), parent.child(name)};
  Eigen::MatrixXd m = r.matrix(at);
  if (r.has_attr(at, "column_names") && r.attr_strings(at, "column_names") != expected_columns)
    r.fail(at.path, "attribute 'column_names' does not match the layout");
  return m;
}

Eigen::MatrixXd read_optional_matrix(const h5::Reader& r, const Place& parent, const std::string& name) {
  if (!r.has_link(parent, name)) return {};
  Id dataset = r.open_dataset(parent, name);
  return r.matrix(Place{dataset.get(), parent.child(name)});
}

Eigen::VectorXcd read_optional_eigenvalues(const h5::Reader& r, const Place& parent, const std::string& name) {
  if (!r.has_link(parent, name)) return {};
  Id dataset = r.open_dataset(parent, name);
  return r.complex_vector(Place{dataset.get(), parent.child(name)});
}

Eigen::MatrixXd read_matrix(const h5::Reader& r, const Place& parent, const std::string& name) {
  Id dataset = r.open_dataset(parent, name);
  return r.matrix(Place{dataset.get(), parent.child(name)});
}

Eigen::VectorXd read_vector(const h5::Reader& r, const Place& parent, const std::string& name) {
  Id dataset = r.open_dataset(parent, name);
  return r.vector(Place{dataset.get(), parent.child(name)});
}

std::string read_text(const h5::Reader& r, const Place& parent, const std::string& name) {
  Id dataset = r.open_dataset(parent, name);
  return r.text(Place{dataset.get(), parent.child(name)});
}

Identity read_identity(const h5::Reader& r, const Place& root) {
  Identity identity;
  identity.toolkit_version = r.attr_string(root, "toolkit_version");
  identity.created = r.attr_string(root, "created");
  {
    Id group = r.open_group(root, "robot");
    const Place at{group.get(), root.child("robot")};
    identity.robot_name = r.attr_string(at, "name");
    identity.robot_file_text = read_text(r, at, "file_text");
  }
  Id group = r.open_group(root, "problem");
  const Place at{group.get(), root.child("problem")};
  identity.problem_name = r.attr_string(at, "name");
  identity.problem_file_text = read_text(r, at, "file_text");
  return identity;
}

Layout read_layout(const h5::Reader& r, const Place& root) {
  Layout layout;
  Id group = r.open_group(root, "layout");
  const Place at{group.get(), root.child("layout")};
  layout.coordinate_names = r.attr_strings(at, "coordinate_names");
  layout.coordinate_units = r.attr_strings(at, "coordinate_units");
  layout.input_names = r.attr_strings(at, "input_names");
  layout.input_units = r.attr_strings(at, "input_units");
  layout.ground_force_names = r.attr_strings(at, "ground_force_names");
  layout.ground_force_units = r.attr_strings(at, "ground_force_units");
  layout.stick_point_names = r.attr_strings(at, "stick_point_names");
  const auto from = r.attr_strings(at, "stick_link_from");
  const auto to = r.attr_strings(at, "stick_link_to");
  const auto groups = r.attr_strings(at, "stick_link_groups");
  if (to.size() != from.size() || groups.size() != from.size())
    r.fail(at.path, "stick_link_from, stick_link_to and stick_link_groups differ in length");
  for (std::size_t i = 0; i < from.size(); ++i) layout.stick_links.push_back({from[i], to[i], groups[i]});
  return layout;
}

std::vector<Domain> read_domains(const h5::Reader& r, const Place& root, const Layout& layout) {
  std::vector<Domain> domains;
  Id group = r.open_group(root, "domains");
  const Place domains_at{group.get(), root.child("domains")};
  for (const auto& name : r.attr_strings(domains_at, "order")) {
    Domain domain;
    domain.name = name;
    Id domain_group = r.open_group(domains_at, name);
    const Place at{domain_group.get(), domains_at.child(name)};
    domain.theta_plus = r.attr_double(at, "theta_plus");
    domain.theta_minus = r.attr_double(at, "theta_minus");
    domain.phase.offset = r.attr_double(at, "phase_offset");
    domain.phase.unit = r.attr_string(at, "phase_unit");
    {
      Id alpha = r.open_dataset(at, "alpha");
      const Place alpha_at{alpha.get(), at.child("alpha")};
      domain.alpha = r.matrix(alpha_at);
      domain.output_names = r.attr_strings(alpha_at, "output_names");
      domain.output_units = r.attr_strings(alpha_at, "units");
    }
    if (r.attr_int(at, "degree") != domain.degree())
      r.fail(at.path, "attribute 'degree' does not match the columns of alpha (degree + 1)");
    {
      Id c = r.open_dataset(at, "phase_coefficients");
      const Place c_at{c.get(), at.child("phase_coefficients")};
      domain.phase.coefficients = r.vector(c_at);
      if (r.has_attr(c_at, "coordinate_names") && r.attr_strings(c_at, "coordinate_names") != layout.coordinate_names)
        r.fail(c_at.path, "attribute 'coordinate_names' does not match /layout coordinate_names");
    }
    if (r.has_link(at, "subphases")) {
      Id subphases = r.open_group(at, "subphases");
      const Place subphases_at{subphases.get(), at.child("subphases")};
      for (const auto& sub_name : r.attr_strings(subphases_at, "order")) {
        Subphase sub;
        sub.name = sub_name;
        Id sub_group = r.open_group(subphases_at, sub_name);
        const Place sub_at{sub_group.get(), subphases_at.child(sub_name)};
        sub.theta_begin = r.attr_double(sub_at, "theta_begin");
        sub.theta_end = r.attr_double(sub_at, "theta_end");
        sub.parameters = read_named_vector(r, sub_at, "parameters");
        domain.subphases.push_back(std::move(sub));
      }
    }
    domains.push_back(std::move(domain));
  }
  return domains;
}

PoincareAnalysis read_poincare(const h5::Reader& r, const Place& parent, const std::string& name) {
  PoincareAnalysis map;
  Id group = r.open_group(parent, name);
  const Place at{group.get(), parent.child(name)};
  map.state_names = r.attr_strings(at, "state_names");
  map.spectral_radius = r.attr_double(at, "spectral_radius");
  map.jacobian = read_optional_matrix(r, at, "jacobian");
  map.jacobian_fd = read_optional_matrix(r, at, "jacobian_fd");
  map.eigenvalues = read_optional_eigenvalues(r, at, "eigenvalues");
  return map;
}

void read_stability(const h5::Reader& r, const Place& root, GaitTable& table) {
  if (!r.has_link(root, "stability")) return;
  Id group = r.open_group(root, "stability");
  const Place at{group.get(), root.child("stability")};
  if (r.has_link(at, "fixed_point")) {
    Id fp_group = r.open_group(at, "fixed_point");
    const Place fp_at{fp_group.get(), at.child("fixed_point")};
    FixedPoint fp;
    fp.section = r.attr_string(fp_at, "section");
    if (!r.has_link(fp_at, "state")) r.fail(fp_at.child("state"), "missing dataset");
    const NamedVector state = read_named_vector(r, fp_at, "state");
    fp.state_names = state.names;
    fp.state = state.values;
    fp.state_units = state.units;
    table.fixed_point = std::move(fp);
  }
  if (r.has_link(at, "restricted")) table.restricted_map = read_poincare(r, at, "restricted");
  if (r.has_link(at, "full_order")) table.full_order_map = read_poincare(r, at, "full_order");
}

LqrDesign read_lqr(const h5::Reader& r, const Place& root) {
  LqrDesign lqr;
  Id group = r.open_group(root, "lqr");
  const Place at{group.get(), root.child("lqr")};
  lqr.state_names = r.attr_strings(at, "state_names");
  lqr.parameter_names = r.attr_strings(at, "parameter_names");
  lqr.spectral_radius = r.attr_double(at, "spectral_radius");
  lqr.riccati_residual = r.attr_double(at, "riccati_residual");
  lqr.gain = read_matrix(r, at, "K");
  lqr.Q = read_matrix(r, at, "Q");
  lqr.R = read_matrix(r, at, "R");
  lqr.A = read_optional_matrix(r, at, "A");
  lqr.B = read_optional_matrix(r, at, "B");
  lqr.closed_loop_eigenvalues = read_optional_eigenvalues(r, at, "closed_loop_eigenvalues");
  return lqr;
}

SolverStats read_solver(const h5::Reader& r, const Place& root) {
  SolverStats solver;
  Id group = r.open_group(root, "solver");
  const Place at{group.get(), root.child("solver")};
  solver.name = r.attr_string(at, "name");
  solver.status = r.attr_string(at, "status");
  solver.iterations = r.attr_int(at, "iterations");
  solver.function_evaluations = r.attr_int(at, "function_evaluations");
  solver.gradient_evaluations = r.attr_int(at, "gradient_evaluations");
  solver.wall_time = r.attr_double(at, "wall_time");
  solver.objective = r.attr_double(at, "objective");
  solver.constraint_violation = r.attr_double(at, "constraint_violation");
  return solver;
}

std::vector<TrajectorySegment> read_trajectories(const h5::Reader& r, const Place& root, const GaitTable& table) {
  std::vector<TrajectorySegment> segments;
  if (!r.has_link(root, "trajectories")) return segments;
  const Layout& layout = table.layout;
  Id group = r.open_group(root, "trajectories");
  const Place at{group.get(), root.child("trajectories")};
  std::vector<std::string> dq_names;
  for (const auto& name : layout.coordinate_names) dq_names.push_back("d" + name);
  for (const auto& name : r.attr_strings(at, "order")) {
    TrajectorySegment segment;
    segment.name = name;
    Id seg_group = r.open_group(at, name);
    const Place seg{seg_group.get(), at.child(name)};
    segment.domain = r.attr_string(seg, "domain");
    const Domain* domain = table.find_domain(segment.domain);
    if (!domain) r.fail(seg.path, "attribute 'domain' names unknown domain '" + segment.domain + "'");
    segment.t = read_vector(r, seg, "t");
    segment.q = read_columns(r, seg, "q", layout.coordinate_names);
    segment.dq = read_columns(r, seg, "dq", dq_names);
    if (r.has_link(seg, "u")) segment.u = read_columns(r, seg, "u", layout.input_names);
    if (r.has_link(seg, "ground_force"))
      segment.ground_force = read_columns(r, seg, "ground_force", layout.ground_force_names);
    if (r.has_link(seg, "y")) segment.y = read_columns(r, seg, "y", domain->output_names);
    if (r.has_link(seg, "stick_points")) {
      Id stick = r.open_dataset(seg, "stick_points");
      const Place stick_at{stick.get(), seg.child("stick_points")};
      const h5::Reader::Array array = r.doubles(stick_at);
      if (array.dims.size() != 3 || array.dims[2] != 2)
        r.fail(stick_at.path, "expected a [samples, points, 2] dataset");
      const auto samples = static_cast<Eigen::Index>(array.dims[0]);
      const auto points = static_cast<Eigen::Index>(array.dims[1]);
      segment.stick_x.resize(samples, points);
      segment.stick_z.resize(samples, points);
      for (Eigen::Index i = 0; i < samples; ++i)
        for (Eigen::Index j = 0; j < points; ++j) {
          segment.stick_x(i, j) = array.data[static_cast<std::size_t>((i * points + j) * 2)];
          segment.stick_z(i, j) = array.data[static_cast<std::size_t>((i * points + j) * 2 + 1)];
        }
    }
    segments.push_back(std::move(segment));
  }
  return segments;
}

}  // namespace

void check_schema(const h5::Reader& r, const h5::Place& root, const std::string& schema, long long newest_version) {
  if (!r.has_attr(root, "schema"))
    r.fail(root.path, "missing attribute 'schema' (expected \"" + schema + "\"): not a gait file");
  const std::string found = r.attr_string(root, "schema");
  if (found != schema) r.fail(root.path, "attribute 'schema' is \"" + found + "\", expected \"" + schema + "\"");
  const long long version = r.attr_int(root, "schema_version");
  if (version < 1 || version > newest_version)
    r.fail(root.path, "schema_version " + std::to_string(version) + " is not supported (this gait reads " +
                          schema + " versions 1 to " + std::to_string(newest_version) + ")");
}

void write_table_at(const h5::Writer& w, const h5::Place& root, const GaitTable& table) {
  w.attr_string(root, "schema", kGaitTableSchema);
  w.attr_int(root, "schema_version", kGaitTableSchemaVersion);
  w.attr_string(root, "toolkit_version", table.identity.toolkit_version);
  w.attr_string(root, "created", table.identity.created);
  w.attr_string(root, "storage_order",
                "row-major (C order): a dataset [rows, cols] holds element (i, j) at index [i][j]; "
                "MATLAB h5read shows it transposed");
  write_identity(w, root, table.identity);
  write_layout(w, root, table.layout);
  write_domains(w, root, table);
  write_named_vector(w, root, "parameters", table.parameters);
  write_named_vector(w, root, "event_parameters", table.event_parameters);
  write_named_vector(w, root, "metrics", table.metrics);
  write_limits(w, root, table.limits);
  write_stability(w, root, table);
  if (table.lqr) write_lqr(w, root, *table.lqr);
  if (table.solver) write_solver(w, root, *table.solver);
  write_trajectories(w, root, table);
}

GaitTable read_table_at(const h5::Reader& r, const h5::Place& root) {
  check_schema(r, root, kGaitTableSchema, kGaitTableSchemaVersion);
  GaitTable table;
  table.identity = read_identity(r, root);
  table.layout = read_layout(r, root);
  table.domains = read_domains(r, root, table.layout);
  table.parameters = read_named_vector(r, root, "parameters");
  table.event_parameters = read_named_vector(r, root, "event_parameters");
  table.metrics = read_named_vector(r, root, "metrics");
  if (r.has_link(root, "limits")) {
    Id group = r.open_group(root, "limits");
    const Place at{group.get(), root.child("limits")};
    table.limits.names = r.attr_strings(at, "names");
    table.limits.units = r.attr_strings(at, "units");
    table.limits.lower = read_vector(r, at, "lower");
    table.limits.upper = read_vector(r, at, "upper");
  }
  read_stability(r, root, table);
  if (r.has_link(root, "lqr")) table.lqr = read_lqr(r, root);
  if (r.has_link(root, "solver")) table.solver = read_solver(r, root);
  table.trajectories = read_trajectories(r, root, table);
  validate(table, r.label() + ": " + root.path);
  return table;
}

std::string quoted(const std::filesystem::path& path) {
  std::string text(1, '\'');
  text += path.string();
  text += '\'';
  return text;
}


}  // namespace detail

void write_gait_table(const GaitTable& table, const std::filesystem::path& path) {
  const std::string label = detail::quoted(path);
  validate(table, "gait table for " + label);
  std::string image;
  {
    const h5::ErrorSilencer silence;
    const h5::Writer writer(label);
    h5::MemoryFile file(writer, path.string());
    detail::write_table_at(writer, h5::Place{file.id(), "/"}, table);
    image = file.finish();
  }
  write_text_atomically(path, image);
}

GaitTable read_gait_table(const std::filesystem::path& path) {
  const h5::ErrorSilencer silence;
  const h5::Reader reader(detail::quoted(path));
  h5::Id file = reader.open_file(path);
  return detail::read_table_at(reader, h5::Place{file.get(), "/"});
}

}  // namespace gait::io
