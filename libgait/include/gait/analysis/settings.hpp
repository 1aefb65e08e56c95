#pragma once
/// The stability pipeline's sections of a problem file (docs/stability.md, "Problem-file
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
  /// Poincaré section for the analysis and for Γ^β; empty: default_section() of the closed loop.
  std::string section;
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
  /// Empty (not given): default_configurations() of the gait.
  std::vector<LoopConfiguration> configurations;
  std::vector<ValidationCase> cases;              ///< default: default_validation_cases()
};

/// The campaign used when neither the problem nor a campaign file has [[validation.cases]]: the
/// nominal run; speed errors of ±2.5, ±5 and ±10 % (every rate scaled, measured on the
/// horizontal coordinate, e.g. p_h); and every local coordinate z_i of the section (`coordinates`,
/// "q.<c>" or "dq.<c>") perturbed by ±(0.02 + 0.02 |z_i*|) at the start. With N local coordinates
/// that is 7 + 2N cases (25 for RABBIT's touchdown section, 29 for MABEL's S_sc→sd), i.e. ≥ 50
/// runs with the two configurations none and beta. The seed-001 campaign (torso errors, a bent
/// knee at impact, pushes, model mismatch, a ground step) names robot coordinates, bodies and
/// springs, so it is data: data/campaigns/mabel_running.toml.
std::vector<ValidationCase> default_validation_cases(const hzd::ClosedLoop& closed_loop,
                                                     const std::vector<std::string>& coordinates,
                                                     const Eigen::VectorXd& fixed_point);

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

/// A campaign file may also carry [stability] and [outer_loop] (e.g. the Γ^γ gains of a robot):
/// the sections it has replace those of `base` (the gait's own settings); [validation] is
/// required as for load_campaign. Throws what load_campaign throws.
AnalysisSettings apply_campaign_file(const AnalysisSettings& base, const std::string& path);

/// none and beta, plus gamma and beta+gamma when the gait defines Γ^γ.
std::vector<LoopConfiguration> default_configurations(bool with_gamma);

/// "sc_sd" when the closed loop has a subphase switch (S_sc→sd, seed 001), else "touchdown".
std::string default_section(const hzd::ClosedLoop& closed_loop);

/// Γ^β design settings from BetaSettings for an orbit (Q, R expanded, limits in the order of the
/// used parameters). Throws gait::ConfigError for a weight list of the wrong length or a limit
/// for an unknown β name.
EventLqrSettings event_lqr_settings(const BetaSettings& beta, const PeriodicOrbit& orbit);

}  // namespace gait::analysis
