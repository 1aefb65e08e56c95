#include "gait/hzd/problem.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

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

namespace {

/// A private temporary directory, removed with everything in it when this goes out of scope.
class TemporaryDirectory {
 public:
  TemporaryDirectory() {
    std::string pattern = (std::filesystem::temp_directory_path() / "gait-embedded-XXXXXX").string();
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    if (mkdtemp(buffer.data()) == nullptr)
      throw OutputError(ExitCode::cant_create, "cannot create a temporary directory for an embedded problem");
    path_ = buffer.data();
  }
  ~TemporaryDirectory() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TemporaryDirectory(const TemporaryDirectory&) = delete;
  TemporaryDirectory& operator=(const TemporaryDirectory&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

void write_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw OutputError(ExitCode::io_error, path.string() + ": cannot write the embedded file");
}

}  // namespace

Problem load_problem_from_text(const std::string& problem_text, const std::string& robot_text,
                               const std::string& label, const ClosedLoopOptions& options) {
  if (problem_text.empty()) throw DataError(label + ": no embedded problem file");
  if (robot_text.empty()) throw DataError(label + ": no embedded robot file");
  // The loaders read files by path (and resolve the robot relative to the problem): give them a
  // private copy with the problem's robot key pointing at the embedded robot.
  const TemporaryDirectory directory;
  const std::filesystem::path robot_file = directory.path() / "robot.toml";
  const std::filesystem::path problem_file = directory.path() / "problem.toml";
  write_file(robot_file, robot_text);
  toml::table root;
  try {
    root = toml::parse(problem_text, label);
  } catch (const toml::parse_error& e) {
    throw DataError(robot::detail::format_error(label, e.source().begin.line, "",
                                                "TOML syntax error in the embedded problem: " + std::string(e.description())));
  }
  toml::table* robot_section = root["robot"].as_table();
  if (robot_section == nullptr) throw DataError(label + ": the embedded problem has no [robot] section");
  robot_section->insert_or_assign("file", robot_file.string());
  std::ostringstream text;
  text << root << "\n";
  write_file(problem_file, text.str());
  try {
    Problem problem = load_problem(problem_file.string(), options);
    problem.file = label;
    problem.gait_file = label;
    problem.robot_file = label + " (embedded robot file)";
    return problem;
  } catch (const Error& e) {
    std::string what = e.what();
    for (const auto& [path, name] : {std::pair{problem_file.string(), std::string("embedded problem")},
                                     std::pair{robot_file.string(), std::string("embedded robot file")}})
      for (size_t at = what.find(path); at != std::string::npos; at = what.find(path, at + name.size()))
        what.replace(at, path.size(), name);
    throw Error(e.code(), label + ": " + what);
  }
}

}  // namespace gait::hzd
