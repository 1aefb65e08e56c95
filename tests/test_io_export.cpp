// Exports: CSV read back cell by cell, JSON parsed back, and the C header compiled with the
// system C compiler and evaluated against libgait's Bézier polynomials.
#include <gtest/gtest.h>

#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "gait/control/bezier.hpp"
#include "gait/errors.hpp"
#include "gait/io/export.hpp"
#include "paths.hpp"
#include "test_io_synthetic_table.hpp"

namespace fs = std::filesystem;
using gait::io::GaitTable;

namespace {

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cell += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.push_back(cell);
      cell.clear();
    } else {
      cell += c;
    }
  }
  cells.push_back(cell);
  return cells;
}

double parse_exact(const std::string& text) {
  double value = 0.0;
  const auto result = std::from_chars(text.data(), text.data() + text.size(), value);
  EXPECT_TRUE(result.ec == std::errc() && result.ptr == text.data() + text.size()) << "not a number: '" << text << "'";
  return value;
}

std::string run_and_capture(const std::string& command, int& status) {
  std::string output;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) {
    status = -1;
    return output;
  }
  char buffer[4096];
  std::size_t n;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) output.append(buffer, n);
  status = pclose(pipe);
  return output;
}

}  // namespace

TEST(ExportCsv, EveryCellReadsBackToTheTableValue) {
  const GaitTable table = gait::test::synthetic_gait_table();
  std::istringstream csv(gait::io::trajectories_csv(table));
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  const std::vector<std::string> header = split_csv_line(line);
  std::map<std::string, std::size_t> column;
  for (std::size_t j = 0; j < header.size(); ++j) column[header[j]] = j;
  ASSERT_EQ(column.size(), header.size()) << "duplicate column names";
  ASSERT_TRUE(column.count("t [s]") && column.count("q_LA_st [rad]") && column.count("dp_h [m/s]") &&
              column.count("F_N [N]") && column.count("u_mLS_sw [N*m]") && column.count("y_q_mLS_sw [rad]") &&
              column.count("toe_sw_z [m]"));

  std::size_t rows = 0;
  for (const auto& segment : table.trajectories) {
    const gait::io::Domain* domain = table.find_domain(segment.domain);
    for (Eigen::Index i = 0; i < segment.sample_count(); ++i, ++rows) {
      ASSERT_TRUE(std::getline(csv, line)) << "missing row " << rows;
      const auto cells = split_csv_line(line);
      ASSERT_EQ(cells.size(), header.size()) << "row " << rows;
      EXPECT_EQ(cells[column["segment"]], segment.name);
      EXPECT_EQ(cells[column["domain"]], segment.domain);
      EXPECT_EQ(parse_exact(cells[column["t [s]"]]), segment.t[i]);
      for (std::size_t j = 0; j < table.layout.coordinate_names.size(); ++j) {
        const std::string& name = table.layout.coordinate_names[j];
        const std::string& unit = table.layout.coordinate_units[j];
        EXPECT_EQ(parse_exact(cells[column[name + " [" + unit + "]"]]), segment.q(i, static_cast<Eigen::Index>(j)));
        EXPECT_EQ(parse_exact(cells[column["d" + name + " [" + unit + "/s]"]]), segment.dq(i, static_cast<Eigen::Index>(j)));
      }
      EXPECT_EQ(parse_exact(cells[column["u_mLS_sw [N*m]"]]), segment.u(i, 3));
      if (segment.ground_force.size() != 0)
        EXPECT_EQ(parse_exact(cells[column["F_N [N]"]]), segment.ground_force(i, 1));
      else
        EXPECT_EQ(cells[column["F_N [N]"]], "") << "flight has no ground force";
      // Outputs go to the column of their name, whichever domain they belong to.
      for (std::size_t k = 0; k < domain->output_names.size(); ++k)
        EXPECT_EQ(parse_exact(cells[column["y_" + domain->output_names[k] + " [" + domain->output_units[k] + "]"]]),
                  segment.y(i, static_cast<Eigen::Index>(k)));
      const bool stance = segment.domain == "stance";
      EXPECT_EQ(cells[column["y_q_Tor [rad]"]].empty(), !stance);
      EXPECT_EQ(cells[column["y_q_LA_sw_abs [rad]"]].empty(), stance);
      EXPECT_EQ(parse_exact(cells[column["toe_sw_z [m]"]]), segment.stick_z(i, 4));
    }
  }
  EXPECT_FALSE(std::getline(csv, line)) << "extra row: " << line;
}

