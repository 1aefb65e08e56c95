#pragma once
/// Newton's method for fixed points x* = P(x*) of a map (periodic orbits as fixed points of a
/// Poincaré map, SPEC §5), with a backtracking line search on the residual norm.
///
/// Only the free coordinates z = E x are solved for (E selects `free_coordinates`); the others
/// keep their initial values. On a Poincaré section {x_i = c} coordinate i is fixed, and a map
/// onto the section returns P(x)_i = c, so the square system is
///   F(z) = E (P(x(z)) − x(z)) = 0,   x(z) = x₀ + Eᵀ(z − E x₀),   DF = E DP Eᵀ − I.
/// Newton step: solve (I − E DP Eᵀ) Δ = F, then x ← x + λ Eᵀ Δ with the largest λ ∈ {1, ½, ¼, …}
/// for which ‖F(x + λEᵀΔ)‖ ≤ (1 − c λ)‖F(x)‖ (Armijo on ‖F‖, c = armijo).
///
/// Failure is reported, never thrown: a singular I − E DP Eᵀ (reciprocal condition below
/// singular_tolerance), no decrease down to min_step, iterations exhausted, or a non-finite map
/// value at the start. Exceptions thrown by the map itself propagate unchanged.
/// Bad arguments (free coordinate out of range or repeated, a map returning the wrong size,
/// non-positive tolerances) throw std::invalid_argument.
#include <Eigen/Dense>

#include <functional>
#include <string>
#include <vector>

namespace gait::stability {

/// The map: writes P(x) (n) into `value` and, when `jacobian` is not null, DP(x) (n × n) into it.
using FixedPointMap =
    std::function<void(const Eigen::VectorXd& x, Eigen::VectorXd& value, Eigen::MatrixXd* jacobian)>;

enum class JacobianSource {
  provided,             ///< the map fills DP when asked
  central_differences,  ///< DP by central differences of the map's value (2n evaluations)
};

struct FixedPointOptions {
  double tolerance = 1e-10;   ///< converged when ‖F‖₂ ≤ tolerance
  int max_iterations = 50;    ///< Newton steps
  JacobianSource jacobian_source = JacobianSource::provided;
  double fd_relative_step = 1e-6;      ///< for central_differences (gait::numerics::fd_step)
  double armijo = 1e-4;                ///< sufficient-decrease constant c
  double min_step = 1e-10;             ///< smallest damping factor λ tried
  double singular_tolerance = 1e-13;   ///< on σ_min/σ_max of I − E DP Eᵀ
  std::vector<Eigen::Index> free_coordinates;  ///< empty: all coordinates are free
  bool jacobian_at_solution = true;    ///< evaluate DP once more at the converged point
};

enum class FixedPointStatus {
  converged,
  singular_jacobian,     ///< I − E DP Eᵀ is singular at the current point
  no_decrease,           ///< the line search found no λ ≥ min_step that decreases ‖F‖
  iterations_exhausted,  ///< max_iterations Newton steps without reaching tolerance
  non_finite_map,        ///< P(x₀) has a non-finite entry
};

/// "converged", "singular_jacobian", "no_decrease", "iterations_exhausted", "non_finite_map".
std::string to_string(FixedPointStatus status);

struct FixedPointReport {
  FixedPointStatus status = FixedPointStatus::iterations_exhausted;
  Eigen::VectorXd x;                  ///< final point (n)
  Eigen::VectorXd map_value;          ///< P(x) (n)
  double residual_norm = 0.0;         ///< ‖E (P(x) − x)‖₂, what Newton drives to zero
  double full_residual_norm = 0.0;    ///< ‖P(x) − x‖₂ over all coordinates
  std::vector<double> residual_history;  ///< ‖F‖ at x₀ and after every accepted step
  std::vector<double> step_lengths;      ///< accepted damping factor λ of every step
  int iterations = 0;                 ///< Newton steps taken
  int map_evaluations = 0;            ///< calls of the map (Jacobian calls included)
  /// DP (n × n) at the final point if jacobian_at_solution and converged, else at the last
  /// point where a Newton step was computed (empty if none).
  Eigen::MatrixXd jacobian;
  double reciprocal_condition = 0.0;  ///< σ_min/σ_max of I − E DP Eᵀ at the last Newton step
  std::string message;                ///< one line on the outcome

  bool converged() const { return status == FixedPointStatus::converged; }
};

/// Damped Newton from x0 (n ≥ 1). See the file comment for the method and the errors.
FixedPointReport find_fixed_point(const FixedPointMap& map, const Eigen::VectorXd& x0,
                                  const FixedPointOptions& options = {});

}  // namespace gait::stability
