// Writes the gait-table fixtures used by the command-line tests (tests/cli/export*.sh,
// tests/cli/plot*.sh) and checks that each reads back. The scripts run this executable first
// with GAIT_IO_FIXTURE_DIR set to their own directory; run alone (by CTest) it writes into
// BINARY_DIR/test-scratch/io-fixture-PID.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "gait/errors.hpp"
#include "gait/io/gait_library.hpp"
#include "gait/io/hdf5.hpp"
#include "paths.hpp"
#include "test_io_compare.hpp"
#include "test_io_synthetic_table.hpp"

namespace fs = std::filesystem;

namespace {

fs::path fixture_dir() {
  if (const char* dir = std::getenv("GAIT_IO_FIXTURE_DIR")) {
    fs::create_directories(dir);
    return dir;
  }
  return gait::test::scratch_dir("io-fixture");
}

gait::io::GaitTable small_gait(double speed) {
  gait::test::SyntheticOptions options;
  options.speed = speed;
  options.stance_samples = 10;
  options.flight_samples = 6;
  return gait::test::synthetic_gait_table(options);
}

}  // namespace

TEST(IoFixture, WritesTheCommandLineFixtures) {
  const fs::path dir = fixture_dir();
  const gait::io::GaitTable full = gait::test::synthetic_gait_table();
  gait::io::write_gait_table(full, dir / "gait.h5");
  EXPECT_TRUE(gait::test::table_differences(full, gait::io::read_gait_table(dir / "gait.h5")).empty());

  gait::test::SyntheticOptions bare_options;
  bare_options.with_stability = bare_options.with_lqr = bare_options.with_trajectories = false;
  gait::io::write_gait_table(gait::test::synthetic_gait_table(bare_options), dir / "bare.h5");
  EXPECT_FALSE(gait::io::read_gait_table(dir / "bare.h5").lqr.has_value());

  gait::io::GaitLibrary shard_a;
  for (double v : {1.0, 1.2}) {
    shard_a.speeds.push_back(v);
    shard_a.gaits.push_back(small_gait(v));
  }
  gait::io::write_gait_library(shard_a, dir / "shard_a.h5");
  gait::io::write_gait_table(small_gait(1.4), dir / "shard_b.h5");
  gait::io::GaitTable conflicting = small_gait(1.2);
  conflicting.domains[0].alpha(0, 0) += 0.01;
  gait::io::write_gait_table(conflicting, dir / "shard_conflict.h5");
  EXPECT_EQ(gait::io::read_gait_shard(dir / "shard_b.h5").speeds, std::vector<double>{1.4});

  // Damaged inputs: a truncated copy of a real table and a text file.
  std::ifstream in(dir / "gait.h5", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(dir / "truncated.h5", std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  std::ofstream(dir / "not_hdf5.h5") << "this is not an HDF5 file\n";
  EXPECT_THROW(gait::io::read_gait_table(dir / "truncated.h5"), gait::DataError);
  EXPECT_THROW(gait::io::read_gait_table(dir / "not_hdf5.h5"), gait::DataError);
}
