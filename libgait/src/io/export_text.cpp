// CSV and JSON exports of a gait table, and the export dispatcher.
#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "gait/errors.hpp"
#include "gait/io/atomic_file.hpp"
#include "gait/io/export.hpp"

namespace gait::io {

ExportFormat parse_export_format(const std::string& name) {
  if (name == "csv") return ExportFormat::csv;
  if (name == "json") return ExportFormat::json;
  if (name == "c-header") return ExportFormat::c_header;
  throw ConfigError("unknown export format '" + name + "' (expected csv, json or c-header)");
}

namespace {

/// Shortest decimal text that parses back to exactly `value`.
std::string shortest(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + "\"";
}

/// Appends ",value" or, for a quantity the row does not have, "," alone.
void append_cell(std::string& row, bool present, double value) {
  row += ',';
  if (present) row += shortest(value);
}

std::string with_unit(const std::string& name, const std::string& unit) {
  return unit.empty() ? name : name + " [" + unit + "]";
}

}  // namespace

std::string trajectories_csv(const GaitTable& table) {
  validate(table, "gait table");
  if (table.trajectories.empty()) throw DataError("gait table has no trajectories to export as CSV");
  const Layout& layout = table.layout;
  const auto any = [&](auto member) {
    for (const auto& segment : table.trajectories)
      if ((segment.*member).size() != 0) return true;
    return false;
  };
  const bool has_u = any(&TrajectorySegment::u);
  const bool has_force = any(&TrajectorySegment::ground_force);
  const bool has_stick = any(&TrajectorySegment::stick_x);
  std::vector<std::string> outputs, output_units;
  for (const auto& domain : table.domains)
    for (std::size_t i = 0; i < domain.output_names.size(); ++i)
      if (std::find(outputs.begin(), outputs.end(), domain.output_names[i]) == outputs.end()) {
        outputs.push_back(domain.output_names[i]);
        output_units.push_back(domain.output_units[i]);
      }

  std::vector<std::string> header = {"segment", "domain", with_unit("t", "s")};
  for (std::size_t j = 0; j < layout.coordinate_names.size(); ++j)
    header.push_back(with_unit(layout.coordinate_names[j], layout.coordinate_units[j]));
  for (std::size_t j = 0; j < layout.coordinate_names.size(); ++j)
    header.push_back(with_unit("d" + layout.coordinate_names[j],
                               layout.coordinate_units[j].empty() ? "1/s" : layout.coordinate_units[j] + "/s"));
  if (has_u)
    for (std::size_t j = 0; j < layout.input_names.size(); ++j)
      header.push_back(with_unit(layout.input_names[j], layout.input_units[j]));
  if (has_force)
    for (std::size_t j = 0; j < layout.ground_force_names.size(); ++j)
      header.push_back(with_unit(layout.ground_force_names[j], layout.ground_force_units[j]));
  for (std::size_t j = 0; j < outputs.size(); ++j) header.push_back(with_unit("y_" + outputs[j], output_units[j]));
  if (has_stick)
    for (const auto& point : layout.stick_point_names) {
      header.push_back(with_unit(point + "_x", "m"));
      header.push_back(with_unit(point + "_z", "m"));
    }

  std::string csv;
  for (std::size_t j = 0; j < header.size(); ++j) {
    if (j > 0) csv += ',';
    csv += csv_field(header[j]);
  }
  csv += "\n";
  for (const auto& segment : table.trajectories) {
    const Domain* domain = table.find_domain(segment.domain);
    std::vector<int> output_column(outputs.size(), -1);
    for (std::size_t j = 0; j < outputs.size(); ++j)
      for (std::size_t k = 0; k < domain->output_names.size(); ++k)
        if (domain->output_names[k] == outputs[j]) output_column[j] = static_cast<int>(k);
    for (Eigen::Index i = 0; i < segment.sample_count(); ++i) {
      std::string row = csv_field(segment.name) + "," + csv_field(segment.domain) + "," + shortest(segment.t[i]);
      const auto cells = [&](const Eigen::MatrixXd& m, std::size_t count) {
        for (std::size_t j = 0; j < count; ++j)
          append_cell(row, m.size() != 0, m.size() != 0 ? m(i, static_cast<Eigen::Index>(j)) : 0.0);
      };
      cells(segment.q, layout.coordinate_names.size());
      cells(segment.dq, layout.coordinate_names.size());
      if (has_u) cells(segment.u, layout.input_names.size());
      if (has_force) cells(segment.ground_force, layout.ground_force_names.size());
      for (std::size_t j = 0; j < outputs.size(); ++j)
        append_cell(row, segment.y.size() != 0 && output_column[j] >= 0,
                    segment.y.size() != 0 && output_column[j] >= 0 ? segment.y(i, output_column[j]) : 0.0);
      if (has_stick)
        for (std::size_t p = 0; p < layout.stick_point_names.size(); ++p) {
          const bool present = segment.stick_x.size() != 0;
          const auto column = static_cast<Eigen::Index>(p);
          append_cell(row, present, present ? segment.stick_x(i, column) : 0.0);
          append_cell(row, present, present ? segment.stick_z(i, column) : 0.0);
        }
      csv += row + "\n";
    }
  }
  return csv;
}

namespace {

using nlohmann::json;

json number(double value) { return std::isfinite(value) ? json(value) : json(nullptr); }

json vector_json(const Eigen::VectorXd& v) {
  json array = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) array.push_back(number(v[i]));
  return array;
}

json matrix_json(const Eigen::MatrixXd& m) {
  json rows = json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(number(m(i, j)));
    rows.push_back(std::move(row));
  }
  return rows;
}

