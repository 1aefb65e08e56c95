// Gait libraries: storage on a speed grid, merging shards, interpolation between grid speeds.
#include <gtest/gtest.h>

#include <filesystem>

#include "gait/errors.hpp"
#include "gait/io/gait_library.hpp"
#include "gait/io/hdf5.hpp"
#include "paths.hpp"
#include "test_io_compare.hpp"
#include "test_io_synthetic_table.hpp"

namespace fs = std::filesystem;
using gait::io::GaitLibrary;
using gait::io::GaitTable;

namespace {

GaitTable gait_at(double speed) {
  gait::test::SyntheticOptions options;
  options.speed = speed;
  options.stance_samples = 8;
  options.flight_samples = 6;
  return gait::test::synthetic_gait_table(options);
}

GaitLibrary library_of(const std::vector<double>& speeds) {
  GaitLibrary library;
  for (double v : speeds) {
    library.speeds.push_back(v);
    library.gaits.push_back(gait_at(v));
  }
  return library;
}

}  // namespace

TEST(GaitLibrary, RoundTripsEveryGait) {
  const fs::path dir = gait::test::scratch_dir("io-library-roundtrip");
  const GaitLibrary library = library_of({0.8, 1.0, 1.3});
  gait::io::write_gait_library(library, dir / "library.h5");
  const GaitLibrary back = gait::io::read_gait_library(dir / "library.h5");
  ASSERT_EQ(back.speeds, library.speeds);
  ASSERT_EQ(back.gaits.size(), library.gaits.size());
  for (std::size_t i = 0; i < library.gaits.size(); ++i) {
    const auto differences = gait::test::table_differences(library.gaits[i], back.gaits[i]);
    EXPECT_TRUE(differences.empty()) << "gait " << i << ":\n" << gait::test::join_lines(differences);
  }
}

TEST(GaitLibrary, FilesOfTheOtherKindAreRejectedBySchema) {
  const fs::path dir = gait::test::scratch_dir("io-library-schema");
  gait::io::write_gait_library(library_of({1.0}), dir / "library.h5");
  gait::io::write_gait_table(gait_at(1.0), dir / "gait.h5");
  try {
    gait::io::read_gait_table(dir / "library.h5");
    FAIL() << "a library was read as a gait table";
  } catch (const gait::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("\"gait-library\", expected \"gait-table\""), std::string::npos) << e.what();
  }
  EXPECT_THROW(gait::io::read_gait_library(dir / "gait.h5"), gait::DataError);
}

