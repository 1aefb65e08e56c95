#pragma once
/// The closed-loop hybrid system of a robot under its HZD controller (seed 001 §III-C–III-K;
/// SPEC §3), as a gait::sim::HybridSystem, with exact flow, guard and reset Jacobians by
/// forward-mode automatic differentiation. docs/hzd-controller.md describes it in full.
///
/// Domains: the hybrid-model domains split by their subphases, in hybrid-model order (MABEL:
/// stance_compression, stance_decompression, flight; RABBIT: single_support).
///
/// State x (StateLayout): [ q (n) | q̇ (n) | memory | accumulators ]
///  - memory, zero flow, set by the resets: correction-polynomial memory e₀ (p_max), e₀'
///    (p_max), s_e, and the step length (x of the re-origin point before the horizontal shift);
///  - accumulators, zero when a step starts (the caller's initial state, or the re-origin reset
///    with ClosedLoopOptions::reset_accumulators_at_re_origin), integrated along the flow:
///      acc.effort          ∫ ‖u‖² dt               acc.effort.<actuator>  ∫ u_i² dt
///      acc.torque_limit    Σ_i ∫ max(0, |u_i| − u_max,i)² dt   (actuators with a limit)
///      acc.normal_force    ∫ max(0, F_min − F_N)² dt           (domains with a point held in z)
///      acc.friction        ∫ max(0, |F_T| − μ F_N)² dt          (same)
///      acc.clearance       ∫ max(0, c(s) − z_point)² dt, c(s) = h 16 s²(1 − s)² on [0, 1]
///      acc.phase_rate      ∫ max(0, ṡ_min − ṡ)² dt
///      acc.time.<domain>   time spent in each hybrid-model domain
/// Flow: q̇, q̈ = a + A u(x, p), 0, integrands. Inputs: the outputs' inputs from the Controller
/// (gait/hzd/controller.hpp), the others by virtual compliance u = −k_vc (q_c − q̄) − d q̇_c.
///
/// Guards of a domain, in this order: the switch to the next subphase (g = (θ − θ_switch)/(θ⁻ −
/// θ⁺), rising, identity reset); the hybrid model's guards (liftoff: λ_N − threshold with λ
/// depending on u(x); touchdown: toe height; ...), whose reset is the hybrid-model reset, then
/// the horizontal re-origin (after the re-origin guard), then the correction memory of the next
/// domain; the fall limits (terminal, "fall: ..."); the phase-reversal guard s < −margin
/// (terminal).
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/hzd/controller.hpp"
#include "gait/hzd/controller_description.hpp"
#include "gait/hzd/parameters.hpp"
#include "gait/hzd/plant.hpp"
#include "gait/sim/hybrid_system.hpp"

namespace gait::hzd {

/// Index map of the closed-loop state.
struct StateLayout {
  int num_coordinates = 0;  ///< n
  int q_offset = 0;
  int dq_offset = 0;
  int memory_offset = 0;
  int max_outputs = 0;      ///< p_max over domains
  int memory_error = 0;     ///< first of p_max entries e₀
  int memory_error_slope = 0;  ///< first of p_max entries e₀'
  int memory_s_entry = 0;
  int memory_step_length = 0;
  int num_memory = 0;
  int accumulator_offset = 0;
  int num_accumulators = 0;
  int acc_effort = 0;
  int acc_effort_actuator = 0;  ///< first of one per actuator
  int acc_torque_limit = 0;
  int acc_normal_force = 0;
  int acc_friction = 0;
  int acc_clearance = 0;
  int acc_phase_rate = 0;
  int acc_time_domain = 0;      ///< first of one per hybrid-model domain
  int size = 0;
  std::vector<std::string> names;  ///< "q.<coord>", "dq.<coord>", "memory.error.<i>", ..., "acc.effort", ...

  /// Index by name; throws gait::ConfigError listing the kinds of names if unknown.
  int index(const std::string& name) const;
  std::optional<int> find(const std::string& name) const;
};

struct ClosedLoopOptions {
  /// Override of the description's correction_polynomials switch.
  std::optional<bool> correction_polynomials;
  /// Zero the accumulators in the re-origin reset, so that each step's integrals start at 0.
  bool reset_accumulators_at_re_origin = false;
  /// Phase rate |ṡ| below which the correction slope is planned with this rate instead (1/s).
  double min_phase_rate_for_correction = 1e-3;
};

/// Everything the closed loop computes at one (domain, x, p), for reports and tests.
struct ClosedLoopEvaluation {
  Eigen::VectorXd u;          ///< every actuator of the robot (0 when not an input of the domain)
  Eigen::VectorXd u_domain;   ///< the domain's inputs, in the hybrid-model order
  Eigen::VectorXd ddq;        ///< n
  Eigen::VectorXd lambda;     ///< constraint forces of the domain
  Eigen::VectorXd y, y_dot;   ///< outputs with the correction polynomial, p
  Eigen::VectorXd y_ddot;     ///< J_y q̈ + v, p
  Eigen::VectorXd nominal_error;  ///< H q + y₀ − h_d(s), p
  double theta = 0.0, s = 0.0, s_dot = 0.0;
  Eigen::VectorXd accumulator_rates;  ///< integrands, num_accumulators
};

class ClosedLoop final : public sim::HybridSystem {
 public:
  /// Builds the closed loop. Throws gait::ConfigError if the description does not match the plant
  /// (unknown domain, input or guard names, a domain whose outputs or inputs disagree) or the
  /// controller kind is unknown.
  ClosedLoop(std::shared_ptr<const HybridPlant> plant, ControllerDescription description,
             ClosedLoopOptions options = {});
  /// The same with an explicit controller (e.g. from make_controller()).
  ClosedLoop(std::shared_ptr<const HybridPlant> plant, ControllerDescription description,
             std::shared_ptr<const Controller> controller, ClosedLoopOptions options = {});
  ~ClosedLoop() override;

