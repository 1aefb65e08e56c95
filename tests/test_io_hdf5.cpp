// Gait tables in HDF5: exact round trips, readable by stock tools, damaged and foreign files
// reported with the file and the reason, atomic writes.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>
#include <hdf5.h>
#include <signal.h>
#include <sys/resource.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/io/robot_layout.hpp"
#include "gait/robot/description.hpp"
#include "paths.hpp"
#include "test_io_compare.hpp"
#include "test_io_synthetic_table.hpp"

namespace fs = std::filesystem;
using gait::io::GaitTable;
using gait::test::synthetic_gait_table;
using gait::test::table_differences;

namespace {

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void write_bytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

/// Files in `dir` other than `keep`: a failed write must leave no temporary file behind.
std::vector<std::string> other_files(const fs::path& dir, const std::vector<std::string>& keep) {
  std::vector<std::string> others;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (std::find(keep.begin(), keep.end(), name) == keep.end()) others.push_back(name);
  }
  return others;
}

/// Expects `read_gait_table(path)` to throw a DataError whose message contains every fragment.
void expect_data_error(const fs::path& path, const std::vector<std::string>& fragments) {
  try {
    gait::io::read_gait_table(path);
    ADD_FAILURE() << "reading " << path << " did not throw";
  } catch (const gait::DataError& e) {
    EXPECT_EQ(e.code(), gait::ExitCode::data_error);
    for (const auto& fragment : fragments)
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
          << "message '" << e.what() << "' lacks '" << fragment << "'";
  } catch (const std::exception& e) {
    ADD_FAILURE() << "reading " << path << " threw a non-DataError: " << e.what();
  }
}

/// Opens a copy of a good file read-write with the raw HDF5 API for surgery.
class RawFile {
 public:
  explicit RawFile(const fs::path& path) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    id_ = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  }
  ~RawFile() {
    if (id_ >= 0) H5Fclose(id_);
  }
  hid_t id() const { return id_; }

  void replace_int_attribute(const char* object, const char* name, long long value) {
    ASSERT_GE(H5Adelete_by_name(id_, object, name, H5P_DEFAULT), 0);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t attr = H5Acreate_by_name(id_, object, name, H5T_STD_I64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(attr, 0);
    ASSERT_GE(H5Awrite(attr, H5T_NATIVE_LLONG, &value), 0);
    H5Aclose(attr);
    H5Sclose(space);
  }

 private:
  hid_t id_ = -1;
};

/// A minimal foreign HDF5 file: root attribute `schema` (if given) and nothing else.
void write_foreign_file(const fs::path& path, const char* schema) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  if (schema) {
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, std::strlen(schema) + 1);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t attr = H5Acreate2(file, "schema", type, space, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(attr, type, schema);
    H5Aclose(attr);
    H5Sclose(space);
    H5Tclose(type);
  }
  H5Fclose(file);
}

std::string run_and_capture(const std::string& command) {
  std::string output;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char buffer[4096];
    std::size_t n;
    while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) output.append(buffer, n);
    pclose(pipe);
  }
  return output;
}

}  // namespace

TEST(GaitTableHdf5, FullTableRoundTripsExactly) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-roundtrip");
  const GaitTable table = synthetic_gait_table();
  const fs::path path = dir / "gait.h5";
  gait::io::write_gait_table(table, path);
  const GaitTable back = gait::io::read_gait_table(path);
  const auto differences = table_differences(table, back);
  EXPECT_TRUE(differences.empty()) << gait::test::join_lines(differences);
  EXPECT_TRUE(other_files(dir, {"gait.h5"}).empty()) << "temporary file left behind";
}

// A phase start written with add_start_state comes back bitwise through the file; a table
// without one of its entries gives none and names the entry.
TEST(GaitTableHdf5, StartStatesRoundTripAndAMissingEntryIsNamed) {
  const auto robot = gait::robot::parse_robot_file(gait::test::source_path("data/robots/mabel.toml"));
  const int n = robot.num_coordinates();
  Eigen::VectorXd z(2 * n);
  for (int j = 0; j < 2 * n; ++j) z[j] = 0.1 * (j + 1) - 1.0 / 3.0;
  GaitTable table = synthetic_gait_table();
  gait::io::add_start_state(table, robot, "flight", z);
  const fs::path path = fs::path(gait::test::scratch_dir("io_hdf5_start")) / "start.h5";
  gait::io::write_gait_table(table, path);
  const GaitTable back = gait::io::read_gait_table(path);
  const auto read = gait::io::start_state(back, robot, "flight");
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(*read, z);
  EXPECT_FALSE(gait::io::start_state(back, robot, "stance").has_value());

  GaitTable partial;
  for (size_t i = 0; i < back.parameters.names.size(); ++i)
    if (back.parameters.names[i] != "start.flight.dq.p_v")
      partial.parameters.add(back.parameters.names[i], back.parameters.values[static_cast<Eigen::Index>(i)],
                             back.parameters.units[i]);
  std::string missing;
  EXPECT_FALSE(gait::io::start_state(partial, robot, "flight", &missing).has_value());
  EXPECT_EQ(missing, "start.flight.dq.p_v");
}

