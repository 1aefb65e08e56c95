#pragma once
/// The gait-design NLP (SPEC §4, seed 001 §III-I) as named sets on gait::opt, by multiple
/// shooting per phase over one step of the HZD closed loop (gait/hzd/closed_loop.hpp).
///
/// A step runs from the state right after the re-origin reset (touchdown, heel strike) through
/// every closed-loop domain once: MABEL stance_compression → stance_decompression → flight,
/// RABBIT single_support. Each of these "phases" k is simulated from its own decision state
/// z_k = (q, q̇) (2n) until the guard that leads to the next phase, with CVODES forward
/// sensitivities; its end state x⁻_k, end time t_k and post-reset state x⁺_k = Δ(x⁻_k, p) come
/// with exact Jacobians w.r.t. (z_k, p), and p = p(w) is assembled from the decision vector w:
///
///   variable sets   start.<phase>        z_k (2n)
///                   alpha.<domain>       free Bézier coefficients (α₂.. with exact invariance)
///                   theta_end.<domain>   θ⁻ (1)
///                   switch.<domain>      subphase switch phases (θ_sc→sd), if free
///                   vc.<subphase>        virtual-compliance k_vc, q̄, if free
///   eliminated      θ⁺ = c·q + θ₀ at the domain's first start state; with exact hybrid
///                   invariance α₀ = H q⁺ + y₀, α₁ = α₀ + H q̇⁺ (θ⁻ − θ⁺)/(M θ̇⁺) there too
///   constraints     continuity.<phase>   x⁺_{k−1}(q, q̇) − z_k = 0 (periodicity across the
///                                        re-origin reset closes the cycle)
///                   phase_end.<domain>   s(q⁻) = phase_end (0.98) at the domain's last phase
///                   switch_order.<dom>   s of each switch in [0.02, 0.98]
///                   invariance.<domain>  the α₀, α₁ equations (hybrid_invariance = "constraint")
///                   path                 Σ_k of the closed loop's violation integrals ≤ tolerance
///                   speed                step length / step time = v (± tolerance)
///                   fraction.<domain>    time in a domain / step time within bounds
///                   workspace            the largest and smallest value of every robot-file
///                                        limit over each phase (not pinned ones)
///   cost            energy_per_distance, torque_squared or cost_of_transport (description.hpp)
///
/// Values are computed lazily per point (simulations without sensitivities), Jacobians on
/// demand (simulations with sensitivities), so the finite-difference mode of gait::opt pays only
/// for values. A phase that fails to reach its guard (fall, time limit, integrator failure)
/// makes every value NaN at that point, which the solvers treat as an evaluation failure.
#include <Eigen/Dense>

#include <memory>
#include <string>
#include <vector>

#include "gait/gaitopt/description.hpp"
#include "gait/hzd/closed_loop.hpp"
#include "gait/opt/problem.hpp"
#include "gait/sim/simulate.hpp"

