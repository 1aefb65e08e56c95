#pragma once
/// Solver by name, for the CLI and problem files. Header-only because it spans both adapter
/// libraries: whoever includes it links gait_ipopt and gait_nlopt.
#include "gait/errors.hpp"
#include "gait/opt/feasible_path_sqp.hpp"
#include "gait/opt/levenberg_marquardt.hpp"
#include "gait/solvers/ipopt_solver.hpp"
#include "gait/solvers/nlopt_solver.hpp"

#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace gait::solvers {

/// The names make_solver accepts, primary solver first (one list, gait::opt::solver_names()).
inline std::vector<std::string> solver_names() { return opt::solver_names(); }

/// A new solver: "ipopt" (IpoptSolver), "nlopt-slsqp" or "nlopt-cobyla" (NloptSolver), "fpsqp"
/// (opt::FeasiblePathSqpSolver), "lm" (opt::LevenbergMarquardtSolver, feasibility only).
/// Throws gait::ConfigError listing the valid names for any other name.
inline std::unique_ptr<opt::Solver> make_solver(std::string_view name) {
  if (name == "ipopt") return make_ipopt_solver();
  if (name == "nlopt-slsqp") return make_nlopt_solver(NloptAlgorithm::slsqp);
  if (name == "nlopt-cobyla") return make_nlopt_solver(NloptAlgorithm::cobyla);
  if (name == "fpsqp") return opt::make_feasible_path_sqp_solver();
  if (name == "lm") return opt::make_levenberg_marquardt_solver();
  std::string valid;
  for (const auto& known : solver_names()) valid += (valid.empty() ? "" : ", ") + known;
  throw ConfigError("unknown solver '" + std::string(name) + "'; valid solvers: " + valid);
}

}  // namespace gait::solvers
