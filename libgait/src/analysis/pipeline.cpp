#include "gait/analysis/pipeline.hpp"

#include "gait/errors.hpp"

namespace gait::analysis {

std::string gait_section(const GaitSource& source, const std::string& requested) {
  if (!requested.empty()) return canonical_section_name(requested);
  if (!source.settings.stability.section.empty()) return canonical_section_name(source.settings.stability.section);
  return default_section(*source.problem.closed_loop);
}

PeriodicOrbit find_run_orbit(const GaitSource& source, const std::string& section) {
  OrbitOptions options;
  options.finite_differences = false;
  options.restricted_map = false;
  return find_gait_orbit(source, section, options);
}

void apply_campaign(GaitSource& source, const std::string& campaign) {
  if (!campaign.empty()) source.settings = apply_campaign_file(source.settings, campaign);
}

EventLqr gait_beta_loop(const GaitSource& source, const PeriodicOrbit& orbit, bool* stored,
                        const EventLqrSettings* override) {
  const EventLqrSettings settings = override ? *override : event_lqr_settings(source.settings.beta, orbit);
  if (stored) *stored = false;
  if (!override && source.table.lqr) {
    const auto& l = *source.table.lqr;
    try {
      EventLqrSettings limits_only = event_lqr_settings(source.settings.beta, orbit);
      EventLqr d = event_lqr_from_gain(orbit, l.state_names, l.parameter_names, l.gain, limits_only.lower,
                                       limits_only.upper);
      d.Q = l.Q;
      d.R = l.R;
      d.dare.P.resize(0, 0);
      d.dare.K = d.K;
      d.dare.relative_residual = l.riccati_residual;
      if (stored) *stored = true;
      return d;
    } catch (const DataError&) {
      // A gain for other coordinates (another section): design anew.
    } catch (const ConfigError&) {
    }
  }
  return design_event_lqr(orbit, settings);
}

std::optional<GammaController> gait_gamma_loop(const GaitSource& source, const PeriodicOrbit& orbit) {
  if (source.settings.gamma.empty()) return std::nullopt;
  return make_gamma_controller(orbit, source.settings.gamma);
}

}  // namespace gait::analysis
