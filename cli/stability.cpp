// gait stability: periodic orbit, Poincaré-map eigenvalues without and with the outer loops
// (docs/stability.md).
#include <nlohmann/json.hpp>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "commands.hpp"
#include "gait/analysis/closed_loop_run.hpp"
#include "gait/analysis/gait_source.hpp"
#include "gait/analysis/pipeline.hpp"
#include "gait/errors.hpp"
#include "gait/plot/figure.hpp"
#include "gait/plot/gait_figures.hpp"

namespace gait::cli {
namespace {

struct StabilityOptions {
  std::string input;
  std::string section;
  bool json = false;
  std::string figure;
  std::string campaign;
  bool no_fd = false;
};

nlohmann::json complex_list(const std::vector<std::complex<double>>& values) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& z : values) out.push_back({{"re", z.real()}, {"im", z.imag()}, {"modulus", std::abs(z)}});
  return out;
}

nlohmann::json eigen_json(const stability::EigenvalueReport& r) {
  return {{"spectral_radius", r.spectral_radius},
          {"dominant_eigenvalue", {{"re", r.dominant_eigenvalue.real()}, {"im", r.dominant_eigenvalue.imag()}}},
          {"classification", stability::to_string(r.classification)},
          {"eigenvalues", complex_list(r.eigenvalues)}};
}

std::string describe(const std::complex<double>& z) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(6) << z.real() << (z.imag() < 0 ? " - " : " + ") << std::abs(z.imag()) << "i";
  return s.str();
}

void print_eigen(std::ostream& out, const std::string& title, const stability::EigenvalueReport& r) {
  out << title << ": spectral radius " << std::setprecision(6) << r.spectral_radius << ", dominant "
      << describe(r.dominant_eigenvalue) << ", " << stability::to_string(r.classification) << "\n";
  for (size_t k = 0; k < r.eigenvalues.size(); ++k)
    if (std::abs(r.eigenvalues[k]) > 1e-8)
      out << "    " << std::setw(2) << k + 1 << "  " << describe(r.eigenvalues[k]) << "   |λ| = " << std::setprecision(6)
          << std::abs(r.eigenvalues[k]) << "\n";
  int zeros = 0;
  for (const auto& z : r.eigenvalues)
    if (std::abs(z) <= 1e-8) ++zeros;
  if (zeros) out << "    (" << zeros << " eigenvalue" << (zeros > 1 ? "s" : "") << " below 1e-8 in modulus)\n";
}

plot::Series eigen_series(const std::string& label, const stability::EigenvalueReport& r, std::size_t colour,
                          plot::Marker marker) {
  plot::Series s;
  s.label = label;
  for (const auto& z : r.eigenvalues) {
    s.x.push_back(z.real());
    s.y.push_back(z.imag());
  }
  s.color = plot::palette(colour);
  s.line_width = 0.0;
  s.marker = marker;
  s.marker_size = 4.0;
  return s;
}