TEST(GaitTableHdf5, TableWithoutOptionalPartsRoundTrips) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-minimal");
  gait::test::SyntheticOptions options;
  options.with_stability = options.with_lqr = options.with_solver = options.with_trajectories = false;
  GaitTable table = synthetic_gait_table(options);
  table.parameters = {};
  table.event_parameters = {};
  table.limits = {};
  table.layout.stick_links.clear();
  table.layout.stick_point_names.clear();
  table.domains[0].subphases.clear();
  table.identity.robot_file_text.clear();
  const fs::path path = dir / "minimal.h5";
  gait::io::write_gait_table(table, path);
  const GaitTable back = gait::io::read_gait_table(path);
  EXPECT_FALSE(back.lqr || back.fixed_point || back.restricted_map || back.full_order_map || back.solver);
  EXPECT_TRUE(back.trajectories.empty());
  const auto differences = table_differences(table, back);
  EXPECT_TRUE(differences.empty()) << gait::test::join_lines(differences);
}

TEST(GaitTableHdf5, NonAsciiAndSpecialValuesSurvive) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-special");
  GaitTable table = synthetic_gait_table();
  table.identity.problem_file_text = "# Grüße, θ⁺ → θ⁻\nline with \"quotes\" and \\ backslash\n";
  table.metrics.add("tiny", 4.9406564584124654e-324, "1");
  table.metrics.add("huge", 1.7976931348623157e308, "1");
  table.metrics.add("negative_zero", -0.0, "1");
  const fs::path path = dir / "special.h5";
  gait::io::write_gait_table(table, path);
  const GaitTable back = gait::io::read_gait_table(path);
  const auto differences = table_differences(table, back);
  EXPECT_TRUE(differences.empty()) << gait::test::join_lines(differences);
  EXPECT_TRUE(std::signbit(back.metrics.at("negative_zero")));
}

TEST(GaitTableHdf5, WritingTwiceGivesIdenticalBytes) {
  // No time stamps in object headers: the same table gives the same file, so files can be
  // compared and cached by content.
  const fs::path dir = gait::test::scratch_dir("io-hdf5-reproducible");
  const GaitTable table = synthetic_gait_table();
  gait::io::write_gait_table(table, dir / "a.h5");
  // HDF5 time stamps have a resolution of one second: write the second file in another second.
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  gait::io::write_gait_table(table, dir / "b.h5");
  EXPECT_EQ(read_bytes(dir / "a.h5"), read_bytes(dir / "b.h5"));
}

TEST(GaitTableHdf5, MissingFileIsNoInput) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-missing");
  try {
    gait::io::read_gait_table(dir / "nope.h5");
    FAIL() << "no exception";
  } catch (const gait::NoInputError& e) {
    EXPECT_EQ(e.code(), gait::ExitCode::no_input);
    EXPECT_NE(std::string(e.what()).find("nope.h5"), std::string::npos);
  }
  EXPECT_THROW(gait::io::read_gait_table(dir), gait::NoInputError);
}

TEST(GaitTableHdf5, NonHdf5FilesAreDataErrors) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-not-hdf5");
  write_bytes(dir / "text.h5", "speed = 1.34\nthis is a TOML file, not HDF5\n");
  expect_data_error(dir / "text.h5", {"text.h5", "not an HDF5 file"});
  write_bytes(dir / "empty.h5", "");
  expect_data_error(dir / "empty.h5", {"empty.h5", "not an HDF5 file"});
}

TEST(GaitTableHdf5, TruncatedFilesAreDataErrors) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-truncated");
  gait::io::write_gait_table(synthetic_gait_table(), dir / "good.h5");
  const std::string bytes = read_bytes(dir / "good.h5");
  ASSERT_GT(bytes.size(), 4096u);
  write_bytes(dir / "half.h5", bytes.substr(0, bytes.size() / 2));
  expect_data_error(dir / "half.h5", {"half.h5", "truncated"});
  for (std::size_t length : {std::size_t{4}, std::size_t{48}, std::size_t{200}, bytes.size() - 1}) {
    write_bytes(dir / "cut.h5", bytes.substr(0, length));
    SCOPED_TRACE("truncated to " + std::to_string(length) + " bytes");
    expect_data_error(dir / "cut.h5", {"cut.h5"});
  }
}

