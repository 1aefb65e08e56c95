#pragma once
/// The steps the command-line tools `gait stability`, `gait lqr` and `gait validate` share
/// (docs/stability-pipeline.md): the outer loops of a gait from its file.
#include <optional>
#include <string>

#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/outer_loop.hpp"
#include "gait/analysis/periodic_orbit.hpp"

namespace gait::analysis {

/// Γ^β of a gait: the gain stored in the gait table when its states match the orbit's (the
/// saturation from the problem file's [outer_loop.beta.limits]), otherwise designed with the
/// problem file's settings (or `override` when given). `stored` tells which.
EventLqr gait_beta_loop(const GaitSource& source, const PeriodicOrbit& orbit, bool* stored = nullptr,
                        const EventLqrSettings* override = nullptr);

/// Γ^γ of a gait from [[outer_loop.gamma]], or nothing when the problem file defines none.
std::optional<GammaController> gait_gamma_loop(const GaitSource& source, const PeriodicOrbit& orbit);

}  // namespace gait::analysis
