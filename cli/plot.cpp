// gait plot: figures of a gait table as SVG or PNG (docs/plots.md).
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "gait/errors.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/plot/gait_figures.hpp"

namespace gait::cli {
namespace {

struct PlotCommandOptions {
  std::string input;
  std::string what;
  std::string output;
  std::vector<std::string> coordinates;
  int steps = 3;
  int width = 0;
  int height = 0;
};

int run_plot(const PlotCommandOptions& options) {
  const plot::GaitPlot what = plot::parse_gait_plot(options.what);
  plot::image_format_for(options.output);  // refuse a bad extension before any work
  const io::GaitTable table = io::read_gait_table(options.input);
  plot::Figure figure;
  try {
    figure = plot::gait_figure(table, what, {options.coordinates, options.steps, options.width, options.height});
  } catch (const DataError& e) {
    throw DataError("'" + options.input + "': " + e.what());
  }
  plot::save_figure(figure, options.output);
  return 0;
}

}  // namespace

void register_plot(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<PlotCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "plot", "Plot a gait table as SVG or PNG");
  command->add_option("GAIT", options->input, "Gait table (HDF5, written by gait)")->required();
  command->add_option("-w,--what", options->what, "eigenvalues, phase, torques, grf, outputs or stick")
      ->required()
      ->check(CLI::IsMember({"eigenvalues", "phase", "torques", "grf", "outputs", "stick"}));
  command->add_option("-o,--output", options->output, "Output image, .svg or .png")->required();
  command->add_option("-c,--coordinates", options->coordinates, "phase: coordinates to plot, comma-separated (default all)")
      ->delimiter(',');
  command->add_option("-s,--steps", options->steps, "stick: number of steps drawn (default 3)")
      ->check(CLI::Range(1, 50));
  command->add_option("--width", options->width, "Image width in px (default per figure)")->check(CLI::Range(50, 20000));
  command->add_option("--height", options->height, "Image height in px (default per figure)")->check(CLI::Range(50, 20000));
  command->footer("eigenvalues against the unit circle, phase portraits, torques, ground reaction force, outputs or\n"
                  "stick figures; the format follows the output's extension (docs/plots.md).");
  command->callback([options, &commands] { commands.action = [options] { return run_plot(*options); }; });
}

}  // namespace gait::cli
