// Robot files: the shipped robots parse into what their sources state, and every class of bad
// file is rejected with a DataError naming the file, the key path, the line and the reason.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "gait/errors.hpp"
#include "gait/robot/description.hpp"
#include "paths.hpp"

namespace {

using gait::robot::parse_robot_file;
using gait::robot::Provenance;
using gait::robot::RobotDescription;

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// 1-based line of the nth (1-based) line of `text` that contains `anchor`; 0 if absent.
unsigned line_of(const std::string& text, const std::string& anchor, int nth = 1) {
  std::istringstream in(text);
  std::string line;
  unsigned number = 0;
  int seen = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find(anchor) != std::string::npos && ++seen == nth) return number;
  }
  return 0;
}

TEST(RobotFile, MabelParsesTheStatedStructure) {
  const RobotDescription mabel = parse_robot_file(gait::test::source_path("data/robots/mabel.toml"));
  EXPECT_EQ(mabel.name, "MABEL");
  // Seed 001 §II-A: q_e = (q_LA,st, q_mLS,st, q_Bsp,st, q_LA,sw, q_mLS,sw, q_Bsp,sw, q_Tor, p_h, p_v).
  const std::vector<std::string> expected = {"q_LA_st", "q_mLS_st", "q_Bsp_st", "q_LA_sw", "q_mLS_sw",
                                             "q_Bsp_sw", "q_Tor",   "p_h",      "p_v"};
  ASSERT_EQ(mabel.num_coordinates(), 9);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(mabel.coordinates[i].name, expected[i]);
  // Four motors: leg angle and leg-shape motor of each leg.
  for (int i = 0; i < 9; ++i) {
    const bool motor = expected[i].rfind("q_LA", 0) == 0 || expected[i].rfind("q_mLS", 0) == 0;
    EXPECT_EQ(mabel.coordinates[i].actuated, motor) << expected[i];
  }
  EXPECT_EQ(mabel.bodies.size(), 5u);
  EXPECT_EQ(mabel.actuators.size(), 4u);
  EXPECT_EQ(mabel.springs.size(), 2u);
  for (const auto& spring : mabel.springs) EXPECT_TRUE(spring.unilateral);
  ASSERT_TRUE(mabel.boom.has_value());
  // Straight leg: thigh + shin = 1.0 m hip to toe (mabel.md, S).
  const auto& thigh = mabel.bodies[mabel.body_index("thigh_st")];
  const auto& shin = mabel.bodies[mabel.body_index("shin_st")];
  ASSERT_TRUE(thigh.length && shin.length);
  EXPECT_NEAR(*thigh.length + *shin.length, 1.0, 1e-15);
  // Boom: uniform 10 kg rod pinned at the centre: m/3 of inertia and m/2 of weight at the hip.
  EXPECT_NEAR(mabel.boom->translational_mass, 10.0 / 3.0, 1e-12);
  EXPECT_NEAR(mabel.boom->weight_mass, 5.0, 1e-12);
}

TEST(RobotFile, MabelTransmissionIsEquationOne) {
  const RobotDescription mabel = parse_robot_file(gait::test::source_path("data/robots/mabel.toml"));
  // For random q: q_LS = 0.0318 q_mLS + 0.193 q_Bsp (eq. 1), q_th = q_LA − q_LS, q_sh = q_LA + q_LS
  // relative to the torso's upward axis; the linkage joints are the thigh (from the torso's
  // downward axis, hence −π) and the knee q_sh − q_th.
  const Eigen::VectorXd q = Eigen::VectorXd::Random(9);
  const Eigen::VectorXd link = mabel.transmission * q + mabel.transmission_offset;
  auto row = [&](const std::string& name) {
    for (size_t r = 0; r < mabel.linkage_coordinates.size(); ++r)
      if (mabel.linkage_coordinates[r].name == name) return link[r];
    ADD_FAILURE() << "no linkage coordinate " << name;
    return 0.0;
  };
  for (const std::string leg : {"st", "sw"}) {
    const int la = mabel.coordinate_index("q_LA_" + leg), mls = mabel.coordinate_index("q_mLS_" + leg),
              bsp = mabel.coordinate_index("q_Bsp_" + leg);
    const double q_LS = 0.0318 * q[mls] + 0.193 * q[bsp];
    const double q_th = q[la] - q_LS, q_sh = q[la] + q_LS;
    EXPECT_NEAR(row("thigh_" + leg), q_th - std::numbers::pi, 1e-14);
    EXPECT_NEAR(row("shin_" + leg), q_sh - q_th, 1e-14);
  }
  EXPECT_NEAR(row("torso_x"), q[mabel.coordinate_index("p_h")], 1e-15);
  EXPECT_NEAR(row("torso_z"), q[mabel.coordinate_index("p_v")], 1e-15);
  EXPECT_NEAR(row("torso_pitch"), q[mabel.coordinate_index("q_Tor")], 1e-15);
}

TEST(RobotFile, EveryMabelNumberCarriesItsProvenance) {
  const RobotDescription mabel = parse_robot_file(gait::test::source_path("data/robots/mabel.toml"));
  auto label_of = [&](const std::string& key) -> std::optional<Provenance> {
    for (const auto& record : mabel.provenance)
      if (record.key == key) return record.source;
    return std::nullopt;
  };
  // Labels from mabel.md.
  EXPECT_EQ(label_of("bodies[0].mass"), Provenance::estimated);
  EXPECT_EQ(label_of("parameters.k_mLS"), Provenance::stated);
  EXPECT_EQ(label_of("parameters.k_Bsp"), Provenance::stated);
  EXPECT_EQ(label_of("springs[0].stiffness"), Provenance::derived);
  EXPECT_EQ(label_of("boom.radius"), Provenance::stated);
  EXPECT_EQ(label_of("switches.leg_shape_is_half_knee"), Provenance::estimated);
}

