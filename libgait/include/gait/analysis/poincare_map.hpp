#pragma once
/// Poincaré maps of a closed-loop gait in local coordinates of the section (seed 001 §III-K,
/// eqs. 83–84; docs/stability.md).
///
/// A section is a guard (d, g) of the closed loop: its surface S = {x : g(x) = 0} in domain d.
/// The map P takes a state x⁻ ∈ S (just before the guard's reset), applies the reset, and
/// integrates until the same guard fires again, returning the next x⁻ ∈ S:
///   P(x⁻) = φ_τ(Δ_{d,g}(x⁻)),   τ = first return time.
/// Named sections ("sc_sd" is the default, seed 001's S_sc→sd):
///   sc_sd       the stance compression → decompression switch θ = θ_sc→sd (first subphase
///               switch of the closed loop), identity reset
///   touchdown   the re-origin guard (MABEL: swing toe reaches the ground), x⁻ before the impact
///   mid_flight  s = ½ of the phase of the domain that ends at touchdown (MABEL: p_h halfway
///               through flight), an added guard with identity reset (gait/analysis/analysis_system.hpp)
///
/// Local coordinates. In domain d the state (q, q̇) satisfies the domain's holonomic constraints
/// c(q) = 0 (points held at 0, coordinates at their values) and J_c(q) q̇ = 0, and on S also
/// g(q) = 0. Of the n coordinates, n_c + 1 are dependent (solved from c = 0 and g = 0 by Newton)
/// and n − n_c − 1 independent; of the rates n_c are dependent (from J_c q̇ = 0). The dependent
/// coordinates are chosen at the reference state by Gaussian elimination on [J_c; ∂g/∂q], row by
/// row, taking the coordinate that acts most exclusively on the row: the largest
/// |F̃_ij| / ‖F_{:,j}‖ (F̃ the row reduced so far, F the original; ties: the first coordinate). For MABEL stance this picks p_h, p_v
/// (toe), q_Bsp_sw (locked spring) and q_LA_st (θ = π − q_LA_st − q_Tor): the local state is the
/// five other stance coordinates and the six stance rates, N = 11.
/// Correction-polynomial memory that is still active after the section ("live") influences the
/// map and must be part of the state: PoincareMapOptions::memory_coordinates adds such entries
/// (find_periodic_orbit detects them).
///
/// Jacobians: A = ∂P/∂z = E Φ ∂Δ/∂x T (E picks z from x, Φ the sensitivity of the flow from
/// CVODES with saltation, T = ∂x/∂z the exact embedding Jacobian by the implicit-function
/// theorem), B = ∂P/∂β = E (Φ ∂Δ/∂β + ∂φ/∂β) for the chosen parameters (the event parameters β
/// by default), and C = E Φ ∂Δ/∂x ∂x/∂β_prev: a β that moves the section itself (the switch
/// offset of S_sc→sd) also moves the start of the next step. Each has a central-difference twin.
///
/// Not thread-safe (owns its simulators); use one PoincareMap per thread.
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/analysis/analysis_system.hpp"
#include "gait/hzd/closed_loop.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::analysis {

/// "sc_sd" (default), "touchdown", "mid_flight".
std::vector<std::string> section_names();
/// The name used for a section given by the user ("theta_sc_sd" and "switch" mean "sc_sd",
/// "mid_phase" means "mid_flight"). Throws gait::ConfigError listing the names if unknown.
std::string canonical_section_name(const std::string& name);

struct PoincareMapOptions {
  /// Tolerances tight enough for 1e−5 agreement of sensitivity and FD Jacobians (rel 1e−12,
  /// abs 1e−13), Adams (the flows are not stiff; about 3× fewer steps than BDF); trajectories
  /// and event logs off.
  sim::SimulationOptions simulation = default_simulation_options();
  /// Central differences of the map (gait::numerics::fd_step). The map's value carries noise of
  /// about rel_tol·‖Φ‖ from the integration, so the step is larger than for smooth functions.
  double fd_relative_step = 3e-5;
  /// Parameter entry names (gait/hzd/parameters.hpp) for B; empty: every entry of block "beta".
  std::vector<std::string> parameters;
  /// State-layout names of correction memory entries that are local coordinates too.
  std::vector<std::string> memory_coordinates;

  static sim::SimulationOptions default_simulation_options();
};

enum class JacobianMode { none, sensitivities, central_differences };

/// One application of P.
struct PoincareStep {
  bool returned = false;          ///< the section was reached again
  sim::StopReason stop_reason = sim::StopReason::integrator_failure;
  std::string message;            ///< why not (fall, failure), empty if returned
  Eigen::VectorXd z_next;         ///< P(z) (N), if returned
  Eigen::VectorXd x_start;        ///< x⁻ = embedding of z (closed-loop state)
  Eigen::VectorXd x_next;         ///< the returned x⁻ (closed-loop state)
  double return_time = 0.0;       ///< s
  int events = 0;
  Eigen::MatrixXd A;              ///< N × N, if Jacobians were asked for
  Eigen::MatrixXd B;              ///< N × P
  Eigen::MatrixXd C;              ///< N × P (columns of β that do not move the section are 0)
  /// ∂x_next/∂x_start (nx × nx), full closed-loop state, reset at the start included
  /// (sensitivities only; it shows which correction-memory entries are live).
  Eigen::MatrixXd state_jacobian;
  sim::IntegratorStats stats;
};

