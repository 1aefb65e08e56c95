#pragma once
/// Periodic orbits of a closed-loop gait and their stability (seed 001 §III-K; SPEC §5):
/// the fixed point z* = P(z*) of the Poincaré map in local coordinates of the section (Newton on
/// the sensitivity Jacobian, gait/stability/fixed_point.hpp), the Jacobian of the full-order map
/// A = ∂P/∂z from sensitivities with its central-difference twin, B = ∂P/∂β and C (section
/// moved by β), eigenvalues, and the restricted map on the hybrid zero dynamics S ∩ Z.
///
/// Live correction memory: if the Jacobian of the step with respect to correction-memory
/// entries (still active after the section) is not negligible, those entries are added to the
/// local coordinates and Newton is run again (so the eigenvalues are those of the true map).
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/analysis/poincare_map.hpp"
#include "gait/stability/eigen_report.hpp"
#include "gait/stability/fixed_point.hpp"

namespace gait::analysis {

struct OrbitOptions {
  PoincareMapOptions map;
  /// Newton on P(z) − z: ‖F‖₂ ≤ tolerance·max(1, ‖z₀‖₂) (tolerance 1e−9), at most 20 steps,
  /// line search down to λ = 1/1024, Jacobian from sensitivities.
  stability::FixedPointOptions newton = default_newton_options();
  /// The map's value carries integration noise (about rel_tol·‖Φ‖·‖z‖, ~3e−8 for MABEL at
  /// rel_tol 1e−12), below which Newton's line search cannot decrease ‖P(z) − z‖: a run that
  /// stops with no_decrease or iterations_exhausted at ‖F‖₂ ≤ noise_floor·max(1, ‖z₀‖₂) counts
  /// as converged.
  double noise_floor = 1e-8;
  /// A memory entry is live when max |E Φ e_j| > this × max |A| (E: local rows).
  double live_memory_tolerance = 1e-9;
  bool finite_differences = true;  ///< compute the FD twins of A, B, C and of the restricted map
  bool restricted_map = true;      ///< compute the restricted map when the section allows it
  /// Relative step of the FD twin of the restricted embedding S ∩ Z (a Newton solve, no simulation).
  double restricted_embedding_step = 1e-6;
  /// Before Newton, apply the map up to this many times (a stable orbit attracts the start, an
  /// unstable one does not, so this only helps). Stops early once max |P(z) − z| / max(1, |z|)
  /// falls below settle_tolerance, or when a step falls (then Newton starts from the last point).
  int settle_steps = 0;
  double settle_tolerance = 1e-4;
  /// Integration tolerance of the settling steps (rel; abs = rel / 10): coarse is enough there.
  double settle_rel_tol = 1e-8;

  static stability::FixedPointOptions default_newton_options();
};

/// A Jacobian with its finite-difference twin and their comparison.
struct CheckedJacobian {
  Eigen::MatrixXd sensitivity;        ///< from CVODES sensitivities
  Eigen::MatrixXd finite_difference;  ///< central differences of the map (0×0 if not computed)
  /// max |S − F| / max |F| (0 if no FD): the headline agreement number.
  double relative_difference = 0.0;
  /// Entry-wise: gait::numerics::max_relative_error with entries below 1e−4 max|F| floored.
  double entrywise_relative_difference = 0.0;
};

struct RestrictedMap {
  std::vector<std::string> coordinate_names;  ///< "q.<free>", "dtheta", "dq.<free>"
  Eigen::VectorXd fixed_point;                ///< z_r*
  CheckedJacobian jacobian;                   ///< N_r × N_r
  stability::EigenvalueReport eigen;          ///< of the sensitivity Jacobian
  /// ‖nominal output error‖ (H q + y₀ − h_d) at the fixed point: 0 when S ∩ Z is reached without
  /// correction polynomial still active; the restricted map is exact only then.
  double off_manifold = 0.0;
};

struct PeriodicOrbit {
  std::string section;
  std::vector<std::string> coordinate_names;   ///< local coordinates (N)
  std::vector<std::string> memory_coordinates; ///< live memory entries among them
  std::vector<std::string> parameter_names;    ///< β (P)
  std::vector<int> section_moving_parameters;  ///< positions in parameter_names of the β that move S
  stability::FixedPointReport newton;          ///< of the final Newton run
  std::vector<stability::FixedPointReport> newton_runs;  ///< every run (a rebuild adds one)
  int settle_steps = 0;               ///< map applications before Newton
  double settle_change = 0.0;         ///< max |P(z) − z| / max(1, |z|) at the last settling step
  bool converged = false;
  Eigen::VectorXd fixed_point;  ///< z* (N)
  Eigen::VectorXd state;        ///< x* ∈ S, closed-loop state (memory, accumulators 0)
  Eigen::VectorXd state_next;   ///< P's closed-loop state at z* (accumulators = one step's integrals)
  double period = 0.0;          ///< return time (s)
  double step_length = 0.0;     ///< horizontal re-origin shift of the step (m)
  double speed = 0.0;           ///< step_length / period
  double effort_per_length = 0.0;  ///< ∫‖u‖² dt / step length (eq. 80)
  CheckedJacobian A;            ///< N × N
  CheckedJacobian B;            ///< N × P
  CheckedJacobian C;            ///< N × P
  stability::EigenvalueReport eigen;  ///< of A (sensitivities)
  double fixed_point_residual = 0.0;  ///< max |P(z*) − z*|
  std::optional<RestrictedMap> restricted;
  std::shared_ptr<PoincareMap> map;   ///< the map used (not thread-safe)
};

/// Finds and analyses the periodic orbit through section `section` of the gait (closed loop and
/// full parameter vector p), starting Newton from `reference` (a state on or near the section,
/// e.g. from reach_section()). Never throws for a failed Newton run (converged = false, report in
/// newton); throws what PoincareMap throws for bad arguments, and gait::sim::SimulationError if
/// the FD twin's perturbed steps do not return.
PeriodicOrbit find_periodic_orbit(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                                  const std::string& section, const Eigen::VectorXd& reference,
                                  const OrbitOptions& options = {});

/// A gait with no periodic orbit nearby (e.g. a hand-built one that keeps accelerating) can be
/// made periodic by freeing one gait parameter π and fixing one local coordinate instead:
/// Newton on (z, π) for  P(z; π) = z,  z_c = target  (Jacobian [[A − I, ∂P/∂π], [e_cᵀ, 0]]).
struct TunedGait {
  Eigen::VectorXd parameters;  ///< the full parameter vector with π changed
  double parameter_change = 0.0;  ///< π − π₀
  stability::FixedPointReport newton;
  bool converged() const { return newton.converged(); }
};

/// `parameter`: a parameter entry name (gait/hzd/parameters.hpp); `coordinate`: a local
/// coordinate name of the section (e.g. "dq.q_LA_st") held at `target`. Throws gait::ConfigError
/// for unknown names; a failed Newton run is reported in the result.
TunedGait tune_periodic_orbit(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                              const std::string& section, const Eigen::VectorXd& reference,
                              const std::string& parameter, const std::string& coordinate, double target,
                              const OrbitOptions& options = {});

/// Relative difference max |S − F| / max |F| (0 when F is empty).
double relative_difference(const Eigen::MatrixXd& sensitivity, const Eigen::MatrixXd& finite_difference);

}  // namespace gait::analysis
