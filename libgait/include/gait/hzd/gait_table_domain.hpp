#pragma once
/// A closed-loop domain as a gait table records it (docs/gait-table.md, "domains"): shared by every
/// writer of gait tables (gait optimize, gait simulate, the stability pipeline).
#include <Eigen/Dense>
#include <string>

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

}  // namespace gait::hzd
