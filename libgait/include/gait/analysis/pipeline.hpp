#pragma once
/// The steps the command-line tools `gait stability`, `gait lqr` and `gait validate` share
/// (docs/stability.md): the outer loops of a gait from its file.
#include <optional>
#include <string>

#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"

namespace gait::analysis {

/// The Poincaré section to analyse: `requested` when given, else the problem file's
/// [stability] section key, else default_section() of the closed loop (sc_sd for running with
/// subphases, touchdown otherwise). Canonical name; throws gait::ConfigError for an unknown one.
std::string gait_section(const GaitSource& source, const std::string& requested = "");

/// The orbit that closed-loop runs start from (gait validate, gait simulate --outer-loop): Newton
/// on `section` only, without the finite-difference twins and the restricted map.
PeriodicOrbit find_run_orbit(const GaitSource& source, const std::string& section);

/// Replaces the gait's pipeline settings by the sections of a campaign file
/// (apply_campaign_file); nothing when `campaign` is empty.
void apply_campaign(GaitSource& source, const std::string& campaign);

/// Γ^β of a gait: the gain stored in the gait table when its states match the orbit's (the
/// saturation from the problem file's [outer_loop.beta.limits]), otherwise designed with the
/// problem file's settings (or `override` when given). `stored` tells which.
EventLqr gait_beta_loop(const GaitSource& source, const PeriodicOrbit& orbit, bool* stored = nullptr,
                        const EventLqrSettings* override = nullptr);

/// Γ^γ of a gait from [[outer_loop.gamma]], or nothing when the problem file defines none.
std::optional<GammaController> gait_gamma_loop(const GaitSource& source, const PeriodicOrbit& orbit);

}  // namespace gait::analysis
