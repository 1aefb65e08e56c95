// gait merge: gait-library shards (or single gait tables) into one library sorted by speed.
#include <iostream>
#include <memory>
#include <sstream>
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
  std::ostringstream out;
  out.precision(12);
  out << "gait merge: " << merged.gaits.size() << " gaits and " << merged.failures.size() << " failed speeds from "
      << shards.size() << " shards, written to " << options.output << "\n  solved:";
  if (merged.speeds.empty()) out << " none";
  for (double v : merged.speeds) out << " " << v;
  out << "\n  failed:";
  if (merged.failures.empty()) out << " none";
  for (const auto& f : merged.failures) out << " " << f.speed << " (" << f.status << ")";
  std::cout << out.str() << "\n";
  return 0;
}

}  // namespace

void register_merge(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<MergeCommandOptions>();
  CLI::App* command = app.add_subcommand(
      "merge", "Merge gait-library shards into one library sorted by speed");
  command->add_option("SHARDS", options->shards, "Shard files (HDF5)")->required();
  command->add_option("-o,--output", options->output, "Library file to write (atomically)")->required();
  command->footer("Shards are gait libraries (e.g. from gait sweep --shard) or single gait tables with a 'speed'\n"
                  "metric. They must share robot and problem; a speed may repeat only with an identical gait.\n"
                  "Failed speeds recorded by gait sweep are kept unless another shard solved them.\n"
                  "Exit codes: 0 merged; 64 usage; 65 corrupt or conflicting shards; 66 missing shard; 73 output.");
  command->callback([options, &commands] { commands.action = [options] { return run_merge(*options); }; });
}

}  // namespace gait::cli