TEST(ExportCsv, NamesNeedingQuotesAreQuoted) {
  GaitTable table = gait::test::synthetic_gait_table();
  table.layout.input_names[0] = "u, \"odd\"";
  const std::string csv = gait::io::trajectories_csv(table);
  const auto header = split_csv_line(csv.substr(0, csv.find('\n')));
  EXPECT_NE(std::find(header.begin(), header.end(), "u, \"odd\" [N*m]"), header.end());
}

TEST(ExportCsv, NoTrajectoriesIsDataError) {
  gait::test::SyntheticOptions options;
  options.with_trajectories = false;
  EXPECT_THROW(gait::io::trajectories_csv(gait::test::synthetic_gait_table(options)), gait::DataError);
}

TEST(ExportJson, MirrorsTheTable) {
  GaitTable table = gait::test::synthetic_gait_table();
  table.metrics.add("undefined", std::nan(""), "1");
  const auto root = nlohmann::json::parse(gait::io::gait_json(table));
  EXPECT_EQ(root["schema"], "gait-table-json");
  EXPECT_EQ(root["robot"]["name"], table.identity.robot_name);
  EXPECT_FALSE(root["robot"].contains("file_text")) << "sources are opt-in";
  ASSERT_EQ(root["domains"].size(), table.domains.size());
  for (std::size_t d = 0; d < table.domains.size(); ++d) {
    const auto& alpha = root["domains"][d]["alpha"];
    const Eigen::MatrixXd& expected = table.domains[d].alpha;
    ASSERT_EQ(alpha.size(), static_cast<std::size_t>(expected.rows())) << "alpha must be [outputs][coefficients]";
    for (Eigen::Index i = 0; i < expected.rows(); ++i)
      for (Eigen::Index k = 0; k < expected.cols(); ++k)
        EXPECT_EQ(alpha[i][k].get<double>(), expected(i, k));
  }
  const auto& eigenvalues = root["stability"]["restricted"]["eigenvalues"];
  for (Eigen::Index i = 0; i < table.restricted_map->eigenvalues.size(); ++i) {
    EXPECT_EQ(eigenvalues[i][0].get<double>(), table.restricted_map->eigenvalues[i].real());
    EXPECT_EQ(eigenvalues[i][1].get<double>(), table.restricted_map->eigenvalues[i].imag());
  }
  EXPECT_EQ(root["lqr"]["K"][2][5].get<double>(), table.lqr->gain(2, 5));
  EXPECT_EQ(root["trajectories"][1]["stick_z"][3][4].get<double>(), table.trajectories[1].stick_z(3, 4));
  EXPECT_TRUE(root["metrics"].back()["value"].is_null()) << "NaN must become null";
  const auto with_sources = nlohmann::json::parse(gait::io::gait_json(table, {true, -1}));
  EXPECT_EQ(with_sources["problem"]["file_text"], table.identity.problem_file_text);
}

