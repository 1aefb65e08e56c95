#include <IpoptConfig.h>

#include "gait/solvers/versions.hpp"

namespace gait::solvers {
std::string ipopt_version() { return IPOPT_VERSION; }
}  // namespace gait::solvers
