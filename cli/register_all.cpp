#include "commands.hpp"

namespace gait::cli {

// Add one line per subcommand (declared here, defined in cli/<name>.cpp).
void register_model(CLI::App& app, Commands& commands);
void register_export(CLI::App& app, Commands& commands);
void register_plot(CLI::App& app, Commands& commands);
void register_merge(CLI::App& app, Commands& commands);
void register_simulate(CLI::App& app, Commands& commands);
void register_optimize(CLI::App& app, Commands& commands);
void register_stability(CLI::App& app, Commands& commands);
void register_lqr(CLI::App& app, Commands& commands);
void register_validate(CLI::App& app, Commands& commands);
void register_sweep(CLI::App& app, Commands& commands);
void register_all(CLI::App& app, Commands& commands) {
  register_model(app, commands);
  register_export(app, commands);
  register_plot(app, commands);
  register_merge(app, commands);
  register_simulate(app, commands);
  register_optimize(app, commands);
  register_stability(app, commands);
  register_lqr(app, commands);
  register_validate(app, commands);
  register_sweep(app, commands);
}

}  // namespace gait::cli
