#include "optimise_options.hpp"

#include "interrupt.hpp"

namespace gait::cli {

gaitopt::OptimiseOptions optimise_options(const std::optional<std::string>& solver,
                                          std::optional<double> max_time,
                                          std::optional<int> max_iterations,
                                          const std::string& derivatives) {
  gaitopt::OptimiseOptions options;
  options.solver = solver;
  options.max_time = max_time;
  options.max_iterations = max_iterations;
  if (derivatives == "exact")
    options.derivatives = opt::DerivativeMode::exact;
  else if (derivatives == "forward")
    options.derivatives = opt::DerivativeMode::forward_difference;
  else if (derivatives == "central")
    options.derivatives = opt::DerivativeMode::central_difference;
  options.stop_request = &interrupt_flag();
  return options;
}

}  // namespace gait::cli