TEST(GaitLibrary, InvalidGridsAreRejected) {
  const fs::path dir = gait::test::scratch_dir("io-library-invalid");
  GaitLibrary unsorted = library_of({1.0, 1.2});
  std::swap(unsorted.speeds[0], unsorted.speeds[1]);
  EXPECT_THROW(gait::io::write_gait_library(unsorted, dir / "x.h5"), gait::DataError);
  GaitLibrary mixed = library_of({1.0, 1.2});
  mixed.gaits[1].identity.robot_name = "another-robot";
  EXPECT_THROW(gait::io::write_gait_library(mixed, dir / "x.h5"), gait::DataError);
  EXPECT_THROW(gait::io::write_gait_library(GaitLibrary{}, dir / "x.h5"), gait::DataError);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(GaitLibrary, InterpolationOfAffineDataIsExactAtEverySpeed) {
  // The synthetic gait depends affinely on speed, so linear interpolation between grid gaits
  // must reproduce the gait generated directly at the intermediate speed.
  const GaitLibrary library = library_of({1.0, 1.25, 1.75});
  for (double v : {1.0, 1.1, 1.25, 1.5, 1.6, 1.75}) {
    SCOPED_TRACE("speed " + std::to_string(v));
    const GaitTable interpolated = gait::io::interpolate_gait(library, v);
    const GaitTable direct = gait_at(v);
    ASSERT_EQ(interpolated.domains.size(), direct.domains.size());
    for (std::size_t d = 0; d < direct.domains.size(); ++d) {
      const auto& a = interpolated.domains[d];
      const auto& b = direct.domains[d];
      EXPECT_LT((a.alpha - b.alpha).cwiseAbs().maxCoeff(), 1e-14);
      EXPECT_NEAR(a.theta_plus, b.theta_plus, 1e-14);
      EXPECT_NEAR(a.theta_minus, b.theta_minus, 1e-14);
      ASSERT_EQ(a.subphases.size(), b.subphases.size());
      for (std::size_t k = 0; k < a.subphases.size(); ++k) {
        EXPECT_NEAR(a.subphases[k].theta_begin, b.subphases[k].theta_begin, 1e-14);
        EXPECT_NEAR(a.subphases[k].theta_end, b.subphases[k].theta_end, 1e-14);
        EXPECT_LT((a.subphases[k].parameters.values - b.subphases[k].parameters.values).cwiseAbs().maxCoeff(), 1e-11);
      }
    }
    EXPECT_LT((interpolated.event_parameters.values - direct.event_parameters.values).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_NEAR(interpolated.metrics.at("speed"), v, 1e-14);
    EXPECT_NEAR(interpolated.metrics.at("step_length"), direct.metrics.at("step_length"), 1e-14);
    // What does not interpolate is dropped rather than carried over from a neighbour.
    EXPECT_TRUE(interpolated.trajectories.empty());
    EXPECT_FALSE(interpolated.lqr || interpolated.fixed_point || interpolated.restricted_map);
  }
}

TEST(GaitLibrary, InterpolationIsTheConvexCombinationOfTheNeighbours) {
  GaitLibrary library = library_of({1.0, 2.0, 4.0});
  // Arbitrary (non-affine) coefficients on the grid.
  for (std::size_t i = 0; i < 3; ++i) library.gaits[i].domains[0].alpha = Eigen::MatrixXd::Random(3, 6);
  const Eigen::MatrixXd a1 = library.gaits[1].domains[0].alpha;
  const Eigen::MatrixXd a2 = library.gaits[2].domains[0].alpha;
  const double v = 2.5;  // a quarter of the way from 2 to 4
  const GaitTable g = gait::io::interpolate_gait(library, v);
  const Eigen::MatrixXd expected = 0.75 * a1 + 0.25 * a2;
  EXPECT_LT((g.domains[0].alpha - expected).cwiseAbs().maxCoeff(), 1e-15);
  // Grid speeds return the grid gait's values bit for bit.
  const GaitTable at_grid = gait::io::interpolate_gait(library, 2.0);
  EXPECT_TRUE((at_grid.domains[0].alpha.array() == a1.array()).all());
}

TEST(GaitLibrary, NoExtrapolationOutsideTheGrid) {
  const GaitLibrary library = library_of({1.0, 1.5});
  EXPECT_THROW(gait::io::interpolate_gait(library, 0.99), gait::ConfigError);
  EXPECT_THROW(gait::io::interpolate_gait(library, 1.5000001), gait::ConfigError);
  EXPECT_THROW(gait::io::interpolate_gait(library, std::nan("")), gait::ConfigError);
  EXPECT_NO_THROW(gait::io::interpolate_gait(library, 1.0));
  EXPECT_NO_THROW(gait::io::interpolate_gait(library, 1.5));
}

TEST(GaitLibrary, NeighboursOfDifferentStructureDoNotInterpolate) {
  GaitLibrary library = library_of({1.0, 1.5});
  library.gaits[1].domains[1].alpha.conservativeResize(Eigen::NoChange, 6);  // degree 5 instead of 6
  EXPECT_THROW(gait::io::interpolate_gait(library, 1.2), gait::DataError);
  library = library_of({1.0, 1.5});
  library.gaits[1].event_parameters.names[0] = "renamed";
  EXPECT_THROW(gait::io::interpolate_gait(library, 1.2), gait::DataError);
}

TEST(GaitLibrary, MergeSortsShardsAndCollapsesIdenticalDuplicates) {
  const fs::path dir = gait::test::scratch_dir("io-library-merge");
  gait::io::write_gait_library(library_of({1.5, 2.0}), dir / "shard_a.h5");
  gait::io::write_gait_table(gait_at(1.0), dir / "shard_b.h5");
  gait::io::write_gait_library(library_of({1.25, 2.0}), dir / "shard_c.h5");  // 2.0 again, same gait
  std::vector<GaitLibrary> shards;
  std::vector<std::string> names;
  for (const char* name : {"shard_a.h5", "shard_b.h5", "shard_c.h5"}) {
    shards.push_back(gait::io::read_gait_shard(dir / name));
    names.push_back(name);
  }
  const GaitLibrary merged = gait::io::merge_gait_libraries(shards, names);
  EXPECT_EQ(merged.speeds, (std::vector<double>{1.0, 1.25, 1.5, 2.0}));
  for (std::size_t i = 0; i < merged.speeds.size(); ++i)
    EXPECT_EQ(merged.gaits[i].metrics.at("speed"), merged.speeds[i]) << "gait " << i << " is not the one for its speed";
}

TEST(GaitLibrary, MergeRejectsConflictsAndForeignShards) {
  GaitLibrary a = library_of({1.0, 1.5});
  GaitLibrary b = library_of({1.5});
  b.gaits[0].domains[0].alpha(0, 0) += 1e-3;
  try {
    gait::io::merge_gait_libraries({a, b}, {"a.h5", "b.h5"});
    FAIL() << "conflicting gaits at one speed were merged";
  } catch (const gait::DataError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("1.5 m/s"), std::string::npos) << message;
    EXPECT_NE(message.find("a.h5"), std::string::npos) << message;
    EXPECT_NE(message.find("b.h5"), std::string::npos) << message;
  }
  GaitLibrary other_robot = library_of({2.0});
  other_robot.gaits[0].identity.robot_file_text += "# changed mass\n";
  EXPECT_THROW(gait::io::merge_gait_libraries({a, other_robot}, {"a.h5", "c.h5"}), gait::DataError);
  GaitLibrary other_problem = library_of({2.0});
  other_problem.gaits[0].identity.problem_name = "walking";
  EXPECT_THROW(gait::io::merge_gait_libraries({a, other_problem}, {"a.h5", "d.h5"}), gait::DataError);
}

TEST(GaitLibrary, TableShardNeedsASpeedMetric) {
  const fs::path dir = gait::test::scratch_dir("io-library-shard-speed");
  GaitTable table = gait_at(1.0);
  table.metrics = {};
  gait::io::write_gait_table(table, dir / "nospeed.h5");
  try {
    gait::io::read_gait_shard(dir / "nospeed.h5");
    FAIL() << "no exception";
  } catch (const gait::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("speed"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("nospeed.h5"), std::string::npos) << e.what();
  }
}

namespace {

gait::io::FailedSpeed failure_at(double speed, const std::string& status) {
  return {speed, status, "solver stopped at " + status + " for " + std::to_string(speed) + " m/s"};
}

// A shard in which every speed failed: only the names identify robot and problem.
GaitLibrary failures_only(const std::vector<double>& speeds) {
  const GaitTable reference = gait_at(1.0);
  GaitLibrary library;
  library.robot_name = reference.identity.robot_name;
  library.problem_name = reference.identity.problem_name;
  for (double v : speeds) library.failures.push_back(failure_at(v, "max_iterations"));
  return library;
}

}  // namespace

TEST(GaitLibrary, FailedSpeedsRoundTripWithAndWithoutGaits) {
  const fs::path dir = gait::test::scratch_dir("io-library-failures");
  GaitLibrary mixed = library_of({1.0, 1.4});
  mixed.failures = {failure_at(0.8, "max_iterations"), failure_at(1.2, "infeasible")};
  gait::io::write_gait_library(mixed, dir / "mixed.h5");
  const GaitLibrary back = gait::io::read_gait_library(dir / "mixed.h5");
  EXPECT_EQ(back.speeds, mixed.speeds);
  ASSERT_EQ(back.failures.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.failures[i].speed, mixed.failures[i].speed);
    EXPECT_EQ(back.failures[i].status, mixed.failures[i].status);
    EXPECT_EQ(back.failures[i].reason, mixed.failures[i].reason);
  }
  EXPECT_EQ(back.robot_name, mixed.gaits.front().identity.robot_name);

  const GaitLibrary none = failures_only({2.0, 2.5});
  gait::io::write_gait_library(none, dir / "none.h5");
  const GaitLibrary none_back = gait::io::read_gait_library(dir / "none.h5");
  EXPECT_TRUE(none_back.gaits.empty());
  ASSERT_EQ(none_back.failures.size(), 2u);
  EXPECT_EQ(none_back.failures[1].speed, 2.5);
  EXPECT_EQ(none_back.problem_name, none.problem_name);
  // Nothing to interpolate in a library whose every speed failed.
  EXPECT_THROW(gait::io::interpolate_gait(none_back, 2.0), gait::ConfigError);
}

