#pragma once
/// The robot's part of a gait table's layout, which every writer of gait tables shares.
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

}  // namespace gait::io