namespace gait::gaitopt {

/// A gait as the optimiser sees it: the closed loop's parameter vector and the start state of
/// every phase of the step.
struct GaitPoint {
  Eigen::VectorXd parameters;           ///< p, ClosedLoop::param_dim()
  std::vector<Eigen::VectorXd> starts;  ///< one per phase: (q, q̇), 2n
};

/// One shooting phase: a closed-loop domain from its start until `end_guard`.
struct Phase {
  int domain = -1;         ///< closed-loop domain
  int hybrid_domain = -1;
  int subphase = 0;
  int end_guard = -1;      ///< guard of `domain` leading to the next phase
  int next_domain = -1;    ///< closed-loop domain of the next phase
  std::string name;        ///< closed-loop domain name
  std::string end_guard_name;
  bool first_of_domain = false;  ///< subphase 0: its start fixes θ⁺ (and α₀, α₁)
  bool last_of_domain = false;   ///< ends with a hybrid-model guard
  bool re_origin = false;        ///< its end guard is the re-origin guard (the step ends here)
};

/// The rows of the "path" constraint set hold r = √(I + ε²) − ε of each scaled violation integral
/// I, with ε = √path_tolerance / 10 (an L2 norm of the violation with a gradient of order one near
/// the bound). path_row_smoothing gives ε; path_row_integral inverts r to I.
double path_row_smoothing(double path_tolerance);
double path_row_integral(double row_value, double path_tolerance);

/// The phases of one step: from the domain entered by the re-origin reset around the cycle back
/// to it. Throws gait::ConfigError if there is no re-origin guard, the cycle does not close
/// within num_domains() phases, or a hybrid-model domain occurs twice in it.
std::vector<Phase> step_phases(const hzd::ClosedLoop& closed_loop);

/// One phase simulated from its start with the gait's parameters.
struct PhaseOutcome {
  bool ok = false;
  std::string failure;     ///< why not (stop reason and message)
  double duration = 0.0;   ///< t_k
  Eigen::VectorXd x_minus; ///< closed-loop state at the end, before the reset
  Eigen::VectorXd x_plus;  ///< after the reset into the next phase
  sim::SimulationResult simulation;  ///< the run (with trajectory only when asked for)
};

/// Characteristic magnitudes used to scale variables and constraints (docs/optimisation-problems.md).
struct Scales {
  Eigen::VectorXd coordinate;  ///< per q_j: scaling.length / |T| for lengths, 1 / |T| (rad) otherwise
  Eigen::VectorXd torque;      ///< per actuator: its limit, else weight × length (N·m)
  double force = 1.0;          ///< N (body weight unless set)
  double length = 1.0, time = 0.5;
  double weight = 0.0;         ///< body weight m g (N): linkage masses and the boom's weight share
};

class GaitNlp {
 public:
  /// Builds the transcription around `initial` (which also supplies the values of the fixed
  /// parameters and of β). The closed loop must have its correction polynomials off (invariance
  /// is imposed through the coefficients). Throws gait::ConfigError for a closed loop without a
  /// periodic cycle of phases, correction polynomials on, or an initial point of the wrong
  /// shape; gait::DataError for a target speed ≤ 0.
  GaitNlp(std::shared_ptr<const hzd::ClosedLoop> closed_loop, OptimisationDescription description,
          double target_speed, const GaitPoint& initial);
  ~GaitNlp();
  GaitNlp(const GaitNlp&) = delete;
  GaitNlp& operator=(const GaitNlp&) = delete;

  const opt::Problem& problem() const;
  const std::vector<Phase>& phases() const;
  const hzd::ClosedLoop& closed_loop() const;
  std::shared_ptr<const hzd::ClosedLoop> closed_loop_ptr() const;
  const OptimisationDescription& description() const;
  double target_speed() const;
  const Scales& scales() const;

  /// The NLP point of a gait (size problem().num_variables()); entries that are eliminated are
  /// dropped. Throws gait::ConfigError on wrong sizes.
  Eigen::VectorXd encode(const GaitPoint& gait) const;
  /// The gait of an NLP point: p with θ⁺ (and α₀, α₁ with exact invariance) computed from the
  /// start states, and the start states themselves.
  GaitPoint decode(const Eigen::VectorXd& w) const;

  /// The unweighted cost of an NLP point (the objective divided by the cost term's weight, which
  /// normalises it to order one for the solver).
  double cost(const Eigen::VectorXd& w) const;
  /// The weight of the cost term (1 / the cost's characteristic magnitude).
  double cost_weight() const;

  /// Simulates phase k of a gait from its own start state (no sensitivities); the run is recorded
  /// with samples every `sample_dt` seconds if sample_dt > 0. The tolerances of the optimisation's
  /// simulations are multiplied by `tolerance_factor`.
  PhaseOutcome simulate_phase(const GaitPoint& gait, int k, double sample_dt = 0.0,
                              double tolerance_factor = 1.0) const;

  /// Settings of the phase simulations (tolerances, t_max, one event).
  sim::SimulationOptions simulation_options(bool sensitivities) const;

  /// Names of the rows of the "workspace" set, "<limit>.max@<phase>" (the limit's largest value
  /// over the phase, bounded above) and "<limit>.min@<phase>" (its smallest, bounded below).
  const std::vector<std::string>& workspace_row_names() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gait::gaitopt
