#include "gait/hzd/problem.hpp"

#include <filesystem>

#include "gait/errors.hpp"
#include "problem_reader.hpp"

namespace gait::hzd {

using robot::detail::TableReader;

namespace {

std::string relative_to(const std::string& base_file, const std::string& path) {
  const std::filesystem::path p(path);
  if (p.is_absolute()) return p.string();
  return (std::filesystem::path(base_file).parent_path() / p).lexically_normal().string();
}

HybridModelInfo hybrid_info(const HybridPlant& plant) {
  HybridModelInfo info;
  const auto& robot = plant.description();
  for (const auto& d : plant.domains()) {
    HybridModelInfo::Domain domain;
    domain.name = d.name;
    for (int a : d.inputs) domain.inputs.push_back(robot.actuators[static_cast<size_t>(a)].name);
    for (const auto& g : d.guards) domain.guards.push_back(g.name);
    info.domains.push_back(std::move(domain));
  }
  return info;
}

}  // namespace

Problem load_problem(const std::string& path, const ClosedLoopOptions& options) {
  Problem problem;
  std::string problem_file = path;
  std::string gait_section;
  {
    const toml::table root = robot::detail::parse_toml_file(path);
    robot::detail::ParseContext context;
    context.file = path;
    TableReader top(root, "", context);
    if (top.has("problem") && !top.has("controller")) {
      problem_file = relative_to(path, top.string("problem"));
      if (!top.has("gait")) top.fail_here("a gait file needs a [gait] section");
      problem.gait_file = path;
      gait_section = "gait";
    }
  }
  problem.file = problem_file;
  const toml::table root = robot::detail::parse_toml_file(problem_file);
  robot::detail::ParseContext context;
  context.file = problem_file;
  TableReader top(root, "", context);
  TableReader robot_section = top.table("robot");
  check_keys(robot_section, {"file"});
  problem.robot_file = relative_to(problem_file, robot_section.string("file"));
  problem.plant = load_plant(problem.robot_file);
  ControllerDescription controller =
      load_controller_description(problem_file, problem.plant->description(), hybrid_info(*problem.plant));
  problem.closed_loop = std::make_shared<const ClosedLoop>(problem.plant, std::move(controller), options);
  if (gait_section.empty()) {
    problem.gait_file = problem_file;
    if (top.has("gait"))
      gait_section = "gait";
    else if (top.has("initial_gait"))
      gait_section = "initial_gait";
    else
      top.fail_here("the problem file has neither a [gait] nor an [initial_gait] section");
  }
  problem.gait = load_gait(problem.gait_file, gait_section, *problem.closed_loop);
  return problem;
}

}  // namespace gait::hzd