TEST(RobotFile, RabbitParsesThePublishedParameters) {
  const RobotDescription rabbit = parse_robot_file(gait::test::source_path("data/robots/rabbit.toml"));
  EXPECT_EQ(rabbit.num_coordinates(), 7);
  EXPECT_EQ(rabbit.actuators.size(), 4u);
  double mass = 0.0;
  for (const auto& body : rabbit.bodies) mass += body.mass;
  EXPECT_NEAR(mass, 20.0 + 2 * 6.8 + 2 * 3.2, 1e-12);  // Westervelt et al. 2003
  EXPECT_TRUE(rabbit.springs.empty());
  EXPECT_FALSE(rabbit.boom.has_value());
}

TEST(RobotFile, MinimalFixtureIsValid) {
  EXPECT_NO_THROW(parse_robot_file(gait::test::source_path("tests/data/bad_robots/valid_minimal.toml")));
}

TEST(RobotFile, MissingFileIsNoInputError) {
  const std::string path = gait::test::source_path("tests/data/bad_robots/no_such_robot.toml");
  try {
    parse_robot_file(path);
    FAIL() << "no exception";
  } catch (const gait::NoInputError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_robot.toml"), std::string::npos) << e.what();
    EXPECT_EQ(e.code(), gait::ExitCode::no_input);
  }
}

struct BadFile {
  std::string fixture;     ///< tests/data/bad_robots/bad_<fixture>.toml
  std::string key;         ///< key path the message must name
  std::string reason;      ///< words of the reason
  std::string line_anchor; ///< the message names the line containing this text...
  int occurrence = 1;      ///< ...at this occurrence
};

void PrintTo(const BadFile& bad, std::ostream* out) { *out << bad.fixture; }

class BadRobotFile : public ::testing::TestWithParam<BadFile> {};

TEST_P(BadRobotFile, IsRejectedNamingFileKeyLineAndReason) {
  const BadFile& bad = GetParam();
  const std::string path = gait::test::source_path("tests/data/bad_robots/bad_" + bad.fixture + ".toml");
  const std::string text = read_text(path);
  ASSERT_FALSE(text.empty()) << path;
  const unsigned line = line_of(text, bad.line_anchor, bad.occurrence);
  ASSERT_GT(line, 0u) << "anchor '" << bad.line_anchor << "' not in " << path;
  try {
    parse_robot_file(path);
    FAIL() << "accepted " << path;
  } catch (const gait::DataError& e) {
    const std::string message = e.what();
    EXPECT_EQ(e.code(), gait::ExitCode::data_error);
    EXPECT_NE(message.find(path + ":" + std::to_string(line) + ":"), std::string::npos)
        << "expected file and line " << line << " in: " << message;
    EXPECT_NE(message.find(bad.key), std::string::npos) << "expected key '" << bad.key << "' in: " << message;
    EXPECT_NE(message.find(bad.reason), std::string::npos) << "expected reason '" << bad.reason << "' in: " << message;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Classes, BadRobotFile,
    ::testing::Values(
        BadFile{"unknown_key", "bodies[1].mas", "unknown key", "# <-- defect"},
        BadFile{"missing_key", "bodies[2]", "missing required key 'mass'", "[[bodies]]", 3},
        BadFile{"wrong_type", "bodies[1].axis", "expected an array of 3 numbers, got a string", "# <-- defect"},
        BadFile{"missing_provenance", "bodies[1].inertia", "carries its provenance", "# <-- defect"},
        BadFile{"provenance_label", "bodies[0].com.source", "provenance label", "# <-- defect"},
        BadFile{"nonpositive_mass", "bodies[0].mass", "mass must be > 0", "# <-- defect"},
        BadFile{"inertia_not_positive_definite", "bodies[2].inertia", "positive definite", "# <-- defect"},
        BadFile{"zero_length", "bodies[2].length", "link length must be > 0", "# <-- defect"},
        BadFile{"negative_stiffness", "springs[0].stiffness", "stiffness must be ≥ 0", "# <-- defect"},
        BadFile{"unknown_coordinate", "transmission.joints.shin.q_kne", "unknown coordinate 'q_kne'", "# <-- defect"},
        BadFile{"unknown_point", "boom.point", "unknown point 'pelvis'", "# <-- defect"},
        BadFile{"unknown_body", "points[1].body", "unknown body 'tibia'", "# <-- defect"},
        BadFile{"unknown_parameter", "rotors[0].angle.q_hip", "unknown parameter 'gear_ratio'", "# <-- defect"},
        BadFile{"singular_transmission", "transmission", "q_slack = 1", "[transmission.joints]"},
        BadFile{"transmission_rank", "transmission.joints", "not independent", "[transmission.joints]"},
        BadFile{"missing_transmission_row", "transmission.joints", "missing row for linkage coordinate 'shin'",
                "[transmission.joints]"},
        BadFile{"actuated_mismatch", "coordinates[1].actuated", "no actuator drives it", "# <-- defect"},
        BadFile{"syntax_error", "", "TOML syntax error", "# <-- defect"},
        BadFile{"free_flyer", "bodies[0].joint", "free_flyer joints are not supported", "# <-- defect"},
        BadFile{"nonunit_axis", "bodies[2].axis", "must be a unit vector", "# <-- defect"},
        BadFile{"unilateral_without_side", "springs[0]", "needs 'compression'", "[[springs]]"}),
    [](const ::testing::TestParamInfo<BadFile>& info) { return info.param.fixture; });

}  // namespace