int run_stability(const StabilityOptions& o) {
  if (!o.figure.empty()) plot::image_format_for(o.figure);  // refuse a bad extension before any work
  analysis::GaitSource source = analysis::load_gait_source(o.input);
  analysis::apply_campaign(source, o.campaign);
  const std::string section = analysis::gait_section(source, o.section);
  analysis::OrbitOptions options;
  options.finite_differences = !o.no_fd;
  const analysis::PeriodicOrbit orbit = analysis::find_gait_orbit(source, section, options);

  nlohmann::json j;
  j["file"] = o.input;
  j["section"] = section;
  j["converged"] = orbit.converged;
  j["coordinates"] = orbit.coordinate_names;
  j["newton"] = {{"status", stability::to_string(orbit.newton.status)},
                 {"iterations", orbit.newton.iterations},
                 {"residual_history", orbit.newton.residual_history},
                 {"settle_steps", orbit.settle_steps},
                 {"message", orbit.newton.message}};
  std::ostringstream text;
  text << "gait stability: " << o.input << ", section " << section << ", " << orbit.coordinate_names.size()
       << " local coordinates\n";
  if (!orbit.converged) {
    text << "no periodic orbit: " << orbit.newton.message << " (after " << orbit.settle_steps
         << " settling steps)\n";
    if (o.json)
      std::cout << j.dump(2) << "\n";
    else
      std::cout << text.str();
    return static_cast<int>(ExitCode::failure);
  }
  j["fixed_point"] = {{"state", std::vector<double>(orbit.fixed_point.data(), orbit.fixed_point.data() + orbit.fixed_point.size())},
                      {"residual", orbit.fixed_point_residual},
                      {"memory_coordinates", orbit.memory_coordinates}};
  j["period"] = orbit.period;
  j["step_length"] = orbit.step_length;
  j["speed"] = orbit.speed;
  j["jacobian_check"] = {{"relative_difference", orbit.A.relative_difference},
                         {"entrywise_relative_difference", orbit.A.entrywise_relative_difference},
                         {"B_relative_difference", orbit.B.relative_difference},
                         {"C_relative_difference", orbit.C.relative_difference},
                         {"finite_differences", !o.no_fd}};
  j["inner_loop"] = eigen_json(orbit.eigen);
  text << "fixed point: Newton " << orbit.newton.iterations << " steps after " << orbit.settle_steps
       << " settling steps, max |P(z*) - z*| = " << std::scientific << std::setprecision(2) << orbit.fixed_point_residual
       << std::defaultfloat << "\n";
  text << "orbit: period " << std::setprecision(5) << orbit.period << " s, step length " << orbit.step_length
       << " m, speed " << orbit.speed << " m/s\n";
  for (size_t k = 0; k < orbit.coordinate_names.size(); ++k)
    text << "    " << std::left << std::setw(16) << orbit.coordinate_names[k] << std::right << std::setprecision(8)
         << orbit.fixed_point[static_cast<Eigen::Index>(k)] << "\n";
  if (!o.no_fd)
    text << "Jacobian check (sensitivities vs central differences): max|dA|/max|A| = " << std::scientific
         << std::setprecision(2) << orbit.A.relative_difference << ", B " << orbit.B.relative_difference << ", C "
         << orbit.C.relative_difference << std::defaultfloat << "\n";
  print_eigen(text, "inner loop only (full-order map)", orbit.eigen);
  if (orbit.restricted) {
    j["restricted"] = eigen_json(orbit.restricted->eigen);
    j["restricted"]["coordinates"] = orbit.restricted->coordinate_names;
    j["restricted"]["relative_difference"] = orbit.restricted->jacobian.relative_difference;
    j["restricted"]["off_manifold"] = orbit.restricted->off_manifold;
    print_eigen(text, "restricted map on the hybrid zero dynamics (" +
                          std::to_string(orbit.restricted->coordinate_names.size()) + " coordinates)",
                orbit.restricted->eigen);
  } else {
    j["restricted"] = nullptr;
  }

  bool stored = false;
  const analysis::EventLqr beta = analysis::gait_beta_loop(source, orbit, &stored);
  j["beta"] = eigen_json(beta.closed_loop);
  j["beta"]["gain_source"] = stored ? "gait_file" : "designed";
  j["beta"]["riccati_residual"] = beta.dare.relative_residual;
  j["beta"]["gain_twin_difference"] = stored ? nlohmann::json(nullptr) : nlohmann::json(beta.gain_difference);
  j["beta"]["states"] = beta.state_names;
  j["beta"]["parameters"] = beta.parameter_names;
  print_eigen(text, std::string("with Gamma^beta (") + (stored ? "gain from the gait file" : "LQR designed now") + ")",
              beta.closed_loop);
  text << "    Riccati residual " << std::scientific << std::setprecision(2) << beta.dare.relative_residual;
  if (!stored) text << ", gain vs Riccati iteration " << beta.gain_difference;
  text << std::defaultfloat << "\n";

  // Acceptance check in closed loop: a perturbation along the dominant mode decays at ρ.
  {
    nlohmann::json decay;
    text << "decay of a perturbation along the dominant mode (up to 20 steps, rate over steps 8-20, observed vs predicted):\n";
    for (const bool with_beta : {false, true}) {
      const char* name = with_beta ? "beta" : "inner_loop";
      try {
        const analysis::DecayCheck d = analysis::measure_decay(orbit, with_beta ? &beta : nullptr);
        decay[name] = {{"predicted", d.predicted}, {"observed", d.observed}, {"relative_error", d.relative_error()},
                       {"deviations", d.deviations}};
        text << "    " << std::left << std::setw(12) << name << std::right << " observed " << std::setprecision(5)
             << d.observed << ", predicted " << d.predicted << " (" << std::setprecision(2) << 100 * d.relative_error()
             << " %)\n";
      } catch (const Error& e) {
        decay[name] = {{"error", e.what()}};
        text << "    " << name << ": " << e.what() << "\n";
      }
    }
    j["decay"] = decay;
  }

  const auto gamma = analysis::gait_gamma_loop(source, orbit);
  std::optional<stability::EigenvalueReport> both;
  if (gamma) {
    analysis::GammaController linear = *gamma;
    linear.linearised = true;
    const Eigen::MatrixXd J = analysis::outer_loop_jacobian(orbit, &beta, &linear);
    both = stability::eigenvalue_report(J);
    j["beta_gamma"] = eigen_json(*both);
    j["beta_gamma"]["section"] = section;
    j["beta_gamma"]["one_sided_terms"] = "active side";
    print_eigen(text, "with Gamma^beta and Gamma^gamma (central differences of the outer-loop map, one-sided terms on their active side)",
                *both);
  } else {
    j["beta_gamma"] = nullptr;
    text << "with Gamma^beta and Gamma^gamma: the problem file defines no [[outer_loop.gamma]]\n";
  }

  if (!o.figure.empty()) {
    // The gait-table eigenvalue figure (gait plot eigenvalues) of this analysis, plus Γ^β + Γ^γ.
    io::GaitTable table = source.table;
    analysis::store_orbit(table, orbit);
    analysis::store_lqr(table, beta);
    plot::Figure f = plot::eigenvalue_figure(table);
    f.title = "Poincaré-map eigenvalues (" + section + "): " + table.identity.robot_name;
    if (both) {
      std::ostringstream label;
      label << "with Γ^β and Γ^γ (ρ = " << std::setprecision(4) << both->spectral_radius << ")";
      f.panels.front().series.push_back(eigen_series(label.str(), *both, 3, plot::Marker::circle));
    }
    plot::save_figure(f, o.figure);
    j["figure"] = o.figure;
  }
  if (o.json)
    std::cout << j.dump(2) << "\n";
  else
    std::cout << text.str();
  return 0;
}

}  // namespace

