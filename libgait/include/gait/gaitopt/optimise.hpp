#pragma once
/// Running a gait optimisation and judging its result: the solve on a gait::opt::Solver, the
/// acceptance checks of the optimised gait (one simulated step returns to its start, speed, time
/// fractions, torque limits, normal force, clearance, workspace) and the gait table written by
/// `gait optimize` (docs/optimisation-problems.md).
#include <Eigen/Dense>

#include <atomic>
#include <optional>
#include <string>
#include <vector>

#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/initial_guess.hpp"
#include "gait/io/gait_table.hpp"
#include "gait/opt/solver.hpp"

namespace gait::gaitopt {

/// What one simulated step of a gait gives, and the numbers the acceptance checks judge.
struct GaitMetrics {
  double speed = 0.0;          ///< step length / step time (m/s)
  double step_length = 0.0;    ///< m
  double step_time = 0.0;      ///< s
  double cost = 0.0;           ///< the problem's cost at this gait
  double periodicity_error = 0.0;  ///< max |x(T) − x(0)| over (q, q̇) after one chained step
  std::vector<std::string> domain_names;  ///< hybrid-model domains of the step
  std::vector<double> domain_fractions;   ///< time fraction of each
  double contact_fraction = 0.0;  ///< time in domains holding the stance toe (stance fraction)
  std::vector<std::string> actuator_names;
  Eigen::VectorXd peak_torque;        ///< max |u_i| over the step
  Eigen::VectorXd torque_limit;       ///< u_max,i (∞ if none)
  double peak_torque_ratio = 0.0;     ///< max_i peak_i / limit_i over limited actuators
  double min_normal_force = 0.0;      ///< min normal ground force over contact domains (N)
  double max_friction_ratio = 0.0;    ///< max |F_T| / F_N over contact domains
  double min_toe_clearance = 0.0;     ///< lowest height of a toe that is not on the ground (m), phase ends excluded
  double peak_swing_height = 0.0;     ///< highest swing-toe height (m)
  double max_workspace_excess = 0.0;  ///< largest violation of a robot-file limit over the samples
  double max_path_integral = 0.0;     ///< largest violation integral (accumulators), scaled
  bool simulated = false;             ///< false if the chained step fell or failed
  std::string failure;
};

struct AcceptanceCriteria {
  double periodicity = 1e-6;        ///< max |x(T) − x(0)|
  double speed_relative = 0.01;     ///< |v − v_target| / v_target
  double torque_relative = 1e-3;    ///< peak ≤ limit (1 + this)
  double min_normal_force = 0.0;    ///< N: normal force must stay above this (strictly for 0)
  double clearance = 0.0;           ///< m: toes off the ground stay above this
  double workspace = 1e-6;          ///< limit excess allowed
  /// Excess of a time fraction over its bounds allowed: the NLP's fraction rows are unscaled, so
  /// a solution within a constraint tolerance of 1e-6 may end 1e-7 below 20 %.
  double fraction = 1e-6;
  /// Time-fraction bounds per hybrid domain (from the problem's domain_fractions by default).
  std::vector<DomainFraction> fractions;
};

struct AcceptanceCheck {
  std::string name;
  bool passed = false;
  double value = 0.0;
  std::string detail;  ///< value against the criterion, in words
};

struct AcceptanceReport {
  bool passed = false;
  std::vector<AcceptanceCheck> checks;
  GaitMetrics metrics;
  /// The sampled trajectory of every phase (for the gait table), empty if not simulated.
  std::vector<PhaseOutcome> phases;
};

/// Simulates one step of `gait` by chaining its phases from the start of the first (each next
/// phase from the previous one's post-reset state, unlike the optimiser's multiple shooting),
/// samples every `sample_dt` s and evaluates the metrics and checks.
AcceptanceReport check_gait(const GaitNlp& nlp, const GaitPoint& gait, const AcceptanceCriteria& criteria,
                            double sample_dt = 2e-3);

/// What refine_periodic_start did.
struct PeriodicRefinement {
  bool converged = false;
  int newton_steps = 0;
  double initial_error = 0.0;  ///< max |x(T) − x(0)| of one chained step before
  double final_error = 0.0;    ///< and after
  std::string message;
};

/// Makes the gait periodic by single shooting. The controller parameters are held; Newton on
/// F(x₀) = P(x₀) − x₀, with P one chained step from the first phase's start (q, q̇), x₀ moved only
/// along states of the first domain (coordinate constraints and hard stops held in q, every
/// constraint row in q̇; a point constraint holds its point wherever the phase starts), and the
/// Jacobian by central differences along those directions with a step that shrinks with the
/// residual. The starts of the later phases are then the chained states. Multiple shooting leaves
/// continuity errors at the level of the simulation's noise (MABEL: 2e-7 scaled), and one chained
/// step amplifies them to 1e-5–3e-3. The fixed point of the step map is what "periodic" means for
/// the closed loop. The steps simulate at 1/100 of the optimisation's tolerances. Newton stops
/// when a step no longer lowers max |F|, at the simulation's noise, or after `max_steps`. The gait
/// is changed only when max |F| ≤ `tolerance`, by default just inside the acceptance check's 1e-6
/// (MABEL's floor at these tolerances: 0.7–6e-7, measured).
PeriodicRefinement refine_periodic_start(const GaitNlp& nlp, GaitPoint& gait, double tolerance = 9e-7,
                                         int max_steps = 12);

/// Acceptance criteria of a problem: defaults with the problem's domain fractions.
AcceptanceCriteria default_criteria(const OptimisationDescription& description);

/// How to run one optimisation (overrides of the problem's [optimisation.solver] table).
struct OptimiseOptions {
  std::optional<std::string> solver;     ///< ipopt, nlopt-slsqp, nlopt-cobyla, lm
  std::optional<double> max_time;        ///< s of wall time
  std::optional<int> max_iterations;
  std::optional<opt::DerivativeMode> derivatives;
  bool derivative_test = false;          ///< Ipopt's checker at the initial point
  /// Run refine_periodic_start on a near-feasible best point before the acceptance check. Off for
  /// intermediate solves (feasibility stages) whose point only seeds the next solve.
  bool refine_periodic_start = true;
  opt::ProgressCallback progress;
  std::atomic<bool>* stop_request = nullptr;
};

/// The solver options of a problem with the overrides applied.
opt::SolverOptions solver_options(const OptimisationDescription& description, const OptimiseOptions& options);

struct OptimiseResult {
  opt::SolveResult solve;
  GaitPoint best;         ///< the best point seen (or the start if none was complete), its start
                          ///< refined by refine_periodic_start when that converged
  PeriodicRefinement refinement;  ///< run when the best point's largest violation is ≤ 1e-3
  double best_cost = 0.0;
  AcceptanceReport acceptance;
  bool converged() const { return solve.succeeded(); }
};

/// Solves the NLP with `solver` from the NLP's initial point and checks the best point.
/// Throws what the solver throws for bad options (gait::ConfigError).
OptimiseResult optimise(const GaitNlp& nlp, opt::Solver& solver, const OptimiseOptions& options,
                        const AcceptanceCriteria& criteria);

/// The gait table of an optimised gait: identity (robot and problem text), layout, domains with
/// Bézier coefficients and phase ranges, subphases with virtual-compliance values, parameters
/// ("p.<entry>" for the whole parameter vector and "start.<phase>.q|dq.<coordinate>" for the
/// phase starts, so that `--init` restarts exactly), metrics, limits, solver statistics and the
/// sampled trajectories of `acceptance`.
io::GaitTable make_gait_table(const OptimisationProblem& problem, const GaitNlp& nlp, const GaitPoint& gait,
                              const AcceptanceReport& acceptance, const opt::SolveResult* solve);

}  // namespace gait::gaitopt
