// Problem and gait files (docs/problem-files.md): every class of mistake in the [controller] and
// gait sections is reported as gait::DataError naming the file, the line, the key and the reason;
// a gait written by format_gait() reads back to the same parameters and initial state.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/hzd/problem.hpp"
#include "test_hzd_support.hpp"

namespace {

using namespace gait;

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The MABEL problem with its robot path made absolute, so that copies work from anywhere.
std::string mabel_problem_text() {
  std::string text = read_text(hzd::testing::problem_path("mabel_running.toml"));
  const std::string relative = "file = \"../data/robots/mabel.toml\"";
  const auto at = text.find(relative);
  EXPECT_NE(at, std::string::npos);
  text.replace(at, relative.size(), "file = \"" + std::string(GAIT_SOURCE_DIR) + "/data/robots/mabel.toml\"");
  return text;
}

std::filesystem::path scratch_dir() {
  const auto dir = std::filesystem::path(GAIT_BINARY_DIR) / "test_hzd_problem_files";
  std::filesystem::create_directories(dir);
  return dir;
}

std::string write_variant(const std::string& name, const std::string& text) {
  const auto path = (scratch_dir() / (name + ".toml")).string();
  std::ofstream(path) << text;
  return path;
}

/// Replaces the first occurrence of `from` (which must exist) and returns the 1-based line of it.
int replace(std::string& text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  text.replace(at, from.size(), to);
  return line;
}

/// Loads the variant and expects a DataError whose message names the file, the line, the key and
/// contains the reason.
void expect_data_error(const std::string& name, const std::string& text, int line, const std::string& key,
                       const std::string& reason) {
  const std::string path = write_variant(name, text);
  try {
    hzd::load_problem(path);
    ADD_FAILURE() << name << ": no error";
  } catch (const DataError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path + ":" + std::to_string(line) + ":"), std::string::npos) << name << ": " << m;
    EXPECT_NE(m.find(key), std::string::npos) << name << ": " << m;
    EXPECT_NE(m.find(reason), std::string::npos) << name << ": " << m;
  }
}

TEST(HzdProblemFiles, TheShippedProblemsLoad) {
  for (const char* name : {"mabel_running.toml", "rabbit_walking.toml"}) {
    const auto problem = hzd::load_problem(hzd::testing::problem_path(name));
    EXPECT_EQ(problem.gait.parameters.size(), problem.closed_loop->param_dim()) << name;
    EXPECT_TRUE(problem.gait.parameters.allFinite()) << name;
    EXPECT_TRUE(problem.gait.initial_state.has_value()) << name;
  }
}

TEST(HzdProblemFiles, UnknownKeyInTheControllerSection) {
  std::string text = mabel_problem_text();
  const int line = replace(text, "kp = 1.0\n", "kp = 1.0\nk_p = 2.0\n") + 1;
  expect_data_error("unknown_key", text, line, "controller.k_p", "unknown key");
}

TEST(HzdProblemFiles, UnknownCoordinateInAnOutput) {
  std::string text = mabel_problem_text();
  const int line = replace(text, "{ name = \"q_LA_sw\", combination = \"q_LA_sw\" }",
                           "{ name = \"q_LA_sw\", combination = \"q_LA_swing\" }");
  expect_data_error("unknown_coordinate", text, line, "combination", "unknown coordinate 'q_LA_swing'");
}

TEST(HzdProblemFiles, OutputsAndOutputInputsMustMatchInNumber) {
  std::string text = mabel_problem_text();
  const int line = replace(text, "inputs = [\"u_LA_sw\", \"u_mLS_sw\", \"u_LA_st\"]", "inputs = [\"u_LA_sw\", \"u_mLS_sw\"]");
  expect_data_error("input_count", text, line, "controller.domains[0].inputs", "3 outputs need as many");
}

TEST(HzdProblemFiles, EveryInputMustBeDrivenByAnOutputOrAVirtualCompliance) {
  std::string text = mabel_problem_text();
  const std::string vc = "virtual_compliance = [{ input = \"u_mLS_st\", coordinate = \"q_mLS_st\" }]\n";
  replace(text, vc, "");
  // Reported at the domain table's header.
  const int line = 1 + static_cast<int>(std::count(text.begin(),
                                                   text.begin() + static_cast<long>(text.find("[[controller.domains]]")), '\n'));
  expect_data_error("unused_input", text, line, "controller.domains[0]", "unused: u_mLS_st");
}

TEST(HzdProblemFiles, UnknownControllerKindAndBadGain) {
  std::string text = mabel_problem_text();
  int line = replace(text, "kind = \"io_linearization\"", "kind = \"sliding_mode\"");
  expect_data_error("bad_kind", text, line, "controller.kind", "unknown controller 'sliding_mode'");
  text = mabel_problem_text();
  line = replace(text, "epsilon = 0.05", "epsilon = -0.05");
  expect_data_error("bad_epsilon", text, line, "controller.epsilon", "must be > 0");
}

TEST(HzdProblemFiles, WrongNumberOfBezierCoefficientsInTheGait) {
  std::string text = mabel_problem_text();
  const int line = replace(text, "q_Tor = [0.15, 0.12, 0.08, 0.04, 0.0, -0.08]", "q_Tor = [0.15, 0.12, 0.08, 0.04, 0.0]");
  expect_data_error("alpha_count", text, line, "initial_gait.domains.stance.alpha.q_Tor", "expected 6 numbers, got 5");
}

TEST(HzdProblemFiles, UnknownSubphaseInTheGait) {
  std::string text = mabel_problem_text();
  const int line = replace(text, "[initial_gait.domains.stance.virtual_compliance.decompression]",
                           "[initial_gait.domains.stance.virtual_compliance.rebound]");
  expect_data_error("unknown_subphase", text, line, "rebound", "no subphase named 'rebound'");
}

TEST(HzdProblemFiles, MissingFileIsNoInput) {
  EXPECT_THROW(hzd::load_problem((scratch_dir() / "does_not_exist.toml").string()), NoInputError);
}

TEST(HzdProblemFiles, AFormattedGaitReadsBackExactly) {
  const auto problem = hzd::load_problem(hzd::testing::problem_path("mabel_running.toml"));
  const auto& loop = *problem.closed_loop;
  Eigen::VectorXd p = problem.gait.parameters;
  p[loop.parameter_layout().entry("beta.torso_offset")] = 0.0123456789012345;
  const auto [d, x0] = hzd::initial_state(loop, problem.gait);
  const std::string gait_text = "problem = \"" + hzd::testing::problem_path("mabel_running.toml") + "\"\n\n" +
                                hzd::format_gait(loop, p, "gait", &x0, d);
  const std::string path = write_variant("formatted_gait", gait_text);
  const auto again = hzd::load_problem(path);
  EXPECT_EQ(again.gait_file, path);
  EXPECT_EQ((again.gait.parameters - p).cwiseAbs().maxCoeff(), 0.0);
  const auto [d2, x2] = hzd::initial_state(*again.closed_loop, again.gait);
  EXPECT_EQ(d2, d);
  const int n2 = 2 * loop.state_layout().num_coordinates;
  EXPECT_EQ((x2.head(n2) - x0.head(n2)).cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
