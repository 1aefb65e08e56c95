#pragma once
/// A closed-loop domain as a gait table records it (docs/gait-table.md, "domains"): shared by every
/// writer of gait tables (gait optimize, gait simulate, the stability pipeline).
#include <Eigen/Dense>
#include <string>
#include <vector>

#include "gait/hzd/closed_loop.hpp"
#include "gait/io/gait_table.hpp"
#include "gait/robot/description.hpp"

namespace gait::hzd {

/// The unit of a linear combination of the coordinates: "m" if it reads a length, else "rad".
std::string combination_unit(const robot::RobotDescription& robot, const Eigen::VectorXd& coefficients);

/// The domain `controller` of `loop` at parameters p: its phase variable, θ±, output names and
/// Bézier coefficients, and, when it has subphases or virtual compliances, each subphase's θ range
/// with its (k_vc, q̄) per compliance.
io::Domain gait_table_domain(const ClosedLoop& loop, const DomainControllerDescription& controller,
                             const Eigen::VectorXd& p);

/// What a gait table says of where it came from.
struct GaitTableOrigin {
  std::string robot_text;    ///< the robot file verbatim
  std::string problem_file;  ///< its stem names the problem
  std::string problem_text;  ///< the problem file verbatim
};

/// The part of a gait table that follows from the closed loop and its parameters p alone, the same
/// for every writer: identity (created now), robot layout, the `domains` in the order given, p.*,
/// the β event parameters, and the robot file's torque and coordinate limits.
io::GaitTable gait_table_of(const ClosedLoop& loop, const Eigen::VectorXd& p,
                            const std::vector<const DomainControllerDescription*>& domains,
                            const GaitTableOrigin& origin);

}  // namespace gait::hzd
