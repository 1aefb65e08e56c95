#pragma once
// The solver options that `gait optimize` and `gait sweep` share, from their command lines.
#include <optional>
#include <string>

#include "gait/gaitopt/optimise.hpp"

namespace gait::cli {

/// `derivatives` is exact, forward or central (CLI11 has checked it); the stop request is the
/// process's interrupt flag (cli/interrupt.hpp).
gaitopt::OptimiseOptions optimise_options(const std::optional<std::string>& solver,
                                          std::optional<double> max_time,
                                          std::optional<int> max_iterations,
                                          const std::string& derivatives);

}  // namespace gait::cli