void register_stability(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<StabilityOptions>();
  CLI::App* command = app.add_subcommand("stability", "Periodic orbit and Poincaré-map eigenvalues of a gait");
  command->add_option("GAIT", options->input, "Gait table (HDF5) or problem/gait file (TOML)")->required();
  command->add_option("-s,--section", options->section, "Poincaré section: sc_sd, touchdown, mid_flight (default: sc_sd if the gait has subphases, else touchdown)");
  command->add_flag("-j,--json", options->json, "Print the report as JSON (keys in docs/stability.md)");
  command->add_option("-o,--output", options->figure, "Eigenvalue figure against the unit circle, .svg or .png");
  command->add_option("-c,--campaign", options->campaign,
                      "Campaign file whose [stability] and [outer_loop] sections replace the gait's (e.g. Gamma^gamma gains)");
  command->add_flag("--no-fd", options->no_fd, "Skip the finite-difference check of the Jacobians (faster)");
  command->footer("Fixed point by Newton on the sensitivity Jacobian, eigenvalues without outer loop, with Gamma^beta\n"
                  "and with Gamma^beta and Gamma^gamma. Exit 1 if no periodic orbit is found.");
  command->callback([options, &commands] { commands.action = [options] { return run_stability(*options); }; });
}

}  // namespace gait::cli
