#pragma once
/// The standard figures of a gait table (docs/plots.md), after seed 001: eigenvalues against
/// the unit circle, phase portraits (Figs. 13–15), actuator torques (Fig. 9), ground reaction
/// force (Fig. 11), virtual-constraint outputs, and stick figures of a few steps (Fig. 12).
/// Each builder throws gait::DataError saying what is missing when the table lacks the data.
#include <string>
#include <vector>

#include "gait/io/gait_table.hpp"
#include "gait/plot/figure.hpp"

namespace gait::plot {

enum class GaitPlot { eigenvalues, phase, torques, grf, outputs, stick };

/// "eigenvalues", "phase", "torques", "grf", "outputs" or "stick"; gait::ConfigError otherwise.
GaitPlot parse_gait_plot(const std::string& name);

/// Eigenvalues of the restricted and full-order Poincaré maps (inner loop only) and of the
/// closed loop with the LQR outer loop, as separate series, with the unit circle; equal aspect.
/// Needs at least one of table.restricted_map, full_order_map, lqr with eigenvalues.
Figure eigenvalue_figure(const io::GaitTable& table);

/// q against q̇ for each coordinate in `coordinates` (all coordinates if empty), one panel each,
/// one series per trajectory segment coloured by domain, dashed lines for the jumps at the
/// transitions (including last → first segment of the periodic step), and circles where θ
/// crosses a subphase switch value. Needs trajectories; an unknown coordinate is a ConfigError.
Figure phase_portrait_figure(const io::GaitTable& table, const std::vector<std::string>& coordinates = {});

/// Inputs u against time over the step, one series per input, gaps at the transitions, dotted
/// lines at segment boundaries. Needs u in at least one segment.
Figure torque_figure(const io::GaitTable& table);

/// Ground reaction force components against time (segments that have them, i.e. stance).
Figure ground_force_figure(const io::GaitTable& table);

/// Virtual-constraint outputs y against time, one panel per domain with outputs.
Figure output_figure(const io::GaitTable& table);

/// Stick figures of `steps` consecutive steps (each shifted by the metric "step_length"), a few
/// frames per segment, links coloured by group, lighter in the first domain (stance), and the
/// ground line; equal aspect. Needs stick points and links; steps > 1 needs "step_length".
Figure stick_figure(const io::GaitTable& table, int steps = 3);

struct GaitPlotOptions {
  std::vector<std::string> coordinates;  ///< phase portraits only
  int steps = 3;                         ///< stick figures only
  int width = 0, height = 0;             ///< px; 0 keeps the figure's default size
};

/// Dispatches to the builders above.
Figure gait_figure(const io::GaitTable& table, GaitPlot what, const GaitPlotOptions& options = {});

}  // namespace gait::plot
