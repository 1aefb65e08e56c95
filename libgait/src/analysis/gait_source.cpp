#include "gait/analysis/gait_source.hpp"

#include <toml++/toml.h>

#include <random>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/io/hdf5.hpp"
#include "gait/hzd/gait_table_domain.hpp"
#include "gait/io/robot_layout.hpp"

namespace gait::analysis {

namespace {

namespace fs = std::filesystem;

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw NoInputError("cannot read '" + path + "'");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw OutputError(ExitCode::cant_create, "cannot write the temporary file '" + path.string() + "'");
}

bool is_hdf5(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[8] = {};
  in.read(magic, 8);
  return in.gcount() == 8 && std::string(magic, 8) == std::string("\x89HDF\r\n\x1a\n", 8);
}

/// A directory removed when it goes out of scope: the embedded files of a gait table are written
/// there only for the loaders, which read paths.
class TemporaryDirectory {
 public:
  TemporaryDirectory() {
    std::random_device entropy;
    const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
    path_ = fs::temp_directory_path() /
            ("gait-analysis-" + std::to_string(stamp) + "-" + std::to_string(entropy()) + std::to_string(entropy()));
    fs::create_directories(path_);
  }
  ~TemporaryDirectory() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TemporaryDirectory(const TemporaryDirectory&) = delete;
  TemporaryDirectory& operator=(const TemporaryDirectory&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

toml::table parse_text(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << origin << ":" << e.source().begin.line << ": " << e.description();
    throw DataError(s.str());
  }
}

std::string serialise(const toml::table& t) {
  std::ostringstream s;
  s << t;
  return s.str();
}

std::string coordinate_unit(const io::GaitTable& table, const std::string& name) {
  const auto& names = table.layout.coordinate_names;
  for (size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return k < table.layout.coordinate_units.size() ? table.layout.coordinate_units[k] : "";
  return "";
}

std::string state_unit(const io::GaitTable& table, const std::string& state_name) {
  if (state_name.rfind("dq.", 0) == 0) {
    const std::string u = coordinate_unit(table, state_name.substr(3));
    return u.empty() ? "" : u + "/s";
  }
  if (state_name.rfind("q.", 0) == 0) return coordinate_unit(table, state_name.substr(2));
  if (state_name == "dtheta") return "rad/s";
  return "";
}

io::PoincareAnalysis analysis_of(const std::vector<std::string>& names, const CheckedJacobian& jacobian,
                                 const stability::EigenvalueReport& eigen) {
  io::PoincareAnalysis a;
  a.state_names = names;
  a.jacobian = jacobian.sensitivity;
  a.jacobian_fd = jacobian.finite_difference;
  a.eigenvalues.resize(static_cast<Eigen::Index>(eigen.eigenvalues.size()));
  for (size_t k = 0; k < eigen.eigenvalues.size(); ++k) a.eigenvalues[static_cast<Eigen::Index>(k)] = eigen.eigenvalues[k];
  a.spectral_radius = eigen.spectral_radius;
  return a;
}

}  // namespace

GaitSource load_gait_source(const std::string& path) {
  if (!fs::exists(path)) throw NoInputError("gait file '" + path + "' does not exist");
  GaitSource src;
  src.path = path;
  src.from_table = is_hdf5(path);
  if (src.from_table) {
    src.table = io::read_gait_table(path);
    src.robot_text = src.table.identity.robot_file_text;
    src.problem_text = src.table.identity.problem_file_text;
    if (src.robot_text.empty() || src.problem_text.empty())
      throw DataError(path + ": the gait table does not embed its robot and problem files (identity/robot, identity/problem)");
    TemporaryDirectory dir;
    const fs::path robot_file = dir.path() / "robot.toml";
    const fs::path problem_file = dir.path() / "problem.toml";
    write_text(robot_file, src.robot_text);
    toml::table problem = parse_text(src.problem_text, path + " (embedded problem file)");
    if (!problem["robot"].is_table()) throw DataError(path + ": the embedded problem file has no [robot] section");
    problem["robot"].as_table()->insert_or_assign("file", robot_file.string());
    write_text(problem_file, serialise(problem));
    src.problem = hzd::load_problem(problem_file.string());
    src.robot = std::make_shared<const robot::Robot>(robot::load_robot(robot_file.string()));
    const auto& layout = src.problem.closed_loop->parameter_layout();
    src.parameters.resize(layout.size());
    for (int i = 0; i < layout.size(); ++i) {
      const Eigen::Index k = src.table.parameters.find("p." + layout.entry_name(i));
      if (k < 0)
        throw DataError(path + ": parameters: no entry 'p." + layout.entry_name(i) +
                        "' (a gait table for the pipeline stores the whole parameter vector)");
      src.parameters[i] = src.table.parameters.values[k];
    }
    // The optimiser's phase starts "start.<domain>.q|dq.<coordinate>", else the problem's gait.
    const hzd::ClosedLoop& loop = *src.problem.closed_loop;
    const int n = loop.plant().num_coordinates();
    for (int d = 0; d < loop.num_domains() && src.start_domain < 0; ++d)
      if (const auto z = io::start_state(src.table, loop.plant().description(), loop.domain_name(d))) {
        src.start_domain = d;
        src.start_state = loop.make_state(d, z->head(n), z->tail(n), src.parameters);
      }
  } else {
    src.problem = hzd::load_problem(path);
    src.problem_text = read_text(src.problem.file);
    src.robot_text = read_text(src.problem.robot_file);
    src.parameters = src.problem.gait.parameters;
    src.robot = std::make_shared<const robot::Robot>(robot::load_robot(src.problem.robot_file));
  }
  if (src.start_domain < 0) {
    hzd::Gait gait = src.problem.gait;
    gait.parameters = src.parameters;
    auto [domain, x0] = hzd::initial_state(*src.problem.closed_loop, gait);
    src.start_domain = domain;
    src.start_state = x0;
  }
  src.settings = parse_analysis_settings(src.problem_text, src.from_table ? path + " (embedded problem file)" : src.problem.file);
  if (!src.from_table) src.table = make_gait_table(src);
  return src;
}

io::GaitTable make_gait_table(const GaitSource& source) {
  return make_gait_table(source.problem, source.parameters, source.problem_text, source.robot_text, source.path);
}

io::GaitTable make_gait_table(const hzd::Problem& problem, const Eigen::VectorXd& p, const std::string& problem_text,
                              const std::string& robot_text, const std::string& context) {
  const hzd::ClosedLoop& loop = *problem.closed_loop;
  // Domains in the order the problem file describes them.
  std::vector<const hzd::DomainControllerDescription*> domains;
  for (const auto& dc : loop.description().domains) domains.push_back(&dc);
  io::GaitTable t = hzd::gait_table_of(loop, p, domains, {robot_text, problem.file, problem_text});
  io::validate(t, context);
  return t;
}

void store_orbit(io::GaitTable& table, const PeriodicOrbit& orbit) {
  if (!orbit.converged) throw Error(ExitCode::failure, "store_orbit: the periodic orbit did not converge");
  io::FixedPoint fp;
  fp.section = orbit.section;
  fp.state_names = orbit.coordinate_names;
  for (const auto& name : orbit.coordinate_names) fp.state_units.push_back(state_unit(table, name));
  fp.state = orbit.fixed_point;
  table.fixed_point = fp;
  table.full_order_map = analysis_of(orbit.coordinate_names, orbit.A, orbit.eigen);
  if (orbit.restricted)
    table.restricted_map = analysis_of(orbit.restricted->coordinate_names, orbit.restricted->jacobian, orbit.restricted->eigen);
  else
    table.restricted_map.reset();
}

void store_lqr(io::GaitTable& table, const EventLqr& design) {
  io::LqrDesign l;
  l.state_names = design.state_names;
  l.parameter_names = design.parameter_names;
  l.A = design.A;
  l.B = design.B;
  l.gain = design.K;
  l.Q = design.Q;
  l.R = design.R;
  l.closed_loop_eigenvalues.resize(static_cast<Eigen::Index>(design.closed_loop.eigenvalues.size()));
  for (size_t k = 0; k < design.closed_loop.eigenvalues.size(); ++k)
    l.closed_loop_eigenvalues[static_cast<Eigen::Index>(k)] = design.closed_loop.eigenvalues[k];
  l.spectral_radius = design.closed_loop.spectral_radius;
  l.riccati_residual = design.dare.relative_residual;
  table.lqr = l;
}

PeriodicOrbit find_gait_orbit(const GaitSource& source, const std::string& section, OrbitOptions options) {
  const std::string canonical = canonical_section_name(section);
  const auto& loop = source.problem.closed_loop;
  Eigen::VectorXd ref = reach_section(loop, source.parameters, canonical, source.start_domain, source.start_state);
  const auto& fp = source.table.fixed_point;
  if (fp && fp->section == canonical) {
    PoincareMapOptions mo = options.map;
    for (const auto& name : fp->state_names)
      if (name.rfind("memory.", 0) == 0) mo.memory_coordinates.push_back(name);
    PoincareMap map(loop, source.parameters, canonical, ref, mo);
    if (map.coordinate_names() == fp->state_names) {
      ref = map.embed(fp->state);
      options.map = mo;
      options.settle_steps = 0;
      return find_periodic_orbit(loop, source.parameters, canonical, ref, options);
    }
  }
  // Newton from the gait's own start first: settling first would carry the start of an unstable
  // designed orbit (inner-loop spectral radius above 1) away to whatever orbit attracts it.
  if (options.settle_steps == 0) {
    PeriodicOrbit direct = find_periodic_orbit(loop, source.parameters, canonical, ref, options);
    if (direct.converged || source.settings.stability.settle_steps == 0) return direct;
    options.settle_steps = source.settings.stability.settle_steps;
    options.settle_tolerance = source.settings.stability.settle_tolerance;
  }
  return find_periodic_orbit(loop, source.parameters, canonical, ref, options);
}

std::shared_ptr<const hzd::HybridPlant> scaled_plant(const std::string& robot_text, const ValidationCase& change) {
  toml::table robot = parse_text(robot_text, "robot file");
  // Scales parent[key], or parent[key].value for a provenance table {value = ..., source = ...}.
  auto scale_value = [&](toml::table& parent, const std::string& key, const std::string& what) {
    toml::table* owner = &parent;
    std::string k = key;
    if (auto* t = parent.get(key)->as_table()) {
      owner = t;
      k = "value";
      if (!t->get("value")) throw ConfigError(what + " has no value");
    }
    toml::node& target = *owner->get(k);
    if (const auto* f = target.as_floating_point()) {
      owner->insert_or_assign(k, f->get() * change.scale);
    } else if (const auto* i = target.as_integer()) {
      owner->insert_or_assign(k, static_cast<double>(i->get()) * change.scale);
    } else if (const auto* s = target.as_string()) {
      std::ostringstream e;
      e.precision(17);
      e << "(" << s->get() << ")*" << change.scale;
      owner->insert_or_assign(k, e.str());
    } else {
      throw ConfigError(what + " is not a number or expression");
    }
  };
  auto scale_in = [&](const std::string& array_key, const std::string& value_key, const std::vector<std::string>& names,
                      bool all) {
    auto* array = robot[array_key].as_array();
    if (!array) throw ConfigError("the robot file has no [[" + array_key + "]]");
    int changed = 0;
    for (auto& element : *array) {
      auto* t = element.as_table();
      if (!t) continue;
      const auto name = (*t)["name"].value<std::string>();
      if (!name) continue;
      if (!all && std::find(names.begin(), names.end(), *name) == names.end()) continue;
      if (!t->get(value_key)) throw ConfigError(array_key + " '" + *name + "' has no " + value_key);
      scale_value(*t, value_key, array_key + " '" + *name + "' " + value_key);
      ++changed;
    }
    if (changed == 0 || (!all && changed != static_cast<int>(names.size())))
      throw ConfigError("validation case '" + change.name + "': no " + array_key + " named as asked");
  };
  if (change.kind == "body_mass")
    scale_in("bodies", "mass", {change.body}, false);
  else if (change.kind == "spring_stiffness")
    scale_in("springs", "stiffness", change.springs, change.springs.empty());
  else
    throw ConfigError("scaled_plant: case kind '" + change.kind + "' does not change the robot file");
  TemporaryDirectory dir;
  const fs::path file = dir.path() / "robot.toml";
  write_text(file, serialise(robot));
  return hzd::load_plant(file.string());
}

}  // namespace gait::analysis
