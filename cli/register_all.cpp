#include "commands.hpp"

namespace gait::cli {

// Add one line per subcommand (declared here, defined in cli/<name>.cpp).
void register_model(CLI::App& app, Commands& commands);
void register_all(CLI::App& app, Commands& commands) {
  (void)app;
  (void)commands;
  register_model(app, commands);
}

}  // namespace gait::cli
