#pragma once
#include <string>

namespace gait::solvers {
/// Version of the Ipopt library gait_ipopt was built against, e.g. "3.11.9".
std::string ipopt_version();
/// Version of the NLopt library gait_nlopt is linked with at run time, e.g. "2.7.1".
std::string nlopt_version();
}  // namespace gait::solvers
