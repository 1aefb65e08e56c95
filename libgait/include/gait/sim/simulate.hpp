#pragma once
/// Simulation of a HybridSystem with SUNDIALS CVODES (root finding for the guards) and, on request,
/// exact forward sensitivities of the final state and time with respect to z = (x0, p):
///   within a flow      S' = df/dx S + [0 | df/dp],        S(t0) = [I | 0]   (n x (n + np))
///   at an event tau    dtau/dz = -(dg/dx S- + [0 | dg/dp]) / (dg/dx f- + dg/dt)
///                      S+ = dDelta/dx (S- + f- dtau/dz) + [0 | dDelta/dp] - f+ dtau/dz
/// (the jump, or saltation, correction; it also applies to identity resets when f jumps).
/// See docs/simulation.md.
#include <Eigen/Dense>

#include <algorithm>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/errors.hpp"
#include "gait/sim/hybrid_system.hpp"

namespace gait::sim {

/// Integrator settings. Every field has a documented default; validate() throws ConfigError.
struct SimulationOptions {
  enum class Method { cvodes_bdf, cvodes_adams };
  /// How CVODES corrects the sensitivities in each step: after the state (staggered) or together
  /// with it in one nonlinear system (simultaneous).
  enum class SensitivityCorrector { staggered, simultaneous };

  double rel_tol = 1e-8;          ///< CVODES relative tolerance (> 0)
  double abs_tol = 1e-10;         ///< CVODES absolute tolerance, same for every component (> 0)
  double max_step = 0.0;          ///< largest internal step [s]; 0 = no limit
  long max_num_steps = 100000;    ///< internal steps allowed in one flow segment (between events)
  int max_order = 0;              ///< method order limit; 0 = CVODES default (BDF 5, Adams 12)
  int max_events = 1000;          ///< safety limit on events in one run (Zeno behaviour)
  double t_max = 60.0;            ///< safety limit on simulated time after t0 [s] (> 0)
  bool sensitivities = false;     ///< compute dxf/dz and dtf/dz, z = (x0, p)
  bool sensitivity_error_control = true;  ///< include sensitivities in CVODES's local error test
  /// 0: sensitivities with respect to all of z = (x0, p), n + np columns. k > 0: along k given
  /// directions of z only, the columns of the seed matrix Z ((n + np) × k) that
  /// Simulator::run then takes; the results hold the derivatives along them
  /// (SimulationResult::directional_jacobians, StateExtremum::d_dseed). An optimiser needs only the
  /// directions of its decision variables: fewer columns to integrate and to error-test.
  int sensitivity_directions = 0;
  SensitivityCorrector sensitivity_corrector = SensitivityCorrector::staggered;
  Method method = Method::cvodes_bdf;     ///< both use Newton iterations with a dense user Jacobian
  double sample_dt = 0.0;         ///< trajectory sampling period [s]; 0 = every internal step
  bool record_trajectory = true;  ///< keep per-domain trajectory segments (off for optimisation)
  bool record_events = true;      ///< keep the event log (x-, x+ of every event)
  /// Rows r (m × state_dim, empty for none) of linear functions r·x whose largest and smallest
  /// values over the run are reported in SimulationResult::maxima / minima, with their derivatives
  /// when sensitivities are on. A path constraint held only where a run starts and ends misses
  /// what the state does in between; these are the between. Candidates: the initial state, the
  /// states just before and after every event, the final state, and every interior extremum,
  /// located inside an internal step on CVODES's own interpolant where r·ẋ changes sign.
  Eigen::MatrixXd extremum_rows;

  /// Throws ConfigError naming the first bad field.
  void validate() const;
};

/// When a run stops (besides the safety limits of SimulationOptions and terminal guards).
struct StopCondition {
  enum class Kind { at_event, at_time, after_events };
  /// For event stops: is the final state the one just before the reset (x-) or just after (x+)?
  enum class Side { before_reset, after_reset };

  Kind kind = Kind::at_time;
  int domain = -1;      ///< at_event: the guard's domain
  int guard = -1;       ///< at_event: the guard index in that domain
  int occurrence = 1;   ///< at_event: stop at the occurrence-th firing of (domain, guard), >= 1
  int num_events = 0;   ///< after_events: stop after this many events of any kind, >= 1
  double time = 0.0;    ///< at_time: absolute stop time (> t0)
  Side side = Side::after_reset;

