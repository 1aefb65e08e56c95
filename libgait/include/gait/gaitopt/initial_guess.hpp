#pragma once
/// Loading a problem for optimisation and building the starting gait of the NLP (SPEC §4).
///
/// Starting gaits:
///  - from the problem file's [gait] / [initial_gait] section (method = "gait"): the gait is
///    simulated through one step, each phase started from where the previous one ended, with
///    θ⁺ (and, for exact hybrid invariance, α₀, α₁) re-imposed from every phase's start state;
///  - a SLIP running gait at the target speed (method = "slip", gait/gaitopt/slip.hpp) or an
///    inverted-pendulum walking step (method = "walking"): a reference motion of hip and toes is
///    turned into configurations by inverse kinematics, its outputs are fitted with Bézier
///    polynomials, virtual-compliance parameters are fitted to the inverse-dynamics inputs, and
///    the phase starts are taken from the reference (docs/optimisation-problems.md);
///  - from an earlier optimised gait (an HDF5 gait table written by `gait optimize`).
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/gaitopt/description.hpp"
#include "gait/gaitopt/gait_nlp.hpp"
#include "gait/gaitopt/slip.hpp"
#include "gait/hzd/closed_loop.hpp"
#include "gait/hzd/gait.hpp"
#include "gait/io/gait_table.hpp"

namespace gait::gaitopt {

/// A problem file loaded for optimisation.
struct OptimisationProblem {
  std::string file;          ///< the problem file
  std::string robot_file;    ///< resolved robot file
  std::string problem_text;  ///< both files verbatim, for the gait table
  std::string robot_text;
  std::shared_ptr<const hzd::HybridPlant> plant;
  /// The closed loop with correction polynomials off (hybrid invariance is imposed exactly).
  std::shared_ptr<const hzd::ClosedLoop> closed_loop;
  OptimisationDescription description;
  std::optional<hzd::Gait> gait;  ///< [gait] (preferred) or [initial_gait], if present
};

/// Loads a problem file: [robot], [controller], [optimisation] and, if present, the gait section.
/// Throws as hzd::load_plant, hzd::load_controller_description, load_optimisation_description
/// and hzd::load_gait; gait::DataError if the initial-guess method is "gait" and the file has no
/// gait section.
OptimisationProblem load_optimisation_problem(const std::string& problem_file);

/// Sets θ⁺ of the phase's domain to θ(q) of `start` (2n) and, if `leading_coefficients`, α₀ and
/// α₁ to the hybrid-invariance values (α₀ = H q + y₀, α₁ = α₀ + H q̇ (θ⁻ − θ⁺)/(M θ̇)).
/// Throws gait::ConfigError if θ̇ = 0 at the start (no invariant coefficients exist).
void impose_invariance(const hzd::ClosedLoop& closed_loop, const Phase& phase, const Eigen::VectorXd& start,
                       bool leading_coefficients, Eigen::VectorXd& parameters);

/// What building a starting gait reports.
struct GuessReport {
  std::string method;
  std::vector<std::string> notes;  ///< one line each, e.g. the SLIP gait's step time
  std::optional<SlipGait> slip;
};

/// The gait of `parameters` simulated through one step from `start` (2n) in phase `first` (other
/// phases start where the previous ended; `options` as GaitNlp::simulation_options(false)). With `exact`, θ⁺ and α₀, α₁ of each domain are
/// re-imposed from its first phase's start. If `end_state` is given it receives the post-reset
/// state (q, q̇) (2n) after the last phase, i.e. the start of the next step. Throws
/// gait::ConfigError naming the phase if one does not reach its guard (a fall, the time limit, an
/// integrator failure).
GaitPoint chain_phases(const hzd::ClosedLoop& closed_loop, const std::vector<Phase>& phases,
                       const sim::SimulationOptions& options, Eigen::VectorXd parameters,
                       const Eigen::VectorXd& start, int first, bool exact, Eigen::VectorXd* end_state = nullptr);

/// Lets a starting gait settle onto the closed loop's own periodic motion: up to `steps` times,
/// one step is simulated from the first phase's start (chain_phases, invariance re-imposed) and
/// the next step starts from where it ended, z ← Δ(x⁻(z)). Stops early when the step map has
/// converged (max |Δz| ≤ 1e-10) or a step fails (the last complete step is kept). For a stable
/// closed loop this removes the periodicity violation of a heuristic guess before the solver
/// starts; an unstable one is left after the first steps that still complete. Returns the number
/// of steps simulated.
int settle_gait(const hzd::ClosedLoop& closed_loop, const std::vector<Phase>& phases,
                const sim::SimulationOptions& options, bool exact, int steps, GaitPoint& gait);

/// The starting gait of the problem's initial-guess method at the target speed.
/// Throws gait::ConfigError (with the reason) when the heuristic cannot build one.
GaitPoint initial_gait(const OptimisationProblem& problem, double target_speed, GuessReport* report = nullptr);

/// A starting gait from an optimised gait table (warm start). The table must come from the same
/// controller: its "p.<entry>" and "start.<phase>.<state>" parameters are read back. Throws
/// gait::DataError naming the first missing entry.
GaitPoint gait_from_table(const io::GaitTable& table, const hzd::ClosedLoop& closed_loop);

}  // namespace gait::gaitopt
