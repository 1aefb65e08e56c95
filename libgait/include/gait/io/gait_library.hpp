#pragma once
/// Gait libraries: gaits of one robot and problem on a grid of speeds, in one HDF5 file, as
/// HZD controllers (Cassie, ATRIAS) use them to pick or interpolate a gait for a commanded speed.
///
/// File layout (docs/gait-table.md, "Gait libraries"): root attributes `schema = "gait-library"`,
/// `schema_version`; `/library/speeds` [N] (m/s, strictly increasing); `/library/gaits/<i>` for
/// i = 0..N−1, each group laid out exactly like the root of a gait-table file; optionally
/// `/library/failures` (grid speeds whose optimisation gave no accepted gait, see `gait sweep`).
#include <filesystem>
#include <string>
#include <vector>

#include "gait/io/gait_table.hpp"

namespace gait::io {

inline constexpr const char* kGaitLibrarySchema = "gait-library";
inline constexpr int kGaitLibrarySchemaVersion = 1;

/// A grid speed at which no accepted gait was found (the solve did not converge, a check failed,
/// the model threw, or the worker process died). Recorded so that a sweep's gaps are visible
/// and can be re-run; never interpolated.
struct FailedSpeed {
  double speed = 0.0;   ///< m/s
  std::string status;   ///< short machine-readable cause, e.g. the solver status "max_iterations"
  std::string reason;   ///< what went wrong, in words
};

/// gaits[i] is the gait at speeds[i] (m/s). `failures` are sorted by speed and share no speed
/// with `speeds`. `robot_name` and `problem_name` name the library's robot and problem; they are
/// needed when there is no gait (a shard whose every speed failed) and, when there are gaits,
/// may be left empty (they are then taken from the first gait) or must equal the gaits' names.
struct GaitLibrary {
  std::vector<double> speeds;
  std::vector<GaitTable> gaits;
  std::vector<FailedSpeed> failures;
  std::string robot_name;
  std::string problem_name;
};

/// The robot and problem names of a library: those of its first gait, else its own fields.
std::string library_robot_name(const GaitLibrary& library);
std::string library_problem_name(const GaitLibrary& library);

/// Checks a library: at least one gait or failure, one speed per gait, speeds finite and strictly
/// increasing, every gait valid (validate()) and of the same robot (name and file text) and
/// problem (name); failure speeds finite, strictly increasing and not at a gait's speed; robot
/// and problem names known. Throws gait::DataError "<context>: <reason>".
void validate_library(const GaitLibrary& library, const std::string& context);

/// Writes atomically (see write_gait_table()). Throws gait::DataError for an invalid library,
/// gait::OutputError if the file cannot be created or written.
void write_gait_library(const GaitLibrary& library, const std::filesystem::path& path);

/// Reads a gait-library file. Errors as read_gait_table(); a gait-table file is a DataError
/// (wrong schema) here.
GaitLibrary read_gait_library(const std::filesystem::path& path);

/// Reads a shard for merging: a gait-library file as is, or a gait-table file as a library of
/// one gait at its metric "target_speed" (written by gait optimize), else its metric "speed"
/// (DataError if it has neither).
GaitLibrary read_gait_shard(const std::filesystem::path& path);

/// Merges shards into one library sorted by speed. Shards must share the robot (name and file
/// text) and the problem name (problem texts may differ: they carry the target speed). A speed
/// may occur in several shards only with the same gait (every field equal except the creation
/// time; speeds within 1e-9 relative count as the same); otherwise gait::DataError naming
/// the speed and the two shards. `shard_names` (same length as `shards`) name them in messages.
/// Failures are joined too: a failed speed that another shard solved is dropped (a re-run
/// filled the gap), and of several failures at one speed the first shard's is kept.
GaitLibrary merge_gait_libraries(const std::vector<GaitLibrary>& shards,
                                 const std::vector<std::string>& shard_names);

/// The gait at `speed`, interpolated linearly in speed between the two neighbouring grid gaits
/// v_i ≤ speed ≤ v_{i+1}: with w = (speed − v_i)/(v_{i+1} − v_i), every Bézier coefficient,
/// θ⁺, θ⁻, phase offset, subphase switch values and parameters, the named parameters, event
/// parameters, metrics and limits become (1 − w)·x_i + w·x_{i+1}; at a grid speed the grid gait's
/// values are returned exactly. The result keeps identity, layout and names of gait i and drops
/// what does not interpolate (trajectories, fixed point, Poincaré analyses, LQR, solver).
/// Throws gait::ConfigError if `speed` lies outside [v_0, v_{N−1}] (no extrapolation) or the
/// library has no gait, and
/// gait::DataError if the two neighbours differ in structure (domains, output names, degrees,
/// phase-variable coefficients, parameter names).
GaitTable interpolate_gait(const GaitLibrary& library, double speed);

/// True if the two tables are equal in every field, ignoring Identity::created.
bool same_gait(const GaitTable& a, const GaitTable& b);

}  // namespace gait::io