  /// The step map: stop at the occurrence-th crossing of (domain, guard), e.g. a Poincare section.
  static StopCondition at_event(int domain, int guard, Side side = Side::after_reset, int occurrence = 1);
  static StopCondition at_time(double time);
  static StopCondition after_events(int num_events, Side side = Side::after_reset);
};

enum class StopReason {
  reached_stop_event,   ///< StopCondition::at_event satisfied
  reached_stop_time,    ///< StopCondition::at_time satisfied
  reached_event_count,  ///< StopCondition::after_events satisfied
  max_events,           ///< SimulationOptions::max_events reached first
  t_max,                ///< t0 + SimulationOptions::t_max reached first
  terminal_guard,       ///< a guard with a terminal transition fired (e.g. a fall); see terminal_reason
  grazing_event,        ///< sensitivities requested but a guard was crossed tangentially (dg/dt total ~ 0)
  integrator_failure,   ///< CVODES failed; see cvodes_flag / cvodes_flag_name / message
};
std::string to_string(StopReason reason);

/// One stretch of trajectory in one domain, between two events. Samples are stored contiguously:
/// sample k has time[k], state column k of states() (n x N) and output column k of outputs().
struct TrajectorySegment {
  int domain = -1;
  std::string domain_name;
  std::vector<std::string> output_names;
  int state_dim = 0;
  std::vector<double> time;
  std::vector<double> state_data;   ///< column-major n x N
  std::vector<double> output_data;  ///< column-major output_names.size() x N

  Eigen::Index size() const { return static_cast<Eigen::Index>(time.size()); }
  Eigen::Map<const Eigen::MatrixXd> states() const {
    return {state_data.data(), state_dim, size()};
  }
  Eigen::Map<const Eigen::MatrixXd> outputs() const {
    return {output_data.data(), static_cast<Eigen::Index>(output_names.size()), size()};
  }
  /// The row of outputs() that holds channel `name`, or -1 when the segment has no such channel.
  Eigen::Index output_index(const std::string& name) const {
    const auto it = std::find(output_names.begin(), output_names.end(), name);
    return it == output_names.end() ? Eigen::Index{-1} : static_cast<Eigen::Index>(it - output_names.begin());
  }
  /// One output channel over the segment (1 x N). Throws ConfigError for an unknown name.
  Eigen::Map<const Eigen::RowVectorXd, 0, Eigen::InnerStride<>> output(const std::string& name) const {
    const Eigen::Index row = output_index(name);
    if (row < 0) throw ConfigError("no output channel '" + name + "' in domain '" + domain_name + "'");
    const auto channels = static_cast<Eigen::Index>(output_names.size());
    return {output_data.data() + row, size(), Eigen::InnerStride<>(channels)};
  }
};

/// One fired guard. domain_after is -1 for a terminal transition (then x_plus == x_minus).
struct Event {
  double time = 0.0;
  int domain_before = -1;
  int domain_after = -1;
  int guard = -1;
  Eigen::VectorXd x_minus;
  Eigen::VectorXd x_plus;
};

/// Derivatives of the final state xf (n) and final time tf with respect to x0 (n) and p (np).
/// For an event stop they are the derivatives of the step map, event time included.
struct StepJacobians {
  Eigen::MatrixXd dxf_dx0;     ///< n x n
  Eigen::MatrixXd dxf_dp;      ///< n x np
  Eigen::RowVectorXd dtf_dx0;  ///< 1 x n
  Eigen::RowVectorXd dtf_dp;   ///< 1 x np
};

/// The largest or smallest value of one SimulationOptions::extremum_rows row over a run. At an
/// interior extremum r·ẋ = 0, so the derivative is that of r·x at the fixed time (r S(t*)); at an
/// event or the final state it is the total one, the event time's dependence included.
struct StateExtremum {
  double value = 0.0;
  double time = 0.0;
  int domain = -1;
  Eigen::RowVectorXd d_dx0;  ///< 1 x n, with sensitivities only
  Eigen::RowVectorXd d_dp;   ///< 1 x np, with sensitivities only
  Eigen::RowVectorXd d_dseed;  ///< 1 x k instead, with seeded sensitivities
};

/// Derivatives of the final state and time along the seed directions (n × k, 1 × k), for
/// SimulationOptions::sensitivity_directions = k > 0: d xf / dz · Z.
struct DirectionalJacobians {
  Eigen::MatrixXd dxf;
  Eigen::RowVectorXd dtf;
};

/// Integrator work, summed over all flow segments.
struct IntegratorStats {
  long steps = 0;
  long rhs_evals = 0;
  long sens_rhs_evals = 0;
  long jacobian_evals = 0;
  long guard_evals = 0;
  long reinits = 0;
};

struct SimulationResult {
  StopReason stop_reason = StopReason::integrator_failure;
  std::string terminal_reason;     ///< Transition::reason of the terminal guard
  int cvodes_flag = 0;             ///< CVODES return flag (negative) for integrator_failure
  std::string cvodes_flag_name;    ///< its CV_* name
  std::string message;             ///< human-readable explanation of the stop

