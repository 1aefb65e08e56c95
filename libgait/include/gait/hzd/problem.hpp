#pragma once
/// A problem file (docs/hzd-controller.md) loaded into a closed loop and a gait:
///   [robot]        file = robot file, relative to the problem file
///   [controller]   gait/hzd/controller_description.hpp
///   [initial_gait] or [gait]   gait/hzd/gait.hpp ([gait] wins when both are present)
/// A gait file is a TOML file with `problem = "<problem file>"` (relative to the gait file) and a
/// [gait] section; loading it loads the problem and takes the gait from the gait file. Sections
/// of the optimiser (added by gait/opt) are ignored here.
#include <memory>
#include <string>

#include "gait/hzd/closed_loop.hpp"
#include "gait/hzd/gait.hpp"
#include "gait/hzd/plant.hpp"

namespace gait::hzd {

/// The open-loop hybrid model of a robot file as a HybridPlant (gait::hybrid::HybridModel behind
/// it). Throws as gait::robot::load_robot and the hybrid-model loader.
std::shared_ptr<const HybridPlant> load_plant(const std::string& robot_file);

struct Problem {
  std::string file;        ///< the problem file
  std::string gait_file;   ///< where the gait was read from (the problem or a gait file)
  std::string robot_file;  ///< resolved path of the robot file
  std::shared_ptr<const HybridPlant> plant;
  std::shared_ptr<const ClosedLoop> closed_loop;
  Gait gait;
};

/// Loads a problem file or a gait file (see above). Throws gait::NoInputError for a missing file,
/// gait::DataError for a malformed one (naming file, line, key and reason), gait::ConfigError if
/// the controller does not fit the robot.
Problem load_problem(const std::string& path, const ClosedLoopOptions& options = {});

/// The same from the verbatim texts of a problem file and of its robot file, as a gait table
/// embeds them (gait/io/gait_table.hpp, Identity): the problem's [robot] file is the given robot
/// text. `label` (e.g. the gait table's path) names the source in Problem::file and in error
/// messages. Throws gait::DataError for empty texts and as load_problem() otherwise (same exit
/// codes, messages prefixed by the label).
Problem load_problem_from_text(const std::string& problem_text, const std::string& robot_text,
                               const std::string& label, const ClosedLoopOptions& options = {});

}  // namespace gait::hzd
