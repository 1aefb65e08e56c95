#pragma once
/// A gait: the values of the closed loop's parameter vector (gait/hzd/parameters.hpp) and an
/// optional initial state, as written in a [gait] or [initial_gait] section (docs/hzd-controller.md).
#include <Eigen/Dense>

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gait/hzd/closed_loop.hpp"

namespace gait::hzd {

/// Where a simulation of the gait starts. Either on the zero-dynamics manifold (phase, phase rate
/// and the free coordinates with their rates; see ClosedLoop::state_on_zero_dynamics) or a full
/// configuration and velocity.
struct InitialStateSpec {
  std::string domain;  ///< closed-loop domain name, e.g. "stance_compression"
  bool on_zero_dynamics = true;
  double theta = 0.0;
  double theta_rate = 0.0;
  std::vector<std::pair<std::string, double>> free;        ///< coordinate → value
  std::vector<std::pair<std::string, double>> free_rates;  ///< coordinate → rate
  std::vector<std::pair<std::string, double>> guess;       ///< Newton start values (others: limit midpoints or 0)
  Eigen::VectorXd q, dq;  ///< full state (on_zero_dynamics = false), n each
};

struct Gait {
  Eigen::VectorXd parameters;                   ///< p, ClosedLoop::parameter_layout()
  std::optional<InitialStateSpec> initial_state;
};

/// Reads the gait section `section` ("gait" or "initial_gait") of a TOML file for this closed
/// loop. Every parameter must be given except the event parameters (default 0). Throws
/// gait::NoInputError if the file cannot be read, gait::DataError "<file>:<line>: <key>: <reason>"
/// for a missing, unknown or mistyped key, a wrong number of Bézier coefficients, θ⁺ = θ⁻, or an
/// unknown domain, output, subphase, input or coordinate.
Gait load_gait(const std::string& file, const std::string& section, const ClosedLoop& closed_loop);

/// The closed-loop initial state x0 of a gait (and its domain index). Throws gait::DataError if
/// the gait has no initial state or it cannot be constructed (ClosedLoop::state_on_zero_dynamics).
std::pair<int, Eigen::VectorXd> initial_state(const ClosedLoop& closed_loop, const Gait& gait);

/// The TOML text of a [<section>] table holding p (and, if given, the full initial state x0 of
/// domain `domain`), readable by load_gait(). Numbers are written with 17 significant digits.
std::string format_gait(const ClosedLoop& closed_loop, const Eigen::VectorXd& p, const std::string& section = "gait",
                        const Eigen::VectorXd* x0 = nullptr, int domain = -1);

}  // namespace gait::hzd
