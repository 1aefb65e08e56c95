#pragma once
/// What the [optimisation] sections of a problem file say (docs/problem-files.md, "Optimisation";
/// docs/optimisation-problems.md), checked against the closed loop they optimise: the target
/// speed, which gait quantities are decision variables, the cost, the constraints, the scaling,
/// the solver, the simulation accuracy and the cold-start initial guess.
///
/// All numbers are SI (m, s, N, N·m, rad). Names of gait parameters are the entry names of the
/// closed loop's parameter vector (gait/hzd/parameters.hpp), e.g. "alpha.stance.q_Tor.3" or
/// "vc.stance_compression.u_mLS_st.stiffness".
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gait/hzd/closed_loop.hpp"
#include "gait/opt/evaluator.hpp"
#include "gait/opt/solver.hpp"

namespace gait::gaitopt {

/// How hybrid invariance (y = 0, ẏ = 0 right after each transition) is obtained.
enum class InvarianceMode {
  exact,       ///< α₀ = H q⁺ + y₀, α₁ = α₀ + H q̇⁺ (θ⁻ − θ⁺)/(M θ̇⁺) from the phase's start state
  constraint,  ///< α₀, α₁ are decision variables and those equations are equality constraints
};

/// The objective, over one step of duration T and length ℓ (SPEC §4, seed 001 eq. 80).
enum class CostKind {
  energy_per_distance,  ///< (1/ℓ) ∫₀ᵀ ‖u‖² dt                                (N²·m·s, default)
  torque_squared,       ///< ∫₀ᵀ Σ_i (u_i / u_max,i)² dt, actuators without a limit: u_max = 1 (s)
  cost_of_transport,    ///< κ ∫₀ᵀ ‖u‖² dt / (m g ℓ): Joule losses per weight and distance (1)
};

/// Where the cold-start guess comes from (gait/gaitopt/initial_guess.hpp).
enum class GuessMethod {
  slip,     ///< a spring-mass running gait at the target speed (running robots)
  walking,  ///< an inverted-pendulum walking step at the target speed (one domain, one impact)
  gait,     ///< the problem file's [gait] / [initial_gait] section (gait/hzd/gait.hpp)
};

/// How the step is transcribed into an NLP.
enum class Formulation {
  multiple_shooting,  ///< simulated phases with CVODES sensitivities (GaitNlp, gait_nlp.hpp)
  zero_dynamics,      ///< the step on the zero-dynamics surface by quadrature (ZeroDynamicsNlp,
                      ///< zero_dynamics_nlp.hpp): one domain, one degree of underactuation
};

/// Settings of the zero-dynamics formulation ([optimisation.zero_dynamics]).
struct ZeroDynamicsSettings {
  int intervals = 24;                  ///< Chebyshev intervals of the quadrature (nodes − 1)
  std::string solver = "nlopt-slsqp";  ///< its main solver; options as for any solver in [optimisation.solver]
  /// Options of a solver for this formulation only, by solver name, on top of (and overriding)
  /// that solver's options in [optimisation.solver] (e.g. Ipopt's exact Hessian, too costly for
  /// the multiple-shooting NLP).
  std::map<std::string, std::map<std::string, opt::OptionValue>> options_by_solver;
};


/// Bounds on one gait parameter (by entry name) that is a decision variable.
struct ParameterBound {
  std::string name;
  int index = -1;  ///< into the closed loop's parameter vector
  double lower = -1e300, upper = 1e300;
};

struct VariableSettings {
  InvarianceMode hybrid_invariance = InvarianceMode::exact;
  /// Parameter entries held at their initial value (besides θ⁺, set from the phase start state,
  /// and the event parameters β, which stay 0).
  std::vector<std::string> fixed;
  std::vector<int> fixed_indices;
  bool virtual_compliance = true;  ///< k_vc and q̄ of every subphase are free
  bool switches = true;            ///< subphase switch phases (θ_sc→sd) are free
  std::vector<ParameterBound> bounds;
};

struct CostSettings {
  CostKind kind = CostKind::energy_per_distance;
  /// κ (W per (N·m)²) of cost_of_transport: winding resistance / torque constant², at the joint.
  double loss_coefficient = 1.0;
};

/// A time-fraction bound: lower ≤ (time in `domain`) / step time ≤ upper.
struct DomainFraction {
  std::string domain;  ///< hybrid-model domain, e.g. "flight"
  int hybrid_domain = -1;
  double lower = 0.0, upper = 1.0;
};

/// Bounds on a coordinate at the end of a hybrid domain: its value in x⁻, before the guard's
/// reset (end_bounds = { <domain> = { <coordinate> = [lower, upper] } }).
struct EndBound {
  std::string domain;
  int hybrid_domain = -1;
  std::string coordinate;
  int coordinate_index = -1;
  double lower = 0.0, upper = 0.0;
};

struct ConstraintSettings {
  bool torque_limits = true;   ///< ∫ max(0, |u_i| − u_max,i)² dt ≤ path_tolerance
  bool workspace = true;       ///< the robot file's [[limits]] over every phase (its extrema) and on the Bézier hull
  bool normal_force = true;    ///< ∫ max(0, F_min − F_N)² dt ≤ path_tolerance
  bool friction = true;        ///< ∫ max(0, |F_T| − μ F_N)² dt ≤ path_tolerance
  bool clearance = true;       ///< ∫ max(0, c(s) − z_toe)² dt ≤ path_tolerance
  bool phase_monotone = true;  ///< ∫ max(0, ṡ_min − ṡ)² dt ≤ path_tolerance
  bool speed = true;           ///< step length / step time = target speed
  /// Normal ground force right after each contact begins ≥ this fraction of the body weight
  /// (the integral above cannot see a negative force that lasts an instant).
  double contact_start_force = 0.0;
  double speed_tolerance = 0.0;  ///< m/s: |v − v_target| ≤ speed_tolerance
  std::vector<DomainFraction> domain_fractions;
  /// Keeps an optimum off a non-smooth point of the step map: MABEL's stance must end (normal
  /// force zero) with the unilateral B-spring still compressed, or liftoff and the spring
  /// reaching its stop coincide and the step map has a kink there.
  std::vector<EndBound> end_bounds;
  /// Normalised phase s at which each domain's last phase ends (its guard fires). Below 1 so that
  /// the event stays inside the Bézier polynomial's range [0, 1] (outside, the closed loop
  /// continues h_d along its end tangent and h_d'' jumps to 0: the flow is not smooth there).
  double phase_end = 0.98;
  /// Allowed value of each violation integral, in its scaled units (see ScalingSettings).
  double path_tolerance = 1e-8;
};

struct ScalingSettings {
  double length = 1.0;  ///< m: characteristic length (positions; velocities by length/time)
  double time = 0.5;    ///< s: characteristic step time
  /// N: force scale; absent = the robot's weight (linkage and boom weight).
  std::optional<double> force;
  /// N·m: torque scale of every actuator; absent = each actuator's limit (body weight × length
  /// if it has none).
  std::optional<double> torque;
};

struct SolverSettings {
  std::string name = "ipopt";  ///< a name of gait::opt::solver_names()
  double tolerance = 1e-6;
  double constraint_tolerance = 1e-7;
  int max_iterations = 500;
  double max_time = opt::infinity;  ///< s of wall time
  opt::DerivativeMode derivatives = opt::DerivativeMode::exact;
  int print_level = 0;
  std::map<std::string, opt::OptionValue> options;  ///< passed to the solver `name`
  /// Options of the other solvers, by solver name: used when `--solver`, `polish` or
  /// `finish_with` runs that solver instead.
  std::map<std::string, std::map<std::string, opt::OptionValue>> options_by_solver;
  /// Feasibility stages run before the solver `name`, in order: each is a Levenberg–Marquardt
  /// solve ("lm", the cost ignored) from the previous stage's point, with the listed constraint
  /// groups (relaxable_constraint_groups()) switched off. Empty: no stages.
  std::vector<std::vector<std::string>> feasibility_stages;
  /// m/s: a stage that enforces the speed, starting from a gait whose speed differs from the
  /// target by more than this, first solves at intermediate target speeds this far apart.
  double feasibility_speed_step = 0.05;
  /// When the main solver ends without converging, an "lm" solve with every constraint from its
  /// best point; a feasible result replaces the best point written (gait optimize).
  bool polish = false;
  /// When the main solver (after the polish) has not converged, this solver continues from the
  /// best (polished) point with half the time left; its outcome is the design's. Empty: none.
  std::string finish_with;
};

/// The names `feasibility_stages` may relax: speed, domain_fractions, contact_start_force,
/// clearance, friction, torque_limits, normal_force, phase_monotone, workspace.
const std::vector<std::string>& relaxable_constraint_groups();

/// `constraints` with the named groups switched off. Throws gait::ConfigError for an unknown name.
ConstraintSettings relaxed(ConstraintSettings constraints, const std::vector<std::string>& groups);

/// Where the closed loop's flow, guard and reset Jacobians inside the sensitivity integration
/// come from (the sensitivities themselves are always integrated by CVODES with the saltation
/// jumps at the events).
enum class ModelJacobians {
  automatic,           ///< ClosedLoop::flow_jacobians / guard_gradients / reset_jacobians (AutoDiff)
  central_difference,  ///< central differences of ClosedLoop::flow / guards / reset (default)
};

struct SimulationSettings {
  double rel_tol = 1e-8;
  double abs_tol = 1e-9;
  double max_phase_time = 3.0;  ///< s: a phase that has not ended by then fails the evaluation
  ModelJacobians model_jacobians = ModelJacobians::central_difference;
  double difference_step = 6e-6;  ///< relative step of the central differences (≈ ∛ε)
  /// Include the sensitivities in CVODES's local error test. Off by default: the sensitivities
  /// then share the states' steps (about half the steps), and the derivative tests show them
  /// accurate to the finite-difference noise; with difference-quotient model Jacobians, on, the
  /// quotients' round-off makes tight tolerances unreachable.
  bool sensitivity_error_control = false;
  /// Sensitivity columns of a Jacobian evaluation: one per decision variable a phase depends on
  /// (seeded, the default), or all of the phase's start state and parameters (n + np columns).
  bool seeded_sensitivities = true;
  /// Phases simulated concurrently in one evaluation (multiple shooting makes them independent);
  /// 0: one thread per core, at most one per phase. The results do not depend on it: each phase
  /// is the same computation on whichever thread runs it. Not a problem-file key: it says how to
  /// run, not what to solve (`gait optimize --jobs`).
  int threads = 1;
};

/// The cold-start heuristic (gait/gaitopt/initial_guess.hpp).
struct GuessSettings {
  GuessMethod method = GuessMethod::gait;
  std::string hip_point = "hip";
  std::string stance_toe = "toe_st";
  std::string swing_toe = "toe_sw";
  double leg_length = 0.0;        ///< m: hip-to-toe distance at touchdown (slip, walking)
  double leg_stiffness = 0.0;     ///< N/m: SLIP leg stiffness (slip)
  double flight_fraction = 0.3;   ///< SLIP flight time / step time (slip)
  double step_length = 0.0;       ///< m (walking)
  double swing_height = 0.1;      ///< m: peak height of the swing toe above the ground
  double trailing_retraction = 0.05;  ///< m: how much shorter the old stance leg is at touchdown (slip)
  std::vector<std::pair<std::string, double>> posture;   ///< coordinate → held value (e.g. q_Tor)
  std::vector<std::pair<std::string, double>> ik_start;  ///< coordinate → first IK iterate
  /// Closed-loop steps simulated from the guess before solving, each starting where the last
  /// ended (settle_gait in initial_guess.hpp); 0 = off.
  int settle_steps = 0;
};

struct OptimisationDescription {
  std::string file;
  double speed = 0.0;  ///< target average speed (m/s), `--speed` overrides
  Formulation formulation = Formulation::multiple_shooting;  ///< `--formulation` overrides
  ZeroDynamicsSettings zero_dynamics;
  VariableSettings variables;
  CostSettings cost;
  ConstraintSettings constraints;
  ScalingSettings scaling;
  SolverSettings solver;
  SimulationSettings simulation;
  GuessSettings initial_guess;
};

/// Names of the cost kinds, invariance modes and guess methods as written in problem files.
std::string to_string(CostKind kind);
std::string to_string(InvarianceMode mode);
std::string to_string(GuessMethod method);
std::string to_string(Formulation formulation);
/// The formulation of a name ("multiple_shooting", "zero_dynamics"), or std::nullopt.
std::optional<Formulation> formulation_from_string(const std::string& name);
/// The description with the zero-dynamics formulation's options of `solver` merged into
/// [optimisation.solver]'s for that solver (where solver_options() reads them).
OptimisationDescription with_zero_dynamics_options(OptimisationDescription description, const std::string& solver);

/// Reads the [optimisation] table of `problem_file` (other sections are ignored) and checks it
/// against the closed loop: parameter names, coordinates, points and domains must exist. Throws
/// gait::NoInputError if the file cannot be read; gait::DataError
/// "<file>:<line>: <key path>: <reason>" for a missing, unknown or mistyped key, a value out of
/// range (e.g. speed ≤ 0, lower > upper) or an unknown name.
OptimisationDescription load_optimisation_description(const std::string& problem_file,
                                                      const hzd::ClosedLoop& closed_loop);

}  // namespace gait::gaitopt
