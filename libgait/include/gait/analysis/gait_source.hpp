#pragma once
/// Where the stability pipeline's gait comes from, and where its results go
/// (docs/stability.md, "Gait files").
///
/// A gait is read from a gait table (HDF5, gait/io/hdf5.hpp: the robot and problem files are
/// embedded verbatim, the parameter vector is stored as parameters "p.<entry>") or from a
/// problem or gait file (TOML, gait/hzd/problem.hpp). The pipeline's results are written into
/// the table's fixed_point, full_order_map, restricted_map and lqr parts.
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>

#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"
#include "gait/analysis/settings.hpp"
#include "gait/hzd/problem.hpp"
#include "gait/io/gait_table.hpp"
#include "gait/robot/robot.hpp"

namespace gait::analysis {

struct GaitSource {
  std::string path;        ///< the file given
  bool from_table = false; ///< an HDF5 gait table (else a TOML problem or gait file)
  io::GaitTable table;     ///< read from the file, or built from the TOML gait
  hzd::Problem problem;    ///< the closed loop and plant
  Eigen::VectorXd parameters;  ///< the gait's full parameter vector
  int start_domain = -1;       ///< a state to simulate from (the gait's initial state)
  Eigen::VectorXd start_state;
  std::string robot_text, problem_text;  ///< the files verbatim
  std::shared_ptr<const robot::Robot> robot;  ///< the design robot (mass matrix for pushes)
  AnalysisSettings settings;   ///< the problem file's pipeline sections
};

/// Loads a gait. Throws gait::NoInputError for a missing file, gait::DataError for a malformed
/// one (also: a table without the parameter entries "p.<entry>" of every closed-loop parameter),
/// and what gait::hzd::load_problem throws.
GaitSource load_gait_source(const std::string& path);

/// The minimal gait table of a TOML gait (identity with both files, layout, domains with the
/// Bézier coefficients, "p.<entry>" parameters, event parameters), so that results can be stored.
io::GaitTable make_gait_table(const GaitSource& source);
/// The same for the closed loop of `problem` at parameters `p`, with the files' verbatim texts;
/// `context` names the source in a validation error.
io::GaitTable make_gait_table(const hzd::Problem& problem, const Eigen::VectorXd& p, const std::string& problem_text,
                              const std::string& robot_text, const std::string& context);

/// Stores the orbit (fixed point on its section, full-order and restricted maps with their FD
/// twins and eigenvalues) in the table.
void store_orbit(io::GaitTable& table, const PeriodicOrbit& orbit);
/// Stores Γ^β (A_ξ, B_ξ, K, Q, R, closed-loop eigenvalues, Riccati residual) in the table.
void store_lqr(io::GaitTable& table, const EventLqr& design);

/// Finds the gait's periodic orbit on `section`: Newton from the table's stored fixed point when
/// it lies on that section with the same coordinates, otherwise from the gait's initial state
/// after settle_steps map applications (StabilitySettings).
PeriodicOrbit find_gait_orbit(const GaitSource& source, const std::string& section, OrbitOptions options);

/// A plant of the robot file with body masses or spring stiffnesses scaled (validation cases
/// body_mass, spring_stiffness). Throws gait::ConfigError for an unknown body or spring.
std::shared_ptr<const hzd::HybridPlant> scaled_plant(const std::string& robot_text, const ValidationCase& change);

}  // namespace gait::analysis
