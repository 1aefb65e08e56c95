// The [hybrid] table of robot files: every class of mistake is rejected naming the file, key
// path, line and reason; and a different contact sequence is only a different file. The bad files
// are the shipped robot files with one line changed (written to the build tree), so that they
// follow the shipped files.
#include <gtest/gtest.h>

#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "gait/errors.hpp"
#include "gait/hybrid/hybrid_model.hpp"
#include "paths.hpp"

namespace {

using gait::hybrid::HybridData;
using gait::hybrid::HybridModel;
using Eigen::VectorXd;

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// 1-based line of the first line containing `anchor`.
unsigned line_of(const std::string& text, const std::string& anchor) {
  std::istringstream in(text);
  std::string line;
  unsigned number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find(anchor) != std::string::npos) return number;
  }
  return 0;
}

/// Writes `base` with `old_text` replaced by `new_text` into the scratch directory.
std::string write_variant(const std::string& base, const std::string& old_text, const std::string& new_text,
                          const std::string& name) {
  std::string text = read_text(gait::test::source_path(base));
  const size_t at = text.find(old_text);
  if (at == std::string::npos) throw std::runtime_error("'" + old_text + "' not in " + base);
  text.replace(at, old_text.size(), new_text);
  static const std::string dir = gait::test::scratch_dir("hybrid_files");
  const std::string path = dir + "/" + name + ".toml";
  std::ofstream(path) << text;
  return path;
}

struct BadHybrid {
  std::string name;
  std::string base;      ///< shipped file
  std::string old_text;  ///< replaced…
  std::string new_text;  ///< …by this, which must contain `anchor`
  std::string anchor;    ///< the message names the line holding this
  std::string key;       ///< key path in the message
  std::string reason;    ///< words of the reason
};

void PrintTo(const BadHybrid& bad, std::ostream* out) { *out << bad.name; }

class BadHybridFile : public ::testing::TestWithParam<BadHybrid> {};

TEST_P(BadHybridFile, IsRejectedNamingFileKeyLineAndReason) {
  const BadHybrid& bad = GetParam();
  const std::string path = write_variant(bad.base, bad.old_text, bad.new_text, bad.name);
  const unsigned line = line_of(read_text(path), bad.anchor);
  ASSERT_GT(line, 0u);
  try {
    gait::hybrid::load_hybrid_model(path);
    FAIL() << "accepted " << path;
  } catch (const gait::DataError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(path + ":" + std::to_string(line) + ":"), std::string::npos)
        << "expected line " << line << " in: " << message;
    EXPECT_NE(message.find(bad.key), std::string::npos) << "expected key '" << bad.key << "' in: " << message;
    EXPECT_NE(message.find(bad.reason), std::string::npos) << "expected '" << bad.reason << "' in: " << message;
  }
}

const std::string kMabel = "data/robots/mabel.toml";
const std::string kRabbit = "data/robots/rabbit.toml";