  // ---- gait::sim::HybridSystem ----
  int state_dim() const override;
  int param_dim() const override;
  int num_domains() const override;
  std::string domain_name(int domain) const override;
  void flow(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
            Eigen::VectorXd& xdot) const override;
  void flow_jacobians(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                      Eigen::MatrixXd& dfdx, Eigen::MatrixXd& dfdp) const override;
  int num_guards(int domain) const override;
  std::string guard_name(int domain, int guard) const override;
  void guards(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
              Eigen::VectorXd& g) const override;
  void guard_gradients(int domain, int guard, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                       Eigen::RowVectorXd& dgdx, Eigen::RowVectorXd& dgdp) const override;
  int guard_direction(int domain, int guard) const override;
  sim::Transition transition(int domain, int guard) const override;
  void reset(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
             Eigen::VectorXd& x_plus) const override;
  void reset_jacobians(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                       Eigen::MatrixXd& dx_plus_dx, Eigen::MatrixXd& dx_plus_dp) const override;
  /// The reset carrying the derivatives that x⁻ and p carry (every entry the same number of
  /// directions, at most kMaxLoopDirections): for a caller that needs the reset along a few
  /// directions, which costs less than reset_jacobians' Jacobians in every state and parameter.
  void reset(int domain, int guard, const Vector<ADLoopScalar>& x_minus, const Vector<ADLoopScalar>& p,
             Vector<ADLoopScalar>& x_plus) const;
  /// "u.<actuator>", "lambda.<constraint>", "y.<output>", "ydot.<output>", "theta", "s",
  /// "s_dot", "point.<name>.x", "point.<name>.z" (stick-figure points).
  std::vector<std::string> output_names(int domain) const override;
  void outputs(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
               Eigen::VectorXd& y) const override;

  // ---- structure ----
  const HybridPlant& plant() const;
  const ControllerDescription& description() const;
  const Controller& controller() const;
  const ParameterLayout& parameter_layout() const;
  const StateLayout& state_layout() const;
  bool correction_polynomials() const;
  /// Closed-loop domain by name, −1 if unknown.
  int domain_index(const std::string& name) const;
  /// Hybrid-model domain and subphase (0-based) of a closed-loop domain.
  int hybrid_domain(int domain) const;
  int subphase(int domain) const;
  /// The closed-loop domain of subphase 0 of a hybrid-model domain.
  int first_domain_of(int hybrid_domain) const;
  /// Index of the guard of `domain` with this name (guard_name), −1 if none.
  int guard_index(int domain, const std::string& name) const;
  /// The controller description of the hybrid-model domain behind `domain`.
  const DomainControllerDescription& domain_controller(int domain) const;
  /// Parameter indices the flow of `domain` depends on.
  const std::vector<int>& active_parameters(int domain) const;

  // ---- evaluations ----
  /// u, q̈, λ, y, ẏ, ÿ, θ, s, ṡ and the integrands at (domain, x, p). Throws ConfigError on
  /// wrong sizes.
  ClosedLoopEvaluation evaluate(int domain, const Eigen::VectorXd& x, const Eigen::VectorXd& p) const;
  /// The virtual-constraint structure (H, y₀, c, θ₀, M) of a hybrid-model domain.
  const VirtualConstraintStructure& constraint_structure(int hybrid_domain) const;
  /// α (p × (M + 1), β output offsets included), θ⁺, θ⁻ of a hybrid-model domain from p.
  VirtualConstraintParameters<double> constraint_parameters(int hybrid_domain, const Eigen::VectorXd& p) const;

  // ---- states ----
  /// Writes into x the correction memory that a transition into `domain` would set at the
  /// state's (q, q̇) (zero when correction polynomials are off). Throws ConfigError on sizes.
  void set_correction_memory(int domain, Eigen::VectorXd& x, const Eigen::VectorXd& p) const;
  /// A state of `domain` on its zero-dynamics manifold (y = 0, ẏ = 0) with the holonomic
  /// constraints satisfied (points held at x = 0 and z = 0, coordinates at their values), phase
  /// θ = theta and θ̇ = theta_rate, and the remaining coordinates `free` (name → value) with rates
  /// `free_rates` (names of coordinates or defined coordinates; count n − p − 1 − constraints).
  /// Memory and accumulators are 0. Solves the positions by Newton's method from `guess` (n, or
  /// empty for q = 0). Throws gait::DataError if the counts do not add up to n, a name is unknown,
  /// or Newton's method does not converge (no such configuration near the guess).
  Eigen::VectorXd state_on_zero_dynamics(int domain, const Eigen::VectorXd& p, double theta, double theta_rate,
                                         const std::vector<std::pair<std::string, double>>& free,
                                         const std::vector<std::pair<std::string, double>>& free_rates,
                                         const Eigen::VectorXd& guess = {}) const;
  /// The state with q̇ replaced by the nearest velocity (Euclidean) satisfying the domain's
  /// velocity-level constraints J q̇ = 0 (held points and coordinates), q̇ − Jᵀ(JJᵀ)⁻¹J q̇:
  /// a velocity perturbation (a torso kick) then stays consistent with the contacts. Positions,
  /// memory and accumulators are unchanged. Throws ConfigError on sizes.
  Eigen::VectorXd with_consistent_velocity(int domain, const Eigen::VectorXd& x) const;
  /// x = [q | q̇ | 0 | 0] with the correction memory of `domain` set (set_correction_memory).
  Eigen::VectorXd make_state(int domain, const Eigen::VectorXd& q, const Eigen::VectorXd& dq,
                             const Eigen::VectorXd& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gait::hzd
