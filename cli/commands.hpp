#pragma once
// Each subcommand lives in its own cli/<name>.cpp and registers itself through one
// register_<name>() function. The chosen subcommand stores its action in Commands::action.
#include <CLI/CLI.hpp>

#include <functional>

namespace gait::cli {

struct Commands {
  std::function<int()> action;  ///< set by the parsed subcommand's callback
  int run() const { return action ? action() : 0; }
};

void register_all(CLI::App& app, Commands& commands);

}  // namespace gait::cli
