// gait export: a gait table as CSV (trajectories), JSON (everything) or a C99 header for
// embedded controllers. Formats: docs/gait-table.md, "Exports".
#include <memory>
#include <string>

#include "commands.hpp"
#include "gait/errors.hpp"
#include "gait/io/export.hpp"
#include "gait/io/hdf5.hpp"

namespace gait::cli {
namespace {

struct ExportCommandOptions {
  std::string input;
  std::string format;
  std::string output;
  bool with_sources = false;
};

int run_export(const ExportCommandOptions& options) {
  const io::ExportFormat format = io::parse_export_format(options.format);
  const io::GaitTable table = io::read_gait_table(options.input);
  try {
    io::export_gait(table, format, options.output, options.input, io::ExportOptions{options.with_sources});
  } catch (const DataError& e) {
    // What the table lacks for this format is a property of the input file: name it.
    throw DataError("'" + options.input + "': " + e.what());
  }
  return 0;
}

}  // namespace

void register_export(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<ExportCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "export", "Export a gait table as CSV, JSON or a C header");
  command->add_option("GAIT", options->input, "Gait table (HDF5, written by gait)")->required();
  command->add_option("-f,--format", options->format, "Output format: csv, json or c-header")
      ->required()
      ->check(CLI::IsMember({"csv", "json", "c-header"}));
  command->add_option("-o,--output", options->output, "Output file (written atomically)")->required();
  command->add_flag("--with-sources", options->with_sources, "json: also embed the robot and problem file texts");
  command->footer("csv: the sampled trajectories, one table with a segment column; json: the whole table;\n"
                  "c-header: C99 constants and a Bezier evaluator for embedded controllers (docs/gait-table.md).");
  command->callback([options, &commands] { commands.action = [options] { return run_export(*options); }; });
}

}  // namespace gait::cli
