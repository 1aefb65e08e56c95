#pragma once
/// The stability pipeline's sections of a problem file (docs/stability-pipeline.md, "Problem-file
/// sections"): [stability], [outer_loop.beta], [[outer_loop.gamma]], [validation] with
/// [[validation.cases]]. Every section and key is optional; defaults are documented there and in
/// the structs below. A campaign file (`gait validate --campaign FILE`) has the same [validation]
/// layout.
#include <Eigen/Dense>

#include <string>
#include <vector>

#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/outer_loop.hpp"

namespace gait::analysis {

struct StabilitySettings {
  std::string section = "sc_sd";  ///< Poincaré section for the analysis and for Γ^β
  int settle_steps = 300;         ///< map applications before Newton (OrbitOptions::settle_steps)
  double settle_tolerance = 1e-4;
};

/// Γ^β as configured: weights as scalars (× identity) or diagonals, β subset, saturation.
struct BetaSettings {
  std::vector<std::string> parameters;  ///< subset of β names; empty: all
  std::vector<double> Q;                ///< one value (× I on δz) or one per state (diagonal)
  std::vector<double> R;                ///< one value (× I) or one per β entry
  /// Saturation per β name (without "beta."); absent names are unbounded.
  std::vector<std::pair<std::string, std::pair<double, double>>> limits;
};

/// One validation case: a perturbation and/or a model change, with a name.
struct ValidationCase {
  std::string name;
  std::string kind;  ///< nominal, coordinate, speed, impact, push, body_mass, spring_stiffness, cable, ground
  Perturbation perturbation;
  /// Model changes applied to the robot file for body_mass / spring_stiffness.
  std::string body;                   ///< body_mass: body name
  std::vector<std::string> springs;   ///< spring_stiffness: names (empty: all)
  double scale = 1.0;                 ///< body_mass, spring_stiffness
  ModelChange model;                  ///< cable and ground fields (true_plant is built later)
};

/// Which outer loops a run uses.
struct LoopConfiguration {
  std::string name;  ///< "none", "beta", "gamma", "beta+gamma"
  bool beta = false;
  bool gamma = false;
};

/// "none", "beta", "gamma", "beta+gamma" (also "gamma+beta"); gait::ConfigError otherwise.
LoopConfiguration parse_loop_configuration(const std::string& name);

struct ValidationSettings {
  int steps = 40;
  double tolerance = 1e-3;  ///< RunSettings::converged_tolerance
  std::vector<LoopConfiguration> configurations;  ///< default: none, beta, gamma, beta+gamma
  std::vector<ValidationCase> cases;              ///< default: default_validation_cases()
};

/// The campaign used when a problem has no [[validation.cases]]: the nominal run and hip speed
/// errors of ±10 % (the rate of the re-origin coordinate, e.g. p_h). The seed-001 campaign
/// (torso errors, a bent knee at impact, pushes, model mismatch, a ground step) names robot
/// coordinates, bodies and springs, so it is data: problems/mabel_running.toml [validation].
std::vector<ValidationCase> default_validation_cases(const hzd::ClosedLoop& closed_loop);

struct AnalysisSettings {
  StabilitySettings stability;
  BetaSettings beta;
  GammaLaw gamma;
  ValidationSettings validation;
  bool has_validation_cases = false;  ///< [[validation.cases]] given
};

/// Parses the sections from the text of a problem file (`origin` names it in messages). Throws
/// gait::DataError "<origin>:<line>: <key>: <reason>" for a mistyped or unknown key, an unknown
/// case kind or side, or a non-positive count.
AnalysisSettings parse_analysis_settings(const std::string& text, const std::string& origin);

/// Reads only [validation] from a campaign file. Throws gait::NoInputError if it cannot be read,
/// DataError as above.
ValidationSettings load_campaign(const std::string& path, bool* has_cases = nullptr);

/// Γ^β design settings from BetaSettings for an orbit (Q, R expanded, limits in the order of the
/// used parameters). Throws gait::ConfigError for a weight list of the wrong length or a limit
/// for an unknown β name.
EventLqrSettings event_lqr_settings(const BetaSettings& beta, const PeriodicOrbit& orbit);

}  // namespace gait::analysis