class PoincareMap {
 public:
  /// `closed_loop` with the full parameter vector `p` (its nominal gait, β = 0 normally), section
  /// by name, and a reference state `reference` on or near the section in the section's domain
  /// (it gives the values of the entries that are not coordinates, the choice of dependent
  /// coordinates, and start_point()). Throws gait::ConfigError for an unknown section, parameter
  /// or memory name, a section that depends on velocities, or a reference whose constraint
  /// Jacobian is rank deficient; gait::DataError if the reference cannot be put on the section.
  PoincareMap(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p, const std::string& section,
              const Eigen::VectorXd& reference, PoincareMapOptions options = {});
  ~PoincareMap();
  PoincareMap(PoincareMap&&) noexcept;
  PoincareMap& operator=(PoincareMap&&) noexcept;

  const std::string& section() const;
  int dimension() const;                              ///< N
  const std::vector<std::string>& coordinate_names() const;  ///< "q.<c>", "dq.<c>", memory names
  const std::vector<int>& coordinate_indices() const;         ///< into the closed-loop state
  int num_parameters() const;                         ///< P
  const std::vector<std::string>& parameter_names() const;   ///< full entry names ("beta.torso_offset")
  const std::vector<int>& parameter_indices() const;         ///< into the closed loop's p
  /// β entries whose change moves the section (nonzero ∂g/∂β at the reference).
  const std::vector<int>& section_moving_parameters() const;  ///< positions in parameter_names()
  int section_domain() const;   ///< closed-loop domain of x⁻
  int section_guard() const;    ///< guard index in the AnalysisSystem
  const AnalysisSystem& system() const;
  const hzd::ClosedLoop& closed_loop() const;
  const Eigen::VectorXd& nominal_parameters() const;  ///< the full p given to the constructor

  /// Local coordinates of a closed-loop state (reads the entries; no check that x is on S).
  Eigen::VectorXd local(const Eigen::VectorXd& x) const;
  /// The closed-loop state x⁻ ∈ S for local coordinates z: dependent coordinates by Newton on
  /// c(q) = 0, g(x; β_prev) = 0, dependent rates from J_c q̇ = 0, other memory from the
  /// reference, accumulators 0. `beta_prev` (P, or empty = 0): the β of the step that ended on
  /// this section. Throws gait::DataError if Newton fails.
  Eigen::VectorXd embed(const Eigen::VectorXd& z, const Eigen::VectorXd& beta_prev = {}) const;
  /// T = ∂x/∂z (nx × N) and ∂x/∂β_prev (nx × P) at an embedded state.
  Eigen::MatrixXd embedding_jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& beta_prev = {}) const;
  Eigen::MatrixXd embedding_parameter_jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& beta_prev = {}) const;
  /// local(embed(local(reference))): the start point for Newton.
  Eigen::VectorXd start_point() const;

  /// P(z) with β applied during the step (P entries, empty = 0) and the section placed by
  /// beta_prev. Falls and failures are results (returned = false), never exceptions.
  PoincareStep step(const Eigen::VectorXd& z, const Eigen::VectorXd& beta = {}, JacobianMode mode = JacobianMode::none,
                    const Eigen::VectorXd& beta_prev = {});

  /// P(z) with the closed loop's accumulators integrated (one step's ∫‖u‖² dt, domain times, ...
  /// in x_next); the other steps leave them out, which keeps the sensitivities cheap.
  PoincareStep step_accumulating(const Eigen::VectorXd& z, const Eigen::VectorXd& beta = {});

  // ---- the restricted map on the hybrid zero dynamics ----
  /// True if the section is a level set of the section domain's phase variable, so that
  /// S ∩ Z is parametrised by the free zero-dynamics coordinates (sc_sd, mid_flight).
  bool has_restricted_map() const;
  /// "q.<free>", "dtheta", "dq.<free>" (zero-dynamics coordinates on S ∩ Z). Empty if none.
  const std::vector<std::string>& restricted_coordinate_names() const;
  /// z_r of a closed-loop state: free coordinates, θ̇, free rates.
  Eigen::VectorXd restricted_local(const Eigen::VectorXd& x) const;
  /// x ∈ S ∩ Z (outputs and their rates zero, ClosedLoop::state_on_zero_dynamics), memory from
  /// the reference. Throws gait::ConfigError if there is no restricted map, DataError if Newton fails.
  Eigen::VectorXd restricted_embed(const Eigen::VectorXd& zr) const;
  /// ∂z_r/∂x (N_r × nx).
  Eigen::MatrixXd restricted_projection() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Simulates from (domain, x0) with parameters p until the section `section` is crossed (x⁻),
/// to obtain a reference state for PoincareMap. Throws gait::SimulationError (exit code
/// "failure") if the run falls or fails before.
Eigen::VectorXd reach_section(std::shared_ptr<const hzd::ClosedLoop> closed_loop, const Eigen::VectorXd& p,
                              const std::string& section, int domain, const Eigen::VectorXd& x0,
                              const sim::SimulationOptions& options = PoincareMapOptions::default_simulation_options());

}  // namespace gait::analysis
