#pragma once
/// Walking-gait design on the hybrid zero dynamics (Westervelt, Grizzle & Koditschek 2003, §V;
/// seed 001 §III-E): the same design as GaitNlp (gait_nlp.hpp) for a step of one closed-loop
/// domain with one degree of underactuation and one impact (RABBIT walking), without simulating it.
///
/// On the zero-dynamics surface (y = 0, ẏ = 0) the configuration is a function q(θ) of the phase
/// and q̇ = q'(θ) θ̇, so the inputs that keep ÿ = 0 and the constraint forces are u = u₀(θ) + θ̇²
/// u₂(θ), λ = λ₀(θ) + θ̇² λ₂(θ), and the phase obeys θ̈ = κ₁(θ) θ̇² + κ₂(θ). With ζ = ½ θ̇² that is
/// a linear ODE in the phase,
///     dζ/dθ = 2 κ₁ ζ + κ₂,   ζ(θ) = e^{Ψ(θ)} (ζ⁺ + ∫ κ₂ e^{−Ψ} dθ),   Ψ = ∫ 2 κ₁ dθ,
/// solved by spectral quadrature (gait/numerics/chebyshev.hpp) on Chebyshev–Gauss–Lobatto nodes in
/// s ∈ [0, s_e] (s_e = the problem's phase_end, where the impact happens). Each node costs two
/// evaluations of the constrained dynamics (at θ̇ = 0 and θ̇ = 1) instead of an integration.
///
///   variable sets   alpha.<domain>   every Bézier coefficient (α₀, α₁ included)
///                   theta.<domain>   θ⁺, θ⁻
///                   zeta_plus        ζ⁺ = ½ θ̇⁺² right after the impact
///   constraints     invariance       α₀ = H q⁺ + y₀, α₁ = α₀ + H q̇⁺ (θ⁻ − θ⁺)/(M θ̇⁺),
///                                    θ⁺ = c·q⁺ + θ₀, at the post-impact state of the step
///                   impact           the end guard's value at s_e is 0 (the swing toe touches
///                                    down there), and the guard point moves towards it
///                   periodicity      ζ⁺ = ½ (c·q̇⁺)²: the impact returns the step's start rate
///                   speed            step length / step time = target speed
///                   at every node    normal_force, friction, clearance (interior nodes),
///                                    phase_rate (ṡ ≥ ṡ_min), torque_limits, workspace
///                   contact_start_force   normal force at s = 0
///   cost            the problem's cost kind, by the same quadrature
/// Derivatives are exact. At each node they are taken in the 1 + 3p quantities the node depends
/// on (θ, h_d, h_d'/(θ⁻ − θ⁺), h_d''/(θ⁻ − θ⁺)²) by the implicit-function theorem: for q(θ) and
/// q'(θ) on the surface, and for the node's motion (q̈, u, λ) at rest and at unit phase rate, whose
/// equations' residuals (HybridPlant::dynamics_residual) are differentiated forward in pairs of
/// directions. The chain rule then carries them to the decision variables.
///
/// The design's gait (decode) is a GaitPoint of the multiple-shooting NLP that `nlp()` holds, so
/// that check_gait simulates it with the closed loop and make_gait_table writes it: the zero
/// dynamics only replace the transcription, not the judgement.
#include <Eigen/Dense>

#include <memory>

#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/optimise.hpp"
#include "gait/opt/problem.hpp"

namespace gait::gaitopt {

/// One step on the zero dynamics at the nodes (for reports and tests).
struct ZeroDynamicsStep {
  bool ok = false;
  std::string failure;
  Eigen::VectorXd s, theta;    ///< nodes
  Eigen::VectorXd zeta;        ///< ½ θ̇² at the nodes
  Eigen::VectorXd time;        ///< t at the nodes (0 at s = 0)
  Eigen::MatrixXd q, dq;       ///< n × nodes: configuration and velocity
  Eigen::MatrixXd u;           ///< m × nodes: the domain's inputs
  Eigen::MatrixXd lambda;      ///< constraint forces × nodes
  Eigen::VectorXd kappa1, kappa2;  ///< θ̈ = κ₁ θ̇² + κ₂ at the nodes
  double step_time = 0.0, step_length = 0.0, effort = 0.0;  ///< effort: ∫ ‖u‖² dt
  double cost = 0.0;
  Eigen::VectorXd x_plus;      ///< closed-loop state after the impact (re-origin included)
};

class ZeroDynamicsNlp {
 public:
  /// Builds the transcription with `intervals` Chebyshev intervals (intervals + 1 nodes) around
  /// `initial`. Throws gait::ConfigError if the step is not one domain with one subphase and one
  /// degree of underactuation (outputs + 1 + holonomic constraints = coordinates), if a domain
  /// input is virtual compliance, if the robot has springs or friction (the inputs would not be
  /// quadratic in θ̇), or if the controller is not io_linearization; what GaitNlp throws.
  ZeroDynamicsNlp(std::shared_ptr<const hzd::ClosedLoop> closed_loop, OptimisationDescription description,
                  double target_speed, const GaitPoint& initial, int intervals = 24);
  ~ZeroDynamicsNlp();
  ZeroDynamicsNlp(const ZeroDynamicsNlp&) = delete;
  ZeroDynamicsNlp& operator=(const ZeroDynamicsNlp&) = delete;

  const opt::Problem& problem() const;
  /// The multiple-shooting NLP of the same design (its layout, scales, cost weight and checks).
  const GaitNlp& nlp() const;
  int intervals() const;

  /// The NLP point of a gait: its α, θ⁺, θ⁻ and ζ⁺ from the first phase's start rate.
  Eigen::VectorXd encode(const GaitPoint& gait) const;
  /// The gait of an NLP point: its parameters and, as the start state, the post-impact state of
  /// its step (on the zero-dynamics surface when the invariance rows hold).
  GaitPoint decode(const Eigen::VectorXd& w) const;
  /// The step at an NLP point, with every node.
  ZeroDynamicsStep step(const Eigen::VectorXd& w) const;
  /// The unweighted cost (as GaitNlp::cost) and the objective's weight.
  double cost(const Eigen::VectorXd& w) const;
  double cost_weight() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Solves the zero-dynamics NLP with `solver` from its initial point and checks the best point by
/// simulating it with the closed loop (check_gait on nlp.nlp()), as optimise() does for GaitNlp.
OptimiseResult optimise(const ZeroDynamicsNlp& nlp, opt::Solver& solver, const OptimiseOptions& options,
                        const AcceptanceCriteria& criteria);

}  // namespace gait::gaitopt
