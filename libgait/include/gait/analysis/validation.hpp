#pragma once
/// Validation campaigns (seed 001 §III-L, §IV; docs/stability.md, "Validation"): every
/// case (a perturbation or a model change) is run in every outer-loop configuration (none, Γ^β,
/// Γ^γ, both), in parallel on worker threads. Each worker owns its ClosedLoopRunner (simulator
/// workspace); the orbit, the outer-loop designs and the plants are shared read-only. No Ipopt
/// is involved, so threads are safe here.
#include <string>
#include <vector>

#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/settings.hpp"

namespace gait::analysis {

struct CampaignRun {
  std::string case_name;
  std::string case_kind;
  std::string configuration;  ///< "none", "beta", "gamma", "beta+gamma"
  RunResult result;
  double wall_time = 0.0;     ///< s
  std::string error;          ///< a run that threw (bad case), with the message; result unset
};

struct ConfigurationSummary {
  std::string configuration;
  int runs = 0;
  int converged = 0;
  int not_converged = 0;
  int fell = 0;
  int errors = 0;
};

struct CampaignReport {
  std::vector<CampaignRun> runs;  ///< case-major, configurations in the given order
  std::vector<ConfigurationSummary> summary;
  int jobs = 1;
  double wall_time = 0.0;  ///< s, the whole campaign
  int steps = 0;
  double tolerance = 0.0;
};

/// Runs `settings.cases` × `settings.configurations` on the orbit with `jobs` threads (≥ 1).
/// `beta` / `gamma` may be null if no configuration needs them (else gait::ConfigError). Plants
/// for the model cases are built from source.robot_text before the workers start. Errors of a
/// single case (e.g. an unknown coordinate) are recorded in that run, not thrown.
CampaignReport run_campaign(const GaitSource& source, const PeriodicOrbit& orbit, const EventLqr* beta,
                            const GammaController* gamma, const ValidationSettings& settings, int jobs);

}  // namespace gait::analysis