json complex_json(const Eigen::VectorXcd& v) {
  json array = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) array.push_back(json::array({number(v[i].real()), number(v[i].imag())}));
  return array;
}

json named_json(const NamedVector& v) {
  json array = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i)
    array.push_back({{"name", v.names[static_cast<std::size_t>(i)]},
                     {"value", number(v.values[i])},
                     {"unit", v.units[static_cast<std::size_t>(i)]}});
  return array;
}

json poincare_json(const PoincareAnalysis& map) {
  json out = {{"state_names", map.state_names},
              {"eigenvalues", complex_json(map.eigenvalues)},
              {"spectral_radius", number(map.spectral_radius)}};
  if (map.jacobian.size() != 0) out["jacobian"] = matrix_json(map.jacobian);
  if (map.jacobian_fd.size() != 0) out["jacobian_fd"] = matrix_json(map.jacobian_fd);
  return out;
}

}  // namespace

std::string gait_json(const GaitTable& table, const JsonOptions& options) {
  validate(table, "gait table");
  json root;
  root["schema"] = "gait-table-json";
  root["schema_version"] = 1;
  root["toolkit_version"] = table.identity.toolkit_version;
  root["created"] = table.identity.created;
  root["robot"] = {{"name", table.identity.robot_name}};
  root["problem"] = {{"name", table.identity.problem_name}};
  if (options.include_sources) {
    root["robot"]["file_text"] = table.identity.robot_file_text;
    root["problem"]["file_text"] = table.identity.problem_file_text;
  }
  const Layout& layout = table.layout;
  json links = json::array();
  for (const auto& link : layout.stick_links) links.push_back({{"from", link.from}, {"to", link.to}, {"group", link.group}});
  root["layout"] = {{"coordinate_names", layout.coordinate_names},
                    {"coordinate_units", layout.coordinate_units},
                    {"input_names", layout.input_names},
                    {"input_units", layout.input_units},
                    {"ground_force_names", layout.ground_force_names},
                    {"ground_force_units", layout.ground_force_units},
                    {"stick_point_names", layout.stick_point_names},
                    {"stick_links", links}};
  json domains = json::array();
  for (const auto& domain : table.domains) {
    json subphases = json::array();
    for (const auto& sub : domain.subphases)
      subphases.push_back({{"name", sub.name},
                           {"theta_begin", number(sub.theta_begin)},
                           {"theta_end", number(sub.theta_end)},
                           {"parameters", named_json(sub.parameters)}});
    domains.push_back({{"name", domain.name},
                       {"phase", {{"coefficients", vector_json(domain.phase.coefficients)},
                                  {"offset", number(domain.phase.offset)},
                                  {"unit", domain.phase.unit}}},
                       {"theta_plus", number(domain.theta_plus)},
                       {"theta_minus", number(domain.theta_minus)},
                       {"degree", domain.degree()},
                       {"output_names", domain.output_names},
                       {"output_units", domain.output_units},
                       {"alpha", matrix_json(domain.alpha)},
                       {"subphases", subphases}});
  }
  root["domains"] = domains;
  root["parameters"] = named_json(table.parameters);
  root["event_parameters"] = named_json(table.event_parameters);
  root["metrics"] = named_json(table.metrics);
  json limits = json::array();
  for (Eigen::Index i = 0; i < table.limits.size(); ++i)
    limits.push_back({{"name", table.limits.names[static_cast<std::size_t>(i)]},
                      {"lower", number(table.limits.lower[i])},
                      {"upper", number(table.limits.upper[i])},
                      {"unit", table.limits.units[static_cast<std::size_t>(i)]}});
  root["limits"] = limits;
  if (table.fixed_point)
    root["fixed_point"] = {{"section", table.fixed_point->section},
                           {"state_names", table.fixed_point->state_names},
                           {"state_units", table.fixed_point->state_units},
                           {"state", vector_json(table.fixed_point->state)}};
  if (table.restricted_map) root["stability"]["restricted"] = poincare_json(*table.restricted_map);
  if (table.full_order_map) root["stability"]["full_order"] = poincare_json(*table.full_order_map);
  if (table.lqr) {
    const LqrDesign& lqr = *table.lqr;
    json out = {{"convention", "beta[k] = K dx[k]; dx[k+1] = A dx[k] + B beta[k]"},
                {"state_names", lqr.state_names},
                {"parameter_names", lqr.parameter_names},
                {"K", matrix_json(lqr.gain)},
                {"Q", matrix_json(lqr.Q)},
                {"R", matrix_json(lqr.R)},
                {"closed_loop_eigenvalues", complex_json(lqr.closed_loop_eigenvalues)},
                {"spectral_radius", number(lqr.spectral_radius)},
                {"riccati_residual", number(lqr.riccati_residual)}};
    if (lqr.A.size() != 0) out["A"] = matrix_json(lqr.A);
    if (lqr.B.size() != 0) out["B"] = matrix_json(lqr.B);
    root["lqr"] = out;
  }
  if (table.solver) {
    const SolverStats& s = *table.solver;
    root["solver"] = {{"name", s.name},
                      {"status", s.status},
                      {"iterations", s.iterations},
                      {"function_evaluations", s.function_evaluations},
                      {"gradient_evaluations", s.gradient_evaluations},
                      {"wall_time", number(s.wall_time)},
                      {"objective", number(s.objective)},
                      {"constraint_violation", number(s.constraint_violation)}};
  }
  json trajectories = json::array();
  for (const auto& segment : table.trajectories) {
    json out = {{"name", segment.name}, {"domain", segment.domain}, {"t", vector_json(segment.t)},
                {"q", matrix_json(segment.q)}, {"dq", matrix_json(segment.dq)}};
    if (segment.u.size() != 0) out["u"] = matrix_json(segment.u);
    if (segment.ground_force.size() != 0) out["ground_force"] = matrix_json(segment.ground_force);
    if (segment.y.size() != 0) out["y"] = matrix_json(segment.y);
    if (segment.stick_x.size() != 0) {
      out["stick_x"] = matrix_json(segment.stick_x);
      out["stick_z"] = matrix_json(segment.stick_z);
    }
    trajectories.push_back(std::move(out));
  }
  root["trajectories"] = trajectories;
  try {
    return root.dump(options.indent) + "\n";
  } catch (const nlohmann::json::exception& e) {
    throw DataError(std::string("gait table cannot be written as JSON: ") + e.what());
  }
}

void export_gait(const GaitTable& table, ExportFormat format, const std::filesystem::path& output,
                 const std::string& source_label, const ExportOptions& options) {
  std::string content;
  switch (format) {
    case ExportFormat::csv:
      content = trajectories_csv(table);
      break;
    case ExportFormat::json:
      content = gait_json(table, JsonOptions{options.include_sources, 2});
      break;
    case ExportFormat::c_header:
      content = gait_c_header(table, CHeaderOptions{output.stem().string(), source_label});
      break;
  }
  write_text_atomically(output, content);
}

}  // namespace gait::io