TEST(GaitTableHdf5, FlippedByteInRawDataIsCaughtByChecksum) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-flip-data");
  const GaitTable table = synthetic_gait_table();
  gait::io::write_gait_table(table, dir / "good.h5");
  std::string bytes = read_bytes(dir / "good.h5");
  // Locate the raw data of the stance alpha by its first two values, stored row-major.
  const double first[2] = {table.domains[0].alpha(0, 0), table.domains[0].alpha(0, 1)};
  const std::string pattern(reinterpret_cast<const char*>(first), sizeof first);
  const std::size_t at = bytes.find(pattern);
  ASSERT_NE(at, std::string::npos) << "alpha(0,0), alpha(0,1) not found contiguously: not row-major?";
  bytes[at + 3] = static_cast<char>(bytes[at + 3] ^ 0x10);
  write_bytes(dir / "flipped.h5", bytes);
  expect_data_error(dir / "flipped.h5", {"flipped.h5", "/domains/stance/alpha", "checksum"});
}

TEST(GaitTableHdf5, NoFlippedByteIsSilentlyAccepted) {
  // Flip one byte at positions spread over the whole file: each read either reports a DataError
  // or returns exactly the original table (a flip in unused space); it never returns other data.
  const fs::path dir = gait::test::scratch_dir("io-hdf5-flip-sweep");
  const GaitTable table = synthetic_gait_table();
  gait::io::write_gait_table(table, dir / "good.h5");
  const std::string bytes = read_bytes(dir / "good.h5");
  const std::size_t positions = 250;
  int detected = 0, harmless = 0;
  for (std::size_t k = 0; k < positions; ++k) {
    const std::size_t at = k * (bytes.size() - 1) / (positions - 1);
    std::string damaged = bytes;
    damaged[at] = static_cast<char>(damaged[at] ^ 0x5a);
    write_bytes(dir / "damaged.h5", damaged);
    try {
      const GaitTable back = gait::io::read_gait_table(dir / "damaged.h5");
      const auto differences = table_differences(table, back);
      EXPECT_TRUE(differences.empty()) << "byte " << at << " flipped, read silently as other data:\n"
                                       << gait::test::join_lines(differences);
      ++harmless;
    } catch (const gait::DataError& e) {
      EXPECT_NE(std::string(e.what()).find("damaged.h5"), std::string::npos) << e.what();
      ++detected;
    }
  }
  std::cout << "flipped bytes: " << detected << " detected, " << harmless << " harmless of " << positions << "\n";
  EXPECT_GT(detected, static_cast<int>(positions * 9 / 10));
}

TEST(GaitTableHdf5, WrongSchemaIsDataError) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-schema");
  write_foreign_file(dir / "other.h5", "nwb-2.0");
  expect_data_error(dir / "other.h5", {"other.h5", "schema", "nwb-2.0", "gait-table"});
  write_foreign_file(dir / "bare.h5", nullptr);
  expect_data_error(dir / "bare.h5", {"bare.h5", "missing attribute 'schema'"});
}

TEST(GaitTableHdf5, UnsupportedSchemaVersionIsDataError) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-version");
  gait::io::write_gait_table(synthetic_gait_table(), dir / "future.h5");
  {
    RawFile raw(dir / "future.h5");
    ASSERT_GE(raw.id(), 0);
    raw.replace_int_attribute("/", "schema_version", gait::io::kGaitTableSchemaVersion + 1);
  }
  expect_data_error(dir / "future.h5", {"future.h5", "schema_version " + std::to_string(gait::io::kGaitTableSchemaVersion + 1), "not supported"});
}

TEST(GaitTableHdf5, MissingRequiredPartsNameThePathInTheFile) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-missing-parts");
  gait::io::write_gait_table(synthetic_gait_table(), dir / "good.h5");
  const struct {
    const char* link;
    const char* message;
  } cases[] = {{"/domains/stance/alpha", "/domains/stance/alpha: missing dataset"},
               {"/trajectories/1_flight/q", "/trajectories/1_flight/q: missing dataset"},
               {"/layout", "/layout: missing group"},
               {"/lqr/K", "/lqr/K: missing dataset"}};
  for (const auto& c : cases) {
    SCOPED_TRACE(c.link);
    fs::copy_file(dir / "good.h5", dir / "cut.h5", fs::copy_options::overwrite_existing);
    {
      RawFile raw(dir / "cut.h5");
      ASSERT_GE(H5Ldelete(raw.id(), c.link, H5P_DEFAULT), 0);
    }
    expect_data_error(dir / "cut.h5", {"cut.h5", c.message});
  }
  // Optional parts may be missing: a table without /lqr reads fine.
  fs::copy_file(dir / "good.h5", dir / "no_lqr.h5", fs::copy_options::overwrite_existing);
  {
    RawFile raw(dir / "no_lqr.h5");
    ASSERT_GE(H5Ldelete(raw.id(), "/lqr", H5P_DEFAULT), 0);
  }
  EXPECT_FALSE(gait::io::read_gait_table(dir / "no_lqr.h5").lqr.has_value());
}

