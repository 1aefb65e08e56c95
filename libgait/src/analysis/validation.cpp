#include "gait/analysis/validation.hpp"

#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <thread>

#include "gait/errors.hpp"

namespace gait::analysis {

CampaignReport run_campaign(const GaitSource& source, const PeriodicOrbit& orbit, const EventLqr* beta,
                            const GammaController* gamma, const ValidationSettings& settings, int jobs) {
  if (jobs < 1) throw ConfigError("validation: --jobs must be ≥ 1");
  for (const auto& c : settings.configurations) {
    if (c.beta && !beta) throw ConfigError("validation: configuration '" + c.name + "' needs Γ^β, which is not designed");
    if (c.gamma && !gamma)
      throw ConfigError("validation: configuration '" + c.name + "' needs Γ^γ, which the problem file does not define");
  }
  const auto start = std::chrono::steady_clock::now();
  // Model changes first (file I/O and model building stay out of the workers).
  struct Prepared {
    const ValidationCase* c = nullptr;
    ModelChange model;
    std::string error;
  };
  std::vector<Prepared> prepared;
  for (const auto& c : settings.cases) {
    Prepared p;
    p.c = &c;
    p.model = c.model;
    try {
      if (c.kind == "body_mass" || c.kind == "spring_stiffness") p.model.true_plant = scaled_plant(source.robot_text, c);
    } catch (const std::exception& e) {
      p.error = e.what();
    }
    prepared.push_back(std::move(p));
  }
  CampaignReport report;
  report.jobs = jobs;
  report.steps = settings.steps;
  report.tolerance = settings.tolerance;
  for (const auto& p : prepared)
    for (const auto& cfg : settings.configurations) {
      CampaignRun r;
      r.case_name = p.c->name;
      r.case_kind = p.c->kind;
      r.configuration = cfg.name;
      r.error = p.error;
      report.runs.push_back(std::move(r));
    }
  RunSettings rs;
  rs.steps = settings.steps;
  rs.converged_tolerance = settings.tolerance;
  std::atomic<size_t> next{0};
  const size_t per_case = settings.configurations.size();
  auto worker = [&]() {
    for (size_t i = next.fetch_add(1); i < report.runs.size(); i = next.fetch_add(1)) {
      CampaignRun& run = report.runs[i];
      if (!run.error.empty()) continue;
      const Prepared& p = prepared[i / per_case];
      const LoopConfiguration& cfg = settings.configurations[i % per_case];
      const auto t0 = std::chrono::steady_clock::now();
      try {
        ClosedLoopRunner runner(orbit, cfg.beta ? beta : nullptr, cfg.gamma ? gamma : nullptr, p.model, source.robot, rs);
        run.result = runner.run(p.c->perturbation);
      } catch (const std::exception& e) {
        run.error = e.what();
      }
      run.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
  };
  std::vector<std::thread> threads;
  for (int k = 1; k < jobs; ++k) threads.emplace_back(worker);
  worker();
  for (auto& t : threads) t.join();
  for (const auto& cfg : settings.configurations) {
    ConfigurationSummary s;
    s.configuration = cfg.name;
    for (const auto& r : report.runs) {
      if (r.configuration != cfg.name) continue;
      ++s.runs;
      if (!r.error.empty())
        ++s.errors;
      else if (r.result.outcome == RunResult::Outcome::converged)
        ++s.converged;
      else if (r.result.outcome == RunResult::Outcome::not_converged)
        ++s.not_converged;
      else
        ++s.fell;
    }
    report.summary.push_back(s);
  }
  report.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace gait::analysis