INSTANTIATE_TEST_SUITE_P(
    Classes, BadHybridFile,
    ::testing::Values(
        BadHybrid{"unknown_next_domain", kMabel, "next = \"flight\"", "next = \"flying\"", "next = \"flying\"",
                  "hybrid.domains[0].guards[0].next", "unknown domain 'flying'"},
        BadHybrid{"unknown_reset", kMabel, "reset = \"spring_stop\"", "reset = \"spring_snap\"", "spring_snap",
                  "hybrid.domains[0].guards[0].reset", "unknown reset 'spring_snap'"},
        BadHybrid{"hold_linkage_not_invertible", kMabel, "adjust = [\"q_mLS_st\"]", "adjust = [\"q_LA_st\"]",
                  "adjust = [\"q_LA_st\"]", "hybrid.resets[0].hold_linkage", "not invertible where it must be"},
        BadHybrid{"relabelling_not_permutation", kRabbit, "q_knee_sw = \"q_knee_st\"", "q_knee_sw = \"q_knee_sw\"",
                  "coordinates = {", "hybrid.relabellings[0].coordinates", "not a signed permutation"},
        BadHybrid{"relabelling_moves_points", kRabbit, "points = { toe_st = \"toe_sw\", toe_sw = \"toe_st\",",
                  "points = { toe_st = \"toe_st\", toe_sw = \"toe_sw\",", "points = {", "hybrid.relabellings[0].points",
                  "moves the robot"},
        BadHybrid{"force_guard_without_row", kMabel, "point = \"toe_st\"\naxis = \"z\"", "point = \"toe_sw\"\naxis = \"z\"",
                  "point = \"toe_sw\"", "hybrid.domains[0].guards[0].point", "has no constraint row 'toe_sw.z'"},
        BadHybrid{"unknown_point", kRabbit, "constraints = [{ point = \"toe_st\"", "constraints = [{ point = \"foot\"",
                  "point = \"foot\"", "hybrid.domains[0].constraints[0].point", "unknown point 'foot'"},
        BadHybrid{"unknown_actuator", kRabbit, "inputs = [\"u_hip_st\",", "inputs = [\"u_ankle\",", "u_ankle",
                  "hybrid.domains[0].inputs", "unknown actuator 'u_ankle'"},
        BadHybrid{"duplicate_row", kMabel, "  { coordinate = \"q_Bsp_st\", value = 0.0 },\n  { coordinate = \"q_Bsp_sw\"",
                  "  { coordinate = \"q_Bsp_sw\", value = 0.0 },\n  {coordinate = \"q_Bsp_sw\"", "{coordinate = \"q_Bsp_sw\"",
                  "hybrid.domains[1].constraints[1]", "appears twice"},
        BadHybrid{"misspelt_key", kMabel, "direction = \"falling\"   # normal", "directon = \"falling\"   # normal",
                  "directon", "hybrid.domains[0].guards[0].directon", "unknown key (did you mean 'direction'?)"},
        BadHybrid{"bad_axis", kRabbit, "axes = [\"x\", \"z\"] }]\n\n[[hybrid.domains.guards]]",
                  "axes = [\"x\", \"w\"] }]\n\n[[hybrid.domains.guards]]", "\"w\"", "hybrid.domains[0].constraints[0].axes",
                  "axis must be \"x\", \"y\" or \"z\""},
        BadHybrid{"unknown_initial_domain", kRabbit, "initial_domain = \"single_support\"", "initial_domain = \"walking\"",
                  "initial_domain = \"walking\"", "hybrid.initial_domain", "unknown domain 'walking'"},
        BadHybrid{"impact_with_value", kMabel, "  { coordinate = \"q_Bsp_st\" },\n  { coordinate = \"q_Bsp_sw\" },",
                  "  { coordinate = \"q_Bsp_st\", value =  0.0 },\n  { coordinate = \"q_Bsp_sw\" },", "value =  0.0",
                  "hybrid.resets[0].impact[0].value", "unknown key"}),
    [](const ::testing::TestParamInfo<BadHybrid>& info) { return info.param.name; });

TEST(HybridFile, NoHybridTableIsADataError) {
  const std::string path = gait::test::source_path("tests/data/bad_robots/valid_minimal.toml");
  try {
    gait::hybrid::load_hybrid_model(path);
    FAIL();
  } catch (const gait::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("no [hybrid] table"), std::string::npos) << e.what();
  }
}

TEST(HybridFile, MissingFileIsNoInputError) {
  EXPECT_THROW(gait::hybrid::load_hybrid_model(gait::test::source_path("data/robots/no_such_robot.toml")),
               gait::NoInputError);
}

TEST(HybridFile, ShippedModelsHaveTheStatedStructure) {
  const HybridModel mabel = gait::hybrid::load_hybrid_model(gait::test::source_path(kMabel));
  ASSERT_EQ(mabel.domains().size(), 2u);
  const auto& stance = mabel.domain(mabel.domain_index("stance"));
  const auto& flight = mabel.domain(mabel.domain_index("flight"));
  EXPECT_EQ(mabel.initial_domain(), mabel.domain_index("stance"));
  // Seed 001: stance has 9 − 3 = 6 degrees of freedom, flight 9 − 2 = 7.
  EXPECT_EQ(mabel.num_coordinates() - stance.num_constraints(), 6);
  EXPECT_EQ(mabel.num_coordinates() - flight.num_constraints(), 7);
  EXPECT_EQ(stance.num_inputs(), 4);
  EXPECT_EQ(stance.guards[0].next_domain, mabel.domain_index("flight"));
  EXPECT_EQ(flight.guards[0].next_domain, mabel.domain_index("stance"));
  const HybridModel rabbit = gait::hybrid::load_hybrid_model(gait::test::source_path(kRabbit));
  ASSERT_EQ(rabbit.domains().size(), 1u);
  // Five degrees of freedom in single support, four actuators: one degree of underactuation.
  EXPECT_EQ(rabbit.num_coordinates() - rabbit.domain(0).num_constraints(), 5);
  EXPECT_EQ(rabbit.domain(0).num_inputs(), 4);
  EXPECT_EQ(rabbit.domain(0).guards[0].next_domain, 0);
}

