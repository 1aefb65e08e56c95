#pragma once
// Internal: helpers shared by the readers of problem and gait files (controller section, gait
// section). They reuse the robot files' checked TOML reader so that every error reads
// "<file>:<line>: <key path>: <reason>".
#include <initializer_list>
#include <string>

#include "../robot/toml_reader.hpp"
#include "gait/robot/description.hpp"

namespace gait::hzd {

/// Throws gait::DataError naming the first key of the table that is not in `allowed`.
void check_keys(const robot::detail::TableReader& table, std::initializer_list<const char*> allowed);

/// Resolves coordinate names and [transmission.define] names of the robot to linear combinations.
robot::detail::CombinationResolver make_resolver(const robot::RobotDescription& robot);

}  // namespace gait::hzd
