// gait: command-line gait design for legged robots. Subcommands are registered by the
// functions declared in commands.hpp, one file each.
#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>

#include "commands.hpp"
#include "gait/errors.hpp"
#include "gait/solvers/versions.hpp"
#include "gait/version.hpp"

int main(int argc, char** argv) {
  CLI::App app{"gait: design dynamic gaits for legged robots with hybrid zero dynamics"};
  app.name("gait");
  app.set_version_flag("-V,--version", std::string("gait ") + gait::kVersion + " (Ipopt " +
                                            gait::solvers::ipopt_version() + ", NLopt " +
                                            gait::solvers::nlopt_version() + ")");
  app.require_subcommand(0, 1);
  app.footer("Exit codes: 0 ok, 1 result failed a check, 64 usage, 65 bad data, 66 missing input,\n"
             "70 internal error, 73 cannot create output, 74 I/O error, 78 bad configuration.");

  gait::cli::Commands commands;
  gait::cli::register_all(app, commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);  // prints to stdout, 0
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the reason to stderr
    return static_cast<int>(gait::ExitCode::usage);
  }
  if (app.get_subcommands().empty()) {
    std::cout << app.help();
    return static_cast<int>(gait::ExitCode::ok);
  }
  try {
    return commands.run();
  } catch (const gait::Error& e) {
    std::cerr << "gait: error: " << e.what() << "\n";
    return static_cast<int>(e.code());
  } catch (const std::exception& e) {
    std::cerr << "gait: internal error: " << e.what() << "\n";
    return static_cast<int>(gait::ExitCode::software);
  }
}