TEST(HybridFile, AnotherContactSequenceIsAnotherFile) {
  // MABEL walking, written as data: one compliant stance domain whose swing spring may also be
  // watched (a coordinate guard), with Baumgarte stabilisation. No code changes.
  const std::string old_hybrid = read_text(gait::test::source_path(kMabel)).substr(
      read_text(gait::test::source_path(kMabel)).find("[hybrid]\n"));
  const std::string walking = R"([hybrid]
initial_domain = "walk"
baumgarte = { alpha = 10.0, beta = 10.0 }

[[hybrid.domains]]
name = "walk"
inputs = ["u_LA_st", "u_mLS_st", "u_LA_sw", "u_mLS_sw"]
constraints = [
  { point = "toe_st", axes = ["x", "z"], reference = { z = 0.0 } },
  { coordinate = "q_Bsp_sw", value = 0.0 },
]

[[hybrid.domains.guards]]
name = "heel_strike"
kind = "point_position"
point = "toe_sw"
axis = "z"
threshold = 0.0
direction = "falling"
next = "walk"
reset = "impact"

[[hybrid.domains.guards]]
name = "spring_at_stop"
kind = "coordinate_value"
coordinate = "q_Bsp_st"
threshold = 0.0
direction = "falling"
next = "walk"

[[hybrid.resets]]
name = "impact"
impact = [{ point = "toe_sw", axes = ["x", "z"] }, { coordinate = "q_Bsp_st" }]
relabel = "swap"

[[hybrid.relabellings]]
name = "swap"
coordinates = { q_LA_st = "q_LA_sw", q_mLS_st = "q_mLS_sw", q_Bsp_st = "q_Bsp_sw", q_LA_sw = "q_LA_st", q_mLS_sw = "q_mLS_st", q_Bsp_sw = "q_Bsp_st" }
points = { toe_st = "toe_sw", toe_sw = "toe_st", knee_st = "knee_sw", knee_sw = "knee_st" }
)";
  const std::string path = write_variant(kMabel, old_hybrid, walking, "mabel_walking");
  const HybridModel model = gait::hybrid::load_hybrid_model(path);
  ASSERT_EQ(model.domains().size(), 1u);
  const auto& walk = model.domain(0);
  ASSERT_EQ(walk.guards.size(), 2u);
  EXPECT_EQ(walk.guards[1].kind, gait::hybrid::GuardKind::coordinate_value);
  EXPECT_EQ(walk.guards[0].reset, model.reset_index("impact"));
  EXPECT_EQ(walk.guards[1].reset, -1);

  HybridData<double> data(model);
  VectorXd q(9);
  q << std::numbers::pi + 0.1, 6.0, 0.02, std::numbers::pi - 0.2, 9.0, 0.0, 0.05, 0.0, 0.9;
  std::srand(3);
  const VectorXd dq = VectorXd::Random(9);  // deliberately violates the constraints
  // The coordinate guard is the spring coordinate itself, and changes sign at the stop.
  for (const double bsp : {0.01, 0.0, -0.01}) {
    VectorXd x = q;
    x[2] = bsp;
    gait::hybrid::guard_values<double>(model, 0, data, x, dq);
    EXPECT_EQ(data.guard_drift[1], bsp);
  }
  // Baumgarte: J q̈ + J̇ q̇ + 2α J q̇ + β² φ = 0, with φ the toe height and the spring position.
  const VectorXd u = VectorXd::Zero(4);
  gait::hybrid::constrained_dynamics<double>(model, 0, data, q, dq, u);
  const double alpha = 10.0, beta = 10.0;
  const VectorXd residual = data.constraint_jacobian * data.ddq + data.constraint_bias +
                            2 * alpha * data.constraint_jacobian * dq + beta * beta * data.constraint_error;
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-9 * (1 + data.ddq.norm()));
  const double toe_height = gait::robot::point_position<double>(model.robot(), data.robot, q, model.robot().point_index("toe_st")).z();
  EXPECT_NEAR(data.constraint_error[1], toe_height, 1e-15);
  EXPECT_EQ(data.constraint_error[0], 0.0);  // x has no reference: velocity-level only
}

}  // namespace