TEST(GaitLibrary, InconsistentFailureRecordsAreRejected) {
  const fs::path dir = gait::test::scratch_dir("io-library-bad-failures");
  GaitLibrary at_gait_speed = library_of({1.0, 1.4});
  at_gait_speed.failures = {failure_at(1.4, "infeasible")};
  EXPECT_THROW(gait::io::write_gait_library(at_gait_speed, dir / "x.h5"), gait::DataError);
  GaitLibrary unsorted = failures_only({2.0, 1.5});
  EXPECT_THROW(gait::io::write_gait_library(unsorted, dir / "x.h5"), gait::DataError);
  GaitLibrary anonymous = failures_only({2.0});
  anonymous.robot_name.clear();
  EXPECT_THROW(gait::io::write_gait_library(anonymous, dir / "x.h5"), gait::DataError);
  GaitLibrary misnamed = library_of({1.0});
  misnamed.problem_name = "another problem";
  EXPECT_THROW(gait::io::write_gait_library(misnamed, dir / "x.h5"), gait::DataError);
  EXPECT_FALSE(fs::exists(dir / "x.h5"));
}

TEST(GaitLibrary, MergeJoinsFailuresAndDropsThoseSolvedElsewhere) {
  // Shard 1 solved 1.0 and failed 1.2 and 1.6; shard 2 failed at every speed, among them 1.0
  // (solved by shard 1) and 1.2 (failed in both: one record is kept, the first shard's).
  GaitLibrary one = library_of({1.0, 1.4});
  one.failures = {failure_at(1.2, "infeasible"), failure_at(1.6, "max_iterations")};
  const GaitLibrary two = failures_only({1.0, 1.2, 1.8});
  const GaitLibrary merged = gait::io::merge_gait_libraries({two, one}, {"two.h5", "one.h5"});
  EXPECT_EQ(merged.speeds, (std::vector<double>{1.0, 1.4}));
  std::vector<double> failed;
  for (const auto& f : merged.failures) failed.push_back(f.speed);
  EXPECT_EQ(failed, (std::vector<double>{1.2, 1.6, 1.8}));
  EXPECT_EQ(merged.failures[0].status, "max_iterations") << "the first shard's record of 1.2 m/s";

  // A failure-only shard of another robot or problem is still foreign.
  GaitLibrary foreign = failures_only({3.0});
  foreign.problem_name = "walking";
  EXPECT_THROW(gait::io::merge_gait_libraries({one, foreign}, {"one.h5", "foreign.h5"}), gait::DataError);
  foreign = failures_only({3.0});
  foreign.robot_name = "another robot";
  EXPECT_THROW(gait::io::merge_gait_libraries({foreign, one}, {"foreign.h5", "one.h5"}), gait::DataError);
}

// A gait from `gait optimize` reaches its target speed only within the speed tolerance; on the
// grid it belongs at the target, where a sweep of the same problem puts it.
TEST(GaitLibrary, TableShardIsPlacedAtItsTargetSpeed) {
  const fs::path dir = gait::test::scratch_dir("io-library-shard-target");
  GaitTable table = gait_at(1.0);
  ASSERT_EQ(table.metrics.find("target_speed"), -1) << "the synthetic table already has a target speed";
  const double achieved = table.metrics.at("speed");
  gait::io::write_gait_table(table, dir / "achieved.h5");
  EXPECT_EQ(gait::io::read_gait_shard(dir / "achieved.h5").speeds, std::vector<double>{achieved});
  table.metrics.add("target_speed", achieved * 1.007, "m/s");
  gait::io::write_gait_table(table, dir / "target.h5");
  EXPECT_EQ(gait::io::read_gait_shard(dir / "target.h5").speeds, std::vector<double>{achieved * 1.007});
}