TEST(GaitTableHdf5, InconsistentShapesInTheFileAreDataErrors) {
  // A file whose flight alpha has 3 rows for 4 output names: the shape check names the domain.
  const fs::path dir = gait::test::scratch_dir("io-hdf5-shapes");
  const GaitTable table = synthetic_gait_table();
  gait::io::write_gait_table(table, dir / "bad.h5");
  {
    RawFile raw(dir / "bad.h5");
    ASSERT_GE(H5Ldelete(raw.id(), "/domains/flight/alpha", H5P_DEFAULT), 0);
    const hsize_t dims[2] = {3, 7};
    const double zeros[21] = {};
    const hid_t space = H5Screate_simple(2, dims, nullptr);
    const hid_t ds = H5Dcreate2(raw.id(), "/domains/flight/alpha", H5T_IEEE_F64LE, space, H5P_DEFAULT,
                                H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(ds, 0);
    H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros);
    // Variable-length strings here (as h5py writes them) also exercise that reader path.
    std::vector<const char*> names;
    for (const auto& name : table.domains[1].output_names) names.push_back(name.c_str());
    const hid_t vtype = H5Tcopy(H5T_C_S1);
    H5Tset_size(vtype, H5T_VARIABLE);
    const hsize_t count[1] = {names.size()};
    const hid_t aspace = H5Screate_simple(1, count, nullptr);
    for (const char* attr_name : {"output_names", "units"}) {
      const hid_t attr = H5Acreate2(ds, attr_name, vtype, aspace, H5P_DEFAULT, H5P_DEFAULT);
      H5Awrite(attr, vtype, names.data());
      H5Aclose(attr);
    }
    H5Sclose(aspace);
    H5Tclose(vtype);
    H5Dclose(ds);
    H5Sclose(space);
  }
  expect_data_error(dir / "bad.h5", {"bad.h5", "domain 'flight' alpha", "3×7", "expected 4×"});
}

TEST(GaitTableHdf5, FailedWriteLeavesExistingFileByteIdentical) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-atomic");
  const fs::path path = dir / "gait.h5";
  gait::test::SyntheticOptions small;
  small.with_trajectories = false;
  gait::io::write_gait_table(synthetic_gait_table(small), path);
  const std::string before = read_bytes(path);

  // 1. Writing fails part-way: the file-size limit makes writes beyond 64 kB fail (EFBIG), as
  //    a full disk would.
  gait::test::SyntheticOptions big;
  big.stance_samples = 4000;
  big.flight_samples = 3000;
  const GaitTable large = synthetic_gait_table(big);
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto saved_handler = signal(SIGXFSZ, SIG_IGN);
  rlimit limited = saved;
  limited.rlim_cur = 64 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &limited), 0);
  bool threw_output_error = false;
  try {
    gait::io::write_gait_table(large, path);
  } catch (const gait::OutputError& e) {
    threw_output_error = true;
    EXPECT_NE(std::string(e.what()).find("gait.h5"), std::string::npos) << e.what();
  } catch (...) {
  }
  setrlimit(RLIMIT_FSIZE, &saved);
  signal(SIGXFSZ, saved_handler);
  EXPECT_TRUE(threw_output_error);
  EXPECT_EQ(read_bytes(path), before);
  EXPECT_TRUE(other_files(dir, {"gait.h5"}).empty()) << "temporary file left behind";

  // 2. A name that cannot be stored is found while building the file: same guarantee.
  GaitTable bad_name = synthetic_gait_table(small);
  bad_name.trajectories.push_back(synthetic_gait_table().trajectories.front());
  bad_name.trajectories.back().name = "a/b";
  EXPECT_THROW(gait::io::write_gait_table(bad_name, path), gait::DataError);
  EXPECT_EQ(read_bytes(path), before);
  EXPECT_TRUE(other_files(dir, {"gait.h5"}).empty());

  // 3. A successful write replaces the file.
  gait::io::write_gait_table(synthetic_gait_table(), path);
  EXPECT_NE(read_bytes(path), before);
  EXPECT_EQ(gait::io::read_gait_table(path).trajectories.size(), 2u);
}

