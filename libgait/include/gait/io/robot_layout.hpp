#pragma once
/// The robot's part of a gait table's layout, and the phase start states every writer and reader
/// of gait tables shares.
#include <optional>
#include <string>

#include <Eigen/Dense>

#include "gait/io/gait_table.hpp"
#include "gait/robot/description.hpp"

namespace gait::io {

/// Coordinate names and units (the robot file's rule, RobotDescription::coordinate_unit) and the
/// actuators as inputs in N*m, appended to `layout`.
inline void add_robot_layout(Layout& layout, const robot::RobotDescription& robot) {
  for (int j = 0; j < robot.num_coordinates(); ++j) {
    layout.coordinate_names.push_back(robot.coordinates[static_cast<size_t>(j)].name);
    layout.coordinate_units.push_back(robot.coordinate_unit(j));
  }
  for (const auto& a : robot.actuators) {
    layout.input_names.push_back(a.name);
    layout.input_units.push_back("N*m");
  }
}

/// The state (q, q̇) (2n) at the start of `phase` as the parameters "start.<phase>.q.<coordinate>"
/// and "start.<phase>.dq.<coordinate>", which gait simulate, gait optimize --init and the
/// stability pipeline read back (start_state).
inline void add_start_state(GaitTable& table, const robot::RobotDescription& robot, const std::string& phase,
                            const Eigen::VectorXd& z) {
  const int n = robot.num_coordinates();
  for (int j = 0; j < n; ++j) {
    const std::string& c = robot.coordinates[static_cast<size_t>(j)].name;
    const std::string unit = robot.coordinate_unit(j);
    table.parameters.add("start." + phase + ".q." + c, z[j], unit);
    table.parameters.add("start." + phase + ".dq." + c, z[n + j], unit + "/s");
  }
}

/// The start state of `phase` written by add_start_state, or std::nullopt if an entry is missing
/// (its name in `missing`, if given).
inline std::optional<Eigen::VectorXd> start_state(const GaitTable& table, const robot::RobotDescription& robot,
                                                  const std::string& phase, std::string* missing = nullptr) {
  const int n = robot.num_coordinates();
  Eigen::VectorXd z(2 * n);
  for (int j = 0; j < 2 * n; ++j) {
    const std::string name = "start." + phase + (j < n ? ".q." : ".dq.") +
                             robot.coordinates[static_cast<size_t>(j % n)].name;
    const Eigen::Index i = table.parameters.find(name);
    if (i < 0) {
      if (missing) *missing = name;
      return std::nullopt;
    }
    z[j] = table.parameters.values[i];
  }
  return z;
}

}  // namespace gait::io