TEST(ExportCHeader, CompiledHeaderEvaluatesTheSameVirtualConstraintsAsLibgait) {
  int status = 0;
  run_and_capture("cc --version > /dev/null 2>&1", status);
  if (status != 0) GTEST_SKIP() << "no system C compiler 'cc'";
  const fs::path dir = gait::test::scratch_dir("io-export-c-header");
  const GaitTable table = gait::test::synthetic_gait_table();
  gait::io::export_gait(table, gait::io::ExportFormat::c_header, dir / "gait_table.h", "synthetic");
  const std::string program = gait::test::source_path("tests/c_header/eval_outputs.c");
  const std::string compile = "cc -std=c99 -pedantic -Wall -Wextra -Werror -I" + dir.string() + " " + program +
                              " -o " + (dir / "eval_outputs").string() + " 2>&1";
  const std::string diagnostics = run_and_capture(compile, status);
  ASSERT_EQ(status, 0) << "compiling against the generated header failed:\n" << diagnostics;

  const std::vector<double> s_values = {0.0, 0.125, 0.3, 0.5, 0.77, 1.0};
  std::string command = (dir / "eval_outputs").string();
  for (double s : s_values) command += " " + std::to_string(s);
  std::istringstream output(run_and_capture(command, status));
  ASSERT_EQ(status, 0);

  std::map<std::string, const gait::io::Domain*> domains;
  for (const auto& domain : table.domains) domains[domain.name] = &domain;
  Eigen::VectorXd q(table.layout.coordinate_count());
  for (Eigen::Index j = 0; j < q.size(); ++j) q[j] = 0.1 * static_cast<double>(j + 1);
  int outputs_checked = 0, gains_checked = 0, named_checked = 0, phases_checked = 0;
  for (std::string line; std::getline(output, line);) {
    std::istringstream fields(line);
    std::string kind;
    fields >> kind;
    if (kind == "phase") {
      std::string name;
      double theta, s;
      fields >> name >> theta >> s;
      const gait::io::Domain& d = *domains.at(name);
      const double expected = d.phase.coefficients.dot(q) + d.phase.offset;
      EXPECT_NEAR(theta, expected, 1e-15 * (1.0 + std::abs(expected))) << line;
      EXPECT_NEAR(s, (expected - d.theta_plus) / (d.theta_minus - d.theta_plus), 1e-13) << line;
      ++phases_checked;
    } else if (kind == "output") {
      std::string name;
      int i;
      double s, value, derivative;
      fields >> name >> i >> s >> value >> derivative;
      const gait::control::Bezier<double> curve(domains.at(name)->alpha);
      EXPECT_NEAR(value, curve.value(s)[i], 1e-14) << line;
      EXPECT_NEAR(derivative, curve.d_ds(s)[i], 1e-13) << line;
      ++outputs_checked;
    } else if (kind == "gain") {
      int i, j;
      double value;
      fields >> i >> j >> value;
      EXPECT_EQ(value, table.lqr->gain(i, j)) << line;
      ++gains_checked;
    } else if (kind == "named") {
      std::string what;
      double value;
      fields >> what >> value;
      const std::map<std::string, double> expected = {
          {"stance_q_Tor_alpha0", table.domains[0].alpha(2, 0)},
          {"stance_theta_plus", table.domains[0].theta_plus},
          {"flight_theta_minus", table.domains[1].theta_minus},
          {"decompression_k_vc", table.domains[0].subphases[1].parameters.at("k_vc")},
          {"beta_theta_td", table.event_parameters.at("theta_td")},
          {"limit_upper_u_LA_sw", table.limits.upper[2]},
          {"stance_degree", 5.0}};
      ASSERT_TRUE(expected.count(what)) << line;
      EXPECT_EQ(value, expected.at(what)) << line;
      ++named_checked;
    }
  }
  EXPECT_EQ(phases_checked, 2);
  EXPECT_EQ(outputs_checked, static_cast<int>(s_values.size()) * (3 + 4));
  EXPECT_EQ(gains_checked, static_cast<int>(table.lqr->gain.size()));
  EXPECT_EQ(named_checked, 7);
}

TEST(ExportCHeader, CollidingOrNonFiniteValuesAreDataErrors) {
  GaitTable table = gait::test::synthetic_gait_table();
  table.parameters.add("K-P", 1.0, "1");  // becomes gait_param_k_p, like "K_P"
  EXPECT_THROW(gait::io::gait_c_header(table), gait::DataError);
  table = gait::test::synthetic_gait_table();
  table.domains[0].alpha(1, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(gait::io::gait_c_header(table), gait::DataError);
}

TEST(ExportCHeader, GuardAndPrefixes) {
  const std::string header = gait::io::gait_c_header(gait::test::synthetic_gait_table(), {"mabel-1.34", "x.h5"});
  EXPECT_NE(header.find("#ifndef GAIT_MABEL_1_34_H\n#define GAIT_MABEL_1_34_H"), std::string::npos);
  EXPECT_NE(header.find("static const double gait_stance_alpha[GAIT_STANCE_NUM_OUTPUTS][GAIT_STANCE_DEGREE + 1]"),
            std::string::npos);
  EXPECT_NE(header.find("static inline double gait_bezier("), std::string::npos);
}

TEST(Export, FormatNamesAndUncreatableOutputs) {
  EXPECT_EQ(gait::io::parse_export_format("c-header"), gait::io::ExportFormat::c_header);
  EXPECT_THROW(gait::io::parse_export_format("xml"), gait::ConfigError);
  const fs::path dir = gait::test::scratch_dir("io-export-cant-create");
  try {
    gait::io::export_gait(gait::test::synthetic_gait_table(), gait::io::ExportFormat::json, dir / "missing" / "g.json",
                          "x");
    FAIL() << "no exception";
  } catch (const gait::OutputError& e) {
    EXPECT_EQ(e.code(), gait::ExitCode::cant_create);
  }
}
