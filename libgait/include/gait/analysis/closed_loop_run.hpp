#pragma once
/// Step-to-step closed-loop simulation of a gait with its outer loops (seed 001 §III-L, §IV;
/// docs/stability.md): the inner loop and correction polynomials run inside the closed
/// loop; Γ^β updates β at every crossing of the orbit's Poincaré section, Γ^γ updates its
/// parameters at every touchdown. Perturbations of the initial state or at the first impact and
/// model mismatch (a different plant, a series cable compliance, a ground step) are applied here.
///
/// Every step k records the deviation d_k = max_i |z_i − z_i*| / max(1, |z_i*|) of the local
/// coordinates at the section from the fixed point, and the step-to-step change
/// c_k = max_i |z_i[k] − z_i[k−1]| / max(1, |z_i*|). A run has converged when d_k stays below the
/// tolerance from some step on to the end; steps_to_converge is that step. With a model change
/// (another plant, cable compliance, ground step) the orbit itself moves, so there a run has
/// converged when c_k stays below the tolerance instead (it settled onto a nearby orbit, whose
/// offset from z* is final_deviation).
#include <Eigen/Dense>

#include <cmath>

#include <memory>
#include <string>
#include <vector>

#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"
#include "gait/hzd/plant.hpp"
#include "gait/robot/robot.hpp"

namespace gait::analysis {

/// A disturbance of the run.
struct Perturbation {
  enum class Kind {
    none,
    coordinate,  ///< local coordinate `coordinate` ("q.q_Tor", "dq.q_LA_st") + delta at the start
    speed,       ///< every rate scaled so that the rate of `coordinate` (e.g. "p_h") changes by
                 ///< delta, or by relative × its value when relative ≠ 0
    impact,      ///< at the first touchdown: `coordinate` (coordinate or defined, e.g. "q_LS_sw")
                 ///< + delta by moving coordinate `move`, then the robot lowered onto the ground
    push,        ///< at the start: impulse (x, z in N·s) at point `point`, through the constrained
                 ///< impulse response q̇⁺ = q̇ + (D⁻¹ − D⁻¹J_cᵀ(J_c D⁻¹ J_cᵀ)⁻¹J_c D⁻¹) J_pᵀ ι
  };
  Kind kind = Kind::none;
  std::string coordinate;
  std::string move;
  std::string point;
  double delta = 0.0;
  double relative = 0.0;
  Eigen::Vector2d impulse = Eigen::Vector2d::Zero();
};

/// The model the run uses instead of the controller's.
struct ModelChange {
  std::shared_ptr<const hzd::HybridPlant> true_plant;  ///< null: the design model
  /// Series cable compliance k_c (in the unit of each virtual-compliance stiffness, > 0; 0 =
  /// none): the leg sees k_eff = (1/k + 1/k_c)⁻¹ instead of the commanded k (seed 001 §IV-C).
  double cable_stiffness = 0.0;
  /// Eq. 91: command k' with 1/k_c + 1/k' = 1/k*, so that k_eff equals the designed k*.
  bool cable_corrected = false;
  /// Ground height from the first touchdown on (m; a step down is negative).
  double ground_height = 0.0;
};

struct RunSettings {
  int steps = 30;                     ///< section crossings simulated
  double converged_tolerance = 1e-3;  ///< on d_k
  double sample_dt = 2e-3;            ///< trajectory sampling for the cost of transport (s)
  bool cost_of_transport = true;      ///< record trajectories and integrate |u·ω|
  bool record_trajectory = false;     ///< keep the sampled trajectory in RunResult::trajectory
  sim::SimulationOptions simulation = default_run_options();

