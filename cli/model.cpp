// gait model inspect: the robot model at one state, for checking a robot file by hand or from a
// script (docs/hybrid-model.md lists the JSON keys).
#include <nlohmann/json.hpp>

#include <iomanip>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include "commands.hpp"
#include "gait/errors.hpp"
#include "gait/hybrid/hybrid_model.hpp"
#include "gait/robot/robot.hpp"

namespace gait::cli {
namespace {

struct InspectOptions {
  std::string robot_file;
  std::string domain;
  std::string reset;
  std::vector<double> q, dq, u;
  bool json = false;
};

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

Eigen::VectorXd to_vector(const std::vector<double>& values) {
  return Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

/// A state vector from the command line, or zeros when the option was not given.
Eigen::VectorXd state_vector(const std::vector<double>& values, const char* option, const robot::Robot& robot,
                             bool given) {
  const int n = robot.num_coordinates();
  if (!given) return Eigen::VectorXd::Zero(n);
  if (static_cast<int>(values.size()) != n)
    throw ConfigError(std::string(option) + " has " + std::to_string(values.size()) + " values, robot '" + robot.name() +
                      "' has " + std::to_string(n) + " coordinates: " + join(robot.coordinate_names()));
  return to_vector(values);
}

nlohmann::json vector_json(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

nlohmann::json matrix_json(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) rows.push_back(vector_json(m.row(i).transpose()));
  return rows;
}

const char* guard_kind(hybrid::GuardKind kind) {
  switch (kind) {
    case hybrid::GuardKind::point_position: return "point_position";
    case hybrid::GuardKind::constraint_force: return "constraint_force";
    case hybrid::GuardKind::coordinate_value: return "coordinate_value";
  }
  return "?";
}

const char* direction_name(int direction) { return direction < 0 ? "falling" : direction > 0 ? "rising" : "either"; }

int run_inspect(const InspectOptions& options, bool q_given, bool dq_given, bool u_given) {
  // The hybrid part is read only when it is asked for, so robot files without [hybrid] work too.
  const bool hybrid_needed = !options.domain.empty() || !options.reset.empty();
  std::optional<hybrid::HybridModel> model;
  std::shared_ptr<const robot::Robot> robot_pointer;
  if (hybrid_needed) {
    model.emplace(hybrid::load_hybrid_model(options.robot_file));
    robot_pointer = model->robot_pointer();
  } else {
    robot_pointer = std::make_shared<const robot::Robot>(robot::load_robot(options.robot_file));
  }
  const robot::Robot& robot = *robot_pointer;
  const int n = robot.num_coordinates();
  if (!q_given) throw Error(ExitCode::usage, "model inspect: --q is required (" + std::to_string(n) + " values: " +
                                                 join(robot.coordinate_names()) + ")");
  const Eigen::VectorXd q = state_vector(options.q, "--q", robot, true);
  const Eigen::VectorXd dq = state_vector(options.dq, "--dq", robot, dq_given);

  int domain = -1;
  std::vector<std::string> input_names;
  if (!options.domain.empty()) {
    domain = model->domain_index(options.domain);
    if (domain < 0) {
      std::vector<std::string> names;
      for (const auto& d : model->domains()) names.push_back(d.name);
      throw ConfigError("--domain '" + options.domain + "': " + options.robot_file + " defines the domains " + join(names));
    }
    for (int k : model->domain(domain).inputs) input_names.push_back(robot.description().actuators[static_cast<size_t>(k)].name);
  } else {
    for (const auto& a : robot.description().actuators) input_names.push_back(a.name);
  }
  Eigen::VectorXd u = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(input_names.size()));
  if (u_given) {
    if (options.u.size() != input_names.size())
      throw ConfigError("--u has " + std::to_string(options.u.size()) + " values, expected " +
                        std::to_string(input_names.size()) + ": " + join(input_names));
    u = to_vector(options.u);
  }

  robot::RobotData<double> data(robot);
  robot::compute_dynamics<double>(robot, data, q, dq);
  const Eigen::MatrixXd D = data.mass_matrix;
  const double kinetic = robot::kinetic_energy<double>(robot, data, q, dq);
  const double gravitational = robot::gravitational_energy<double>(robot, data, q);
  const double spring = robot::spring_energy<double>(robot, q);

  nlohmann::json out;
  out["robot"] = robot.name();
  out["file"] = options.robot_file;
  out["coordinates"] = robot.coordinate_names();
  out["q"] = vector_json(q);
  out["dq"] = vector_json(dq);
  out["mass_matrix"] = matrix_json(D);
  out["bias"] = vector_json(data.bias);
  out["bias_parts"] = {{"coriolis", vector_json(data.coriolis)},
                       {"gravity", vector_json(data.gravity)},
                       {"spring", vector_json(data.spring)},
                       {"friction", vector_json(data.friction)}};
  std::vector<std::string> actuators;
  for (const auto& a : robot.description().actuators) actuators.push_back(a.name);
  out["actuators"] = actuators;
  out["input_matrix"] = matrix_json(robot.input_matrix());
  out["energy"] = {{"kinetic", kinetic}, {"gravitational", gravitational}, {"spring", spring},
                   {"total", kinetic + gravitational + spring}};
  out["total_mass"] = robot.linkage_mass();
  if (robot.description().boom)
    out["boom"] = {{"point", robot.description().boom->point},
                   {"translational_mass", robot.description().boom->translational_mass},
                   {"weight_mass", robot.description().boom->weight_mass}};
  else
    out["boom"] = nullptr;
  nlohmann::json points = nlohmann::json::object();
  for (int p = 0; p < robot.num_points(); ++p) {
    const Eigen::Vector3d position = robot::point_position<double>(robot, data, q, p);
    const Eigen::Vector3d velocity = robot::point_velocity<double>(robot, data, q, dq, p);
    points[robot.description().points[static_cast<size_t>(p)].name] = {{"position", vector_json(position)},
                                                                        {"velocity", vector_json(velocity)}};
  }
  out["points"] = points;
  out["inputs"] = input_names;
  out["u"] = vector_json(u);

  if (domain < 0) {
    // Unconstrained: D q̈ = B u − H.
    const Eigen::VectorXd ddq = D.ldlt().solve(robot.input_matrix() * u - data.bias);
    out["ddq"] = vector_json(ddq);
    out["domain"] = nullptr;
  } else {
    hybrid::HybridData<double> hd(*model);
    hybrid::constrained_dynamics<double>(*model, domain, hd, q, dq, u);
    const auto& d = model->domain(domain);
    out["ddq"] = vector_json(hd.ddq);
    std::vector<std::string> rows;
    for (const auto& c : d.constraints) rows.push_back(c.name);
    nlohmann::json guards = nlohmann::json::array();
    const Eigen::VectorXd g = hybrid::guard_values<double>(*model, domain, hd, q, dq, u);
    for (size_t i = 0; i < d.guards.size(); ++i) {
      const auto& guard = d.guards[i];
      guards.push_back({{"name", guard.name},
                        {"kind", guard_kind(guard.kind)},
                        {"value", g[static_cast<Eigen::Index>(i)]},
                        {"direction", direction_name(guard.direction)},
                        {"next", model->domain(guard.next_domain).name},
                        {"reset", guard.reset >= 0 ? nlohmann::json(model->reset(guard.reset).name) : nlohmann::json(nullptr)}});
    }
    hybrid::constrained_dynamics<double>(*model, domain, hd, q, dq, u);
    out["domain"] = {{"name", d.name},
                     {"constraints", rows},
                     {"lambda", vector_json(hd.lambda)},
                     {"constraint_jacobian", matrix_json(hd.constraint_jacobian)},
                     {"constraint_velocity", vector_json(hd.constraint_jacobian * dq)},
                     {"constraint_error", vector_json(hd.constraint_error)},
                     {"guards", guards}};
  }
  if (!options.reset.empty()) {
    const int reset = model->reset_index(options.reset);
    if (reset < 0) {
      std::vector<std::string> names;
      for (const auto& r : model->resets()) names.push_back(r.name);
      throw ConfigError("--reset '" + options.reset + "': " + options.robot_file + " defines the resets " + join(names));
    }
    hybrid::HybridData<double> hd(*model);
    Eigen::VectorXd q_plus, dq_plus;
    hybrid::apply_reset<double>(*model, reset, hd, q, dq, q_plus, dq_plus);
    const double kinetic_after = robot::kinetic_energy<double>(robot, data, q_plus, dq_plus);
    out["reset"] = {{"name", options.reset},
                    {"q", vector_json(q_plus)},
                    {"dq", vector_json(dq_plus)},
                    {"impulse", vector_json(hd.impulse)},
                    {"kinetic_energy_before", kinetic},
                    {"kinetic_energy_after", kinetic_after}};
  } else {
    out["reset"] = nullptr;
  }

  if (options.json) {
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  // Human-readable: the same content, labelled.
  std::ostringstream s;
  s << std::setprecision(6);
  const auto& names = robot.coordinate_names();
  auto print_vector = [&](const std::string& title, const Eigen::VectorXd& v, const std::vector<std::string>& labels) {
    s << title << "\n";
    for (Eigen::Index i = 0; i < v.size(); ++i)
      s << "  " << std::left << std::setw(12) << labels[static_cast<size_t>(i)] << std::right << std::setw(14) << v[i] << "\n";
  };
  s << "robot " << robot.name() << " (" << options.robot_file << "), " << n << " coordinates, "
    << robot.num_actuators() << " actuators\n";
  print_vector("q", q, names);
  print_vector("dq", dq, names);
  s << "mass matrix D (rows and columns in coordinate order)\n";
  for (Eigen::Index i = 0; i < D.rows(); ++i) {
    s << "  " << std::left << std::setw(12) << names[static_cast<size_t>(i)] << std::right;
    for (Eigen::Index j = 0; j < D.cols(); ++j) s << std::setw(12) << D(i, j);
    s << "\n";
  }
  s << "bias H = coriolis + gravity - spring - friction\n";
  s << "  " << std::left << std::setw(12) << "" << std::right << std::setw(14) << "H" << std::setw(14) << "coriolis"
    << std::setw(14) << "gravity" << std::setw(14) << "spring" << std::setw(14) << "friction" << "\n";
  for (int i = 0; i < n; ++i)
    s << "  " << std::left << std::setw(12) << names[static_cast<size_t>(i)] << std::right << std::setw(14) << data.bias[i]
      << std::setw(14) << data.coriolis[i] << std::setw(14) << data.gravity[i] << std::setw(14) << data.spring[i]
      << std::setw(14) << data.friction[i] << "\n";
  s << "input matrix B (columns: " << join(actuators) << ")\n";
  for (int i = 0; i < n; ++i) {
    s << "  " << std::left << std::setw(12) << names[static_cast<size_t>(i)] << std::right;
    for (Eigen::Index j = 0; j < robot.input_matrix().cols(); ++j) s << std::setw(12) << robot.input_matrix()(i, j);
    s << "\n";
  }
  s << "energy: kinetic " << kinetic << " J, gravitational " << gravitational << " J, spring " << spring
    << " J, total " << kinetic + gravitational + spring << " J\n";
  s << "total mass (linkage) " << robot.linkage_mass() << " kg";
  if (robot.description().boom)
    s << "; boom at '" << robot.description().boom->point << "': +" << robot.description().boom->translational_mass
      << " kg inertia, +" << robot.description().boom->weight_mass << " kg weight";
  s << "\npoints (world x y z: position m, velocity m/s)\n";
  for (auto& [name, value] : points.items()) {
    const auto p = value["position"].get<std::vector<double>>(), v = value["velocity"].get<std::vector<double>>();
    s << "  " << std::left << std::setw(12) << name << std::right;
    for (double x : p) s << std::setw(12) << x;
    s << "   |";
    for (double x : v) s << std::setw(12) << x;
    s << "\n";
  }
  print_vector("u", u, input_names);
  print_vector(domain < 0 ? "ddq (unconstrained)" : "ddq (domain " + options.domain + ")",
               to_vector(out["ddq"].get<std::vector<double>>()), names);
  if (domain >= 0) {
    const auto rows = out["domain"]["constraints"].get<std::vector<std::string>>();
    print_vector("constraint forces lambda", to_vector(out["domain"]["lambda"].get<std::vector<double>>()), rows);
    s << "guards\n";
    for (const auto& guard : out["domain"]["guards"])
      s << "  " << guard["name"].get<std::string>() << " (" << guard["kind"].get<std::string>() << ", "
        << guard["direction"].get<std::string>() << " -> " << guard["next"].get<std::string>() << "): "
        << guard["value"].get<double>() << "\n";
  }
  if (!options.reset.empty()) {
    print_vector("after reset " + options.reset + ": q", to_vector(out["reset"]["q"].get<std::vector<double>>()), names);
    print_vector("after reset " + options.reset + ": dq", to_vector(out["reset"]["dq"].get<std::vector<double>>()), names);
    s << "kinetic energy " << kinetic << " J -> " << out["reset"]["kinetic_energy_after"].get<double>() << " J\n";
  }
  std::cout << s.str();
  return 0;
}

}  // namespace

void register_model(CLI::App& app, Commands& commands) {
  CLI::App* model = app.add_subcommand("model", "Inspect robot models");
  model->require_subcommand(1);
  auto options = std::make_shared<InspectOptions>();
  CLI::App* inspect = model->add_subcommand(
      "inspect", "Print the model at a state: mass matrix, bias and its parts, input matrix, energies, points; with "
                 "--domain the constraint forces, accelerations and guards; with --reset the post-reset state");
  inspect->add_option("ROBOT", options->robot_file, "Robot file (TOML)")->required();
  auto* q = inspect->add_option("--q", options->q, "Generalised coordinates, comma-separated, in file order")->delimiter(',');
  auto* dq = inspect->add_option("--dq", options->dq, "Generalised velocities, comma-separated (default 0)")->delimiter(',');
  auto* u = inspect->add_option("--u", options->u, "Inputs, comma-separated, in the domain's input order (default 0)")
                ->delimiter(',');
  inspect->add_option("-d,--domain", options->domain, "Domain of the [hybrid] table: constrained dynamics and guards");
  inspect->add_option("-r,--reset", options->reset, "Reset of the [hybrid] table to apply to (q, dq)");
  inspect->add_flag("--json", options->json, "Print JSON (keys in docs/hybrid-model.md)");
  inspect->callback([options, q, dq, u, &commands] {
    const bool q_given = q->count() > 0, dq_given = dq->count() > 0, u_given = u->count() > 0;
    commands.action = [options, q_given, dq_given, u_given] { return run_inspect(*options, q_given, dq_given, u_given); };
  });
}

}  // namespace gait::cli