TEST(GaitTableHdf5, OutputInMissingDirectoryIsCantCreate) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-cant-create");
  try {
    gait::io::write_gait_table(synthetic_gait_table(), dir / "no" / "such" / "gait.h5");
    FAIL() << "no exception";
  } catch (const gait::OutputError& e) {
    EXPECT_EQ(e.code(), gait::ExitCode::cant_create);
    EXPECT_NE(std::string(e.what()).find("gait.h5"), std::string::npos) << e.what();
  }
}

TEST(GaitTableHdf5, InvalidTableIsRejectedBeforeWriting) {
  const fs::path dir = gait::test::scratch_dir("io-hdf5-invalid");
  GaitTable table = synthetic_gait_table();
  table.domains[0].alpha.conservativeResize(2, Eigen::NoChange);  // 2 rows for 3 outputs
  EXPECT_THROW(gait::io::write_gait_table(table, dir / "x.h5"), gait::DataError);
  EXPECT_FALSE(fs::exists(dir / "x.h5"));
  table = synthetic_gait_table();
  table.trajectories[1].domain = "no-such-domain";
  EXPECT_THROW(gait::io::write_gait_table(table, dir / "x.h5"), gait::DataError);
  table = synthetic_gait_table();
  table.domains[0].subphases[1].theta_begin += 0.01;  // gap between the subphases
  EXPECT_THROW(gait::io::write_gait_table(table, dir / "x.h5"), gait::DataError);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(GaitTableHdf5, StockH5dumpReadsTheFile) {
  if (!fs::exists("/usr/bin/h5dump")) GTEST_SKIP() << "h5dump not installed (Debian package hdf5-tools)";
  const fs::path dir = gait::test::scratch_dir("io-hdf5-h5dump");
  const GaitTable table = synthetic_gait_table();
  const fs::path path = dir / "gait.h5";
  gait::io::write_gait_table(table, path);

  const std::string header = run_and_capture("/usr/bin/h5dump -H " + path.string() + " 2>&1");
  EXPECT_NE(header.find("ATTRIBUTE \"schema\""), std::string::npos) << header.substr(0, 2000);
  const std::string schema = run_and_capture("/usr/bin/h5dump -a /schema " + path.string() + " 2>&1");
  EXPECT_NE(schema.find("\"gait-table\""), std::string::npos) << schema;
  EXPECT_NE(header.find("GROUP \"trajectories\""), std::string::npos);
  EXPECT_NE(header.find("DATASET \"alpha\""), std::string::npos);
  EXPECT_NE(header.find("H5T_IEEE_F64LE"), std::string::npos);

  const std::string names = run_and_capture("/usr/bin/h5dump -a /layout/coordinate_names " + path.string() + " 2>&1");
  for (const auto& name : table.layout.coordinate_names)
    EXPECT_NE(names.find("\"" + name + "\""), std::string::npos) << names;

  // The numbers h5dump prints for alpha, in its own order, are α row by row: shape
  // [outputs, coefficients] and row-major storage, independently of our reader.
  const gait::io::Domain& stance = table.domains[0];
  const std::string dump =
      run_and_capture("/usr/bin/h5dump -m %.17g -d /domains/stance/alpha " + path.string() + " 2>&1");
  const std::string shape = "( " + std::to_string(stance.alpha.rows()) + ", " + std::to_string(stance.alpha.cols()) + " )";
  EXPECT_NE(dump.find(shape), std::string::npos) << dump;
  const std::size_t data_at = dump.find("DATA {");
  ASSERT_NE(data_at, std::string::npos) << dump;
  const std::size_t data_end = dump.find('}', data_at + 6);
  ASSERT_NE(data_end, std::string::npos);
  std::string data = dump.substr(data_at + 6, data_end - data_at - 6);
  data = std::regex_replace(data, std::regex(R"(\(\d+,\d+\):)"), " ");
  std::vector<double> values;
  std::istringstream stream(std::regex_replace(data, std::regex(","), " "));
  for (std::string token; stream >> token;) {
    try {
      values.push_back(std::stod(token));
    } catch (...) {
    }
  }
  ASSERT_GE(values.size(), static_cast<std::size_t>(stance.alpha.size()));
  for (Eigen::Index i = 0; i < stance.alpha.rows(); ++i)
    for (Eigen::Index k = 0; k < stance.alpha.cols(); ++k)
      EXPECT_EQ(values[static_cast<std::size_t>(i * stance.alpha.cols() + k)], stance.alpha(i, k))
          << "alpha(" << i << ", " << k << ")";
}