  static sim::SimulationOptions default_run_options();  ///< Adams, rel 1e−8, abs 1e−9
};

struct RunResult {
  enum class Outcome { converged, not_converged, fell };
  Outcome outcome = Outcome::fell;
  std::string reason;        ///< why it fell (the fall guard, an integrator failure)
  int steps_run = 0;         ///< section crossings reached
  int steps_to_converge = -1;
  double initial_deviation = 0.0;  ///< d_0
  double worst_deviation = 0.0;    ///< max_k d_k
  double final_deviation = 0.0;
  double final_change = 0.0;       ///< c_k of the last step (0 if no step was completed)
  bool model_changed = false;      ///< convergence judged on c_k (see above)
  double average_speed = 0.0;      ///< Σ step lengths / Σ step times (m/s)
  /// Specific mechanical cost of transport ∫ Σ_i |u_i ω_i| dt / (m g distance), ω_i = drive_i·q̇,
  /// m the linkage mass plus the boom weight mass (NaN if not computed).
  double cost_of_transport = 0.0;
  std::vector<double> deviations;    ///< d_k, k = 0 .. steps_run
  std::vector<double> changes;       ///< c_k, k = 1 .. steps_run
  std::vector<Eigen::VectorXd> states;  ///< z_k
  std::vector<double> step_times, step_lengths;
  std::vector<Eigen::VectorXd> betas;   ///< β applied at each section (Γ^β)
  std::vector<Eigen::VectorXd> gammas;  ///< γ applied at each touchdown (Γ^γ)
  /// With RunSettings::record_trajectory: the run's segments, times from its start, states in the
  /// closed loop's layout (accumulator entries zero: the runner does not integrate them).
  std::vector<sim::TrajectorySegment> trajectory;
};

/// "converged", "not_converged", "fell".
std::string to_string(RunResult::Outcome outcome);

/// Runs the closed loop of a converged orbit. Not thread-safe as an object; build one per thread
/// (the orbit, plants and controllers it refers to are shared read-only).
class ClosedLoopRunner {
 public:
  /// `beta`: Γ^β or null; `gamma`: Γ^γ or null; `robot`: the design robot, needed for pushes
  /// (may be null otherwise). Throws gait::ConfigError for inconsistent settings.
  ClosedLoopRunner(const PeriodicOrbit& orbit, const EventLqr* beta, const GammaController* gamma,
                   const ModelChange& model = {}, std::shared_ptr<const robot::Robot> robot = nullptr,
                   const RunSettings& settings = {});
  ~ClosedLoopRunner();

  /// Simulates from the fixed point with the perturbation applied. Falls are results; throws
  /// gait::ConfigError for a perturbation naming an unknown coordinate or point.
  RunResult run(const Perturbation& perturbation = {});

  /// One outer-loop step from a state on the section: (z, β_prev, γ) ↦ (z', β, γ') with the
  /// outer loops in the loop (no perturbation). Returns false if it fell.
  struct OuterState {
    Eigen::VectorXd z;          ///< local coordinates (N)
    Eigen::VectorXd beta_prev;  ///< β of the step that ended on this section (map parameters, P)
    Eigen::VectorXd gamma;      ///< γ in effect (terms)
  };
  bool outer_step(const OuterState& from, OuterState& to);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The acceptance check of the linearisation in closed loop: the outer-loop step (Γ^β when
/// `beta`, else the inner loop only) iterated from z* + δ with δ along the real part of the
/// dominant eigenvector of A (or of A_ξ + B_ξ K, its δz part), |δ|_∞ = size·max(1, |z*|_∞).
/// `observed` is the geometric mean of ‖δz_{k+1}‖₂/‖δz_k‖₂ over k = skip … end (the faster and
/// the non-normal transient modes excited by the rest of δ die out during the first `skip`
/// steps); it should equal `predicted` = ρ of that matrix. An unstable loop stops early, once
/// ‖δz‖ exceeds 10⁻² max(1, |z*|_∞) (beyond that the map is not linear). Throws
/// gait::sim::SimulationError if a step falls, gait::ConfigError if fewer than skip + 2 steps
/// remain linear.
struct DecayCheck {
  double predicted = 0.0;
  double observed = 0.0;
  std::vector<double> deviations;  ///< ‖δz_k‖₂, k = 0 … steps
  /// |observed − predicted| / predicted.
  double relative_error() const { return predicted > 0 ? std::abs(observed - predicted) / predicted : 0.0; }
};
DecayCheck measure_decay(const PeriodicOrbit& orbit, const EventLqr* beta, double size = 1e-5, int steps = 20,
                         int skip = 8);

/// Jacobian of outer_step at the fixed point (z*, 0, 0) by central differences over
/// (z, β_prev of the section-moving entries, γ), i.e. the linearised closed loop with the outer
/// loops (one-sided Γ^γ terms taken on their active side when gamma->linearised). Rows and
/// columns: z (N), β_m, γ. Throws gait::sim::SimulationError if a perturbed step falls.
Eigen::MatrixXd outer_loop_jacobian(const PeriodicOrbit& orbit, const EventLqr* beta, const GammaController* gamma,
                                    double relative_step = 3e-5);

}  // namespace gait::analysis
