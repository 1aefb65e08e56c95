// gait validate: closed-loop validation campaign of a gait with and without its outer loops
// (docs/stability.md).
#include <nlohmann/json.hpp>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "gait/analysis/pipeline.hpp"
#include "gait/analysis/validation.hpp"
#include "gait/errors.hpp"

namespace gait::cli {
namespace {

struct ValidateOptions {
  std::string input;
  std::string campaign;
  int jobs = 0;
  int steps = 0;
  std::vector<std::string> configurations;
  bool json = false;
};

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

int run_validate(const ValidateOptions& o) {
  analysis::GaitSource source = analysis::load_gait_source(o.input);
  analysis::apply_campaign(source, o.campaign);
  analysis::ValidationSettings settings = source.settings.validation;
  if (o.steps > 0) settings.steps = o.steps;
  if (!o.configurations.empty()) {
    settings.configurations.clear();
    for (const auto& c : o.configurations) settings.configurations.push_back(analysis::parse_loop_configuration(c));
  }
  const int jobs = o.jobs > 0 ? o.jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  const std::string section = analysis::gait_section(source);
  const analysis::PeriodicOrbit orbit = analysis::find_run_orbit(source, section);
  if (!orbit.converged) {
    std::cerr << "gait validate: no periodic orbit on section " << section << ": " << orbit.newton.message << "\n";
    return static_cast<int>(ExitCode::failure);
  }
  if (!source.settings.has_validation_cases)
    settings.cases = analysis::default_validation_cases(*source.problem.closed_loop, orbit.coordinate_names, orbit.fixed_point);
  std::optional<analysis::GammaController> gamma = analysis::gait_gamma_loop(source, orbit);
  if (settings.configurations.empty()) settings.configurations = analysis::default_configurations(gamma.has_value());
  bool need_beta = false, need_gamma = false;
  for (const auto& c : settings.configurations) {
    need_beta = need_beta || c.beta;
    need_gamma = need_gamma || c.gamma;
  }
  if (need_gamma && !gamma) {
    std::cerr << "gait validate: the configurations ask for Gamma^gamma, but neither the problem file nor the campaign "
                 "file has [[outer_loop.gamma]]\n";
    return static_cast<int>(ExitCode::config_error);
  }
  std::optional<analysis::EventLqr> beta;
  if (need_beta) beta = analysis::gait_beta_loop(source, orbit);
  const analysis::CampaignReport report =
      analysis::run_campaign(source, orbit, beta ? &*beta : nullptr, gamma ? &*gamma : nullptr, settings, jobs);

  if (o.json) {
    nlohmann::json j;
    j["file"] = o.input;
    j["section"] = section;
    j["jobs"] = report.jobs;
    j["wall_time"] = report.wall_time;
    j["steps"] = report.steps;
    j["tolerance"] = report.tolerance;
    j["runs"] = nlohmann::json::array();
    for (const auto& r : report.runs) {
      nlohmann::json e = {{"case", r.case_name}, {"kind", r.case_kind}, {"configuration", r.configuration},
                          {"wall_time", r.wall_time}};
      if (!r.error.empty()) {
        e["outcome"] = "error";
        e["error"] = r.error;
      } else {
        e["outcome"] = analysis::to_string(r.result.outcome);
        e["reason"] = r.result.reason;
        e["steps_run"] = r.result.steps_run;
        e["steps_to_converge"] = r.result.steps_to_converge >= 0 ? nlohmann::json(r.result.steps_to_converge) : nlohmann::json(nullptr);
        e["initial_deviation"] = r.result.initial_deviation;
        e["worst_deviation"] = r.result.worst_deviation;
        e["final_deviation"] = r.result.final_deviation;
        e["final_change"] = r.result.final_change;
        e["model_changed"] = r.result.model_changed;
        e["average_speed"] = r.result.average_speed;
        e["cost_of_transport"] = number_or_null(r.result.cost_of_transport);
        e["deviations"] = r.result.deviations;
      }
      j["runs"].push_back(e);
    }
    j["summary"] = nlohmann::json::array();
    for (const auto& s : report.summary)
      j["summary"].push_back({{"configuration", s.configuration}, {"runs", s.runs}, {"converged", s.converged},
                              {"not_converged", s.not_converged}, {"fell", s.fell}, {"errors", s.errors}});
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "gait validate: " << report.runs.size() << " closed-loop runs of " << report.steps
              << " steps on section " << section << ", " << report.jobs << " jobs, " << std::setprecision(3)
              << report.wall_time << " s\n";
    int width = 6;
    for (const auto& r : report.runs) width = std::max(width, static_cast<int>(r.case_name.size()) + 2);
    std::cout << std::left << std::setw(width) << "case" << std::setw(12) << "loops" << std::setw(15) << "outcome"
              << std::right << std::setw(7) << "steps" << std::setw(12) << "worst dev" << std::setw(10) << "speed"
              << std::setw(8) << "COT" << "\n";
    for (const auto& r : report.runs) {
      std::cout << std::left << std::setw(width) << r.case_name << std::setw(12) << r.configuration;
      if (!r.error.empty()) {
        std::cout << "error: " << r.error << std::right << "\n";
        continue;
      }
      const auto& x = r.result;
      std::cout << std::setw(15) << analysis::to_string(x.outcome) << std::right << std::setw(7)
                << (x.steps_to_converge >= 0 ? std::to_string(x.steps_to_converge) : std::string("-")) << std::setw(12)
                << std::setprecision(3) << x.worst_deviation << std::setw(10) << std::setprecision(3) << x.average_speed
                << std::setw(8) << std::setprecision(3) << x.cost_of_transport;
      if (x.outcome == analysis::RunResult::Outcome::fell) std::cout << "  " << x.reason;
      std::cout << "\n";
    }
    std::cout << "converged runs per configuration:\n";
    for (const auto& s : report.summary)
      std::cout << "  " << std::left << std::setw(12) << s.configuration << std::right << s.converged << "/" << s.runs
                << " converged, " << s.not_converged << " not converged, " << s.fell << " fell"
                << (s.errors ? ", " + std::to_string(s.errors) + " errors" : std::string()) << "\n";
  }
  for (const auto& r : report.runs)
    if (!r.error.empty()) return static_cast<int>(ExitCode::config_error);
  return 0;
}

}  // namespace

void register_validate(CLI::App& app, Commands& commands) {
  auto options = std::make_shared<ValidateOptions>();
  CLI::App* command = app.add_subcommand("validate", "Closed-loop validation campaign of a gait with and without outer loops");
  command->add_option("GAIT", options->input, "Gait table (HDF5) or problem/gait file (TOML)")->required();
  command->add_option("-c,--campaign", options->campaign, "Campaign file: [validation] (cases, steps, configurations) and optionally [stability], [outer_loop]");
  command->add_option("-J,--jobs", options->jobs, "Worker threads (default: the machine's cores)")->check(CLI::Range(1, 256));
  command->add_option("-n,--steps", options->steps, "Steps per run (default: the campaign's)")->check(CLI::Range(1, 100000));
  command->add_option("--configurations", options->configurations, "none, beta, gamma, beta+gamma (comma-separated)")
      ->delimiter(',');
  command->add_flag("-j,--json", options->json, "Print the report as JSON (keys in docs/stability.md)");
  command->footer("Every case runs with and without each outer loop; each run reports converged, not_converged or fell,\n"
                  "steps to converge, worst deviation, average speed and specific cost of transport. Exit 78 if a case\n"
                  "is malformed (unknown coordinate, body, ...); falls are results, not errors.");
  command->callback([options, &commands] { commands.action = [options] { return run_validate(*options); }; });
}

}  // namespace gait::cli
