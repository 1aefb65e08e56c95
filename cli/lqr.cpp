// gait lqr: design the event-based outer loop Gamma^beta by discrete LQR and store it in the gait
// file (docs/stability.md).
#include <nlohmann/json.hpp>

#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/pipeline.hpp"
#include "gait/errors.hpp"
#include "gait/io/hdf5.hpp"

namespace gait::cli {
namespace {

struct LqrOptions {
  std::string input;
  std::string output;
  std::string section;
  std::vector<double> Q, R;
  std::vector<std::string> parameters;
  std::string campaign;
  bool json = false;
};

int run_lqr(const LqrOptions& o) {
  analysis::GaitSource source = analysis::load_gait_source(o.input);
  std::string output = o.output;
  if (output.empty()) {
    if (!source.from_table) {
      std::cerr << "gait lqr: '" << o.input << "' is a TOML gait; name the gait table to write with -o FILE.h5\n";
      return static_cast<int>(ExitCode::usage);
    }
    output = o.input;
  }
  analysis::apply_campaign(source, o.campaign);
  const std::string section = analysis::gait_section(source, o.section);
  analysis::OrbitOptions options;
  const analysis::PeriodicOrbit orbit = analysis::find_gait_orbit(source, section, options);
  if (!orbit.converged) {
    std::cerr << "gait lqr: no periodic orbit on section " << section << ": " << orbit.newton.message << "\n";
    return static_cast<int>(ExitCode::failure);
  }
  analysis::BetaSettings beta = source.settings.beta;
  if (!o.Q.empty()) beta.Q = o.Q;
  if (!o.R.empty()) beta.R = o.R;
  if (!o.parameters.empty()) beta.parameters = o.parameters;
  const analysis::EventLqrSettings settings = analysis::event_lqr_settings(beta, orbit);
  const analysis::EventLqr design = analysis::gait_beta_loop(source, orbit, nullptr, &settings);

  io::GaitTable table = source.table;
  analysis::store_orbit(table, orbit);
  analysis::store_lqr(table, design);
  io::write_gait_table(table, output);

  nlohmann::json j;
  j["file"] = output;
  j["section"] = section;
  j["states"] = design.state_names;
  j["parameters"] = design.parameter_names;
  std::vector<std::vector<double>> gain(static_cast<size_t>(design.K.rows()));
  for (Eigen::Index i = 0; i < design.K.rows(); ++i)
    for (Eigen::Index k = 0; k < design.K.cols(); ++k) gain[static_cast<size_t>(i)].push_back(design.K(i, k));
  j["gain"] = gain;
  j["open_loop_spectral_radius"] = design.open_loop.spectral_radius;
  j["closed_loop_spectral_radius"] = design.closed_loop.spectral_radius;
  nlohmann::json eig = nlohmann::json::array();
  for (const auto& z : design.closed_loop.eigenvalues) eig.push_back({{"re", z.real()}, {"im", z.imag()}, {"modulus", std::abs(z)}});
  j["closed_loop_eigenvalues"] = eig;
  j["riccati_residual"] = design.dare.relative_residual;
  j["gain_twin_difference"] = design.gain_difference;
  j["doubling_iterations"] = design.dare.iterations;
  if (o.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "gait lqr: Gamma^beta on section " << section << ", " << design.state_names.size() << " states, "
            << design.parameter_names.size() << " event parameters, written to " << output << "\n";
  std::cout << "spectral radius: " << std::setprecision(6) << design.open_loop.spectral_radius << " (inner loop only) -> "
            << design.closed_loop.spectral_radius << " (with Gamma^beta)\n";
  std::cout << "Riccati residual " << std::scientific << std::setprecision(2) << design.dare.relative_residual
            << ", gain vs Riccati iteration " << design.gain_difference << std::defaultfloat << "\n";
  std::cout << "gain K (beta = K xi), rows = event parameters:\n";
  for (Eigen::Index i = 0; i < design.K.rows(); ++i) {
    std::cout << "  " << std::left << std::setw(28) << design.parameter_names[static_cast<size_t>(i)] << std::right;
    for (Eigen::Index k = 0; k < design.K.cols(); ++k) std::cout << " " << std::setw(11) << std::setprecision(4) << design.K(i, k);
    std::cout << "\n";
  }
  return 0;
}

}  // namespace

void register_lqr(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<LqrOptions>();
  CLI::App* command = app.add_subcommand("lqr", "Design the event-based outer loop Gamma^beta (discrete LQR) and store it");
  command->add_option("GAIT", options->input, "Gait table (HDF5) or problem/gait file (TOML)")->required();
  command->add_option("-o,--output", options->output, "Gait table to write (default: rewrite GAIT; required for TOML)");
  command->add_option("-s,--section", options->section, "Poincaré section: sc_sd, touchdown, mid_flight (default: sc_sd if the gait has subphases, else touchdown)");
  command->add_option("--Q", options->Q, "State weight: one value (x identity) or the diagonal, comma-separated")
      ->delimiter(',');
  command->add_option("--R", options->R, "Input weight: one value (x identity) or the diagonal, comma-separated")
      ->delimiter(',');
  command->add_option("-p,--parameters", options->parameters, "Event parameters used (default all), comma-separated")
      ->delimiter(',');
  command->add_option("-c,--campaign", options->campaign,
                      "Campaign file whose [stability] and [outer_loop] sections replace the gait's");
  command->add_flag("-j,--json", options->json, "Print the design as JSON");
  command->footer("beta[k] = K xi[k], xi = (z - z*, remembered beta); closed loop A + B K; the gait file is rewritten\n"
                  "atomically with the fixed point, the Poincaré Jacobians and the design.");
  command->callback([options, &commands] { commands.action = [options] { return run_lqr(*options); }; });
}

}  // namespace gait::cli