  double final_time = 0.0;
  Eigen::VectorXd final_state;     ///< x(tf); for event stops x- or x+ according to StopCondition::side
  int final_domain = -1;           ///< domain the final state belongs to
  int num_events = 0;              ///< events fired, counted even when record_events is off

  std::vector<TrajectorySegment> segments;  ///< if record_trajectory
  std::vector<Event> events;                ///< if record_events
  std::optional<StepJacobians> jacobians;   ///< if sensitivities and the run ended by a stop
                                            ///< condition, a safety limit or a terminal guard
  std::optional<DirectionalJacobians> directional_jacobians;  ///< the same, with seeded sensitivities
  std::vector<StateExtremum> maxima, minima;  ///< one per SimulationOptions::extremum_rows row;
                                              ///< over the part of the run before it stopped
  IntegratorStats stats;

  /// True when the run ended as asked by the StopCondition.
  bool reached_stop() const {
    return stop_reason == StopReason::reached_stop_event || stop_reason == StopReason::reached_stop_time ||
           stop_reason == StopReason::reached_event_count;
  }
};

/// A non-input failure of a simulation-based computation (e.g. finite differences whose perturbed
/// runs end differently from the nominal one). Maps to exit code "failure".
class SimulationError : public gait::Error {
 public:
  explicit SimulationError(const std::string& what) : Error(ExitCode::failure, what) {}
};

/// A reusable simulator: owns the CVODES memory, vectors and dense linear solver for one system and
/// one set of options, so that repeated runs (optimisation, finite differences) reinitialise
/// instead of reallocating. Not thread-safe; use one Simulator per thread. The system must outlive
/// the simulator.
class Simulator {
 public:
  /// Throws ConfigError for bad options or a system with n < 1 or np < 0.
  Simulator(const HybridSystem& system, const SimulationOptions& options);
  ~Simulator();
  Simulator(Simulator&&) noexcept;
  Simulator& operator=(Simulator&&) noexcept;
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  /// Simulates from (initial_domain, t0, x0) with parameters p until `stop`, a terminal guard, a
  /// safety limit or an integrator failure (all reported in the result, never thrown).
  /// Throws ConfigError for inconsistent inputs (sizes, domain or guard indices, stop time <= t0);
  /// rethrows any exception thrown by the system's methods.
  SimulationResult run(int initial_domain, double t0, const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                       const StopCondition& stop);
  /// The same with seeded sensitivities (SimulationOptions::sensitivity_directions = k > 0): Z is
  /// the (n + np) × k seed matrix. Throws ConfigError if the options are not seeded, Z has another
  /// shape or is not finite (and the plain run() throws it for seeded options).
  SimulationResult run(int initial_domain, double t0, const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                       const StopCondition& stop, const Eigen::MatrixXd& seeds);

  const SimulationOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-shot convenience: Simulator(system, options).run(...).
SimulationResult simulate(const HybridSystem& system, int initial_domain, double t0, const Eigen::VectorXd& x0,
                          const Eigen::VectorXd& p, const StopCondition& stop,
                          const SimulationOptions& options = {});

/// Finite-difference twin of the exact sensitivities: central differences of (xf, tf) over
/// z = (x0, p) with steps relative_step * max(1, |z_k|), i.e. 2 (n + np) extra runs without
/// sensitivities. Throws SimulationError if the nominal run does not reach its stop condition or a
/// perturbed run ends differently (other stop reason, event count or final domain): the step map
/// is then not differentiable at that step size. ConfigError as for Simulator::run.
StepJacobians finite_difference_step_jacobians(const HybridSystem& system, int initial_domain, double t0,
                                               const Eigen::VectorXd& x0, const Eigen::VectorXd& p,
                                               const StopCondition& stop, const SimulationOptions& options,
                                               double relative_step = 1e-6);

/// How step Jacobians are obtained by step_jacobians().
enum class JacobianMethod { exact_sensitivities, central_differences };

/// The step Jacobians by the chosen method (exact: one run with sensitivities). Throws
/// SimulationError if the run does not reach its stop condition; otherwise as above.
StepJacobians step_jacobians(const HybridSystem& system, int initial_domain, double t0, const Eigen::VectorXd& x0,
                             const Eigen::VectorXd& p, const StopCondition& stop, const SimulationOptions& options,
                             JacobianMethod method, double fd_relative_step = 1e-6);

}  // namespace gait::sim
