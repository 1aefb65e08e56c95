// gait merge: gait-library shards (or single gait tables) into one library sorted by speed.
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "gait/io/gait_library.hpp"

namespace gait::cli {
namespace {

struct MergeCommandOptions {
  std::vector<std::string> shards;
  std::string output;
};

int run_merge(const MergeCommandOptions& options) {
  std::vector<io::GaitLibrary> shards;
  std::vector<std::string> names;
  for (const auto& path : options.shards) {
    shards.push_back(io::read_gait_shard(path));
    names.push_back("'" + path + "'");
  }
  const io::GaitLibrary merged = io::merge_gait_libraries(shards, names);
  io::write_gait_library(merged, options.output);
  std::cout << "gait merge: " << merged.gaits.size() << " gaits from " << shards.size() << " shards, speeds "
            << merged.speeds.front() << " to " << merged.speeds.back() << " m/s, written to " << options.output << "\n";
  return 0;
}

}  // namespace

void register_merge(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<MergeCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "merge", "Merge gait-library shards into one library sorted by speed");
  command->add_option("SHARDS", options->shards, "Shard files (HDF5)")->required();
  command->add_option("-o,--output", options->output, "Library file to write (atomically)")->required();
  command->footer("Shards are gait libraries or single gait tables with a 'speed' metric. They must share robot and\n"
                  "problem; a speed may repeat only with an identical gait.");
  command->callback([options, &commands] { commands.action = [options] { return run_merge(*options); }; });
}

}  // namespace gait::cli
