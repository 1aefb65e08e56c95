#include "gait/hzd/gait_table_domain.hpp"

#include <filesystem>

#include "gait/io/robot_layout.hpp"

namespace gait::hzd {

std::string combination_unit(const robot::RobotDescription& robot, const Eigen::VectorXd& coefficients) {
  for (int j = 0; j < robot.num_coordinates(); ++j)
    if (coefficients[j] != 0.0 && robot.coordinate_unit(j) == "m") return "m";
  return "rad";
}

io::Domain gait_table_domain(const ClosedLoop& loop, const DomainControllerDescription& controller,
                             const Eigen::VectorXd& p) {
  const auto& robot = loop.plant().description();
  const auto& layout = loop.parameter_layout();
  const auto& structure = loop.constraint_structure(controller.hybrid_domain);
  const auto vp = loop.constraint_parameters(controller.hybrid_domain, p);
  io::Domain d;
  d.name = controller.domain;
  d.phase.coefficients = structure.phase_gradient;
  d.phase.offset = structure.phase_offset;
  d.phase.unit = combination_unit(robot, structure.phase_gradient);
  d.theta_plus = vp.theta_plus;
  d.theta_minus = vp.theta_minus;
  for (int i = 0; i < structure.num_outputs(); ++i) {
    d.output_names.push_back(controller.outputs[static_cast<size_t>(i)].name);
    d.output_units.push_back(combination_unit(robot, structure.output_matrix.row(i).transpose()));
  }
  d.alpha = vp.alpha;
  if (controller.num_subphases() > 1 || !controller.virtual_compliance.empty()) {
    double begin = d.theta_plus;
    for (int j = 0; j < controller.num_subphases(); ++j) {
      io::Subphase s;
      s.name = controller.subphases[static_cast<size_t>(j)];
      s.theta_begin = begin;
      s.theta_end = j + 1 < controller.num_subphases()
                        ? p[layout.entry("switch." + controller.domain + "." +
                                         controller.subphases[static_cast<size_t>(j + 1)])]
                        : d.theta_minus;
      begin = s.theta_end;
      const std::string block = controller.subphase_domain_name(j);
      for (const auto& vc : controller.virtual_compliance) {
        s.parameters.add("k_vc." + vc.input, p[layout.entry("vc." + block + "." + vc.input + ".stiffness")], "N*m/rad");
        s.parameters.add("q_bar." + vc.input, p[layout.entry("vc." + block + "." + vc.input + ".rest")],
                         combination_unit(robot, vc.coordinate.coefficients));
      }
      d.subphases.push_back(std::move(s));
    }
  }
  return d;
}

namespace {

/// The stick figure's points and the links a plot draws between them: each point joins the
/// nearest stick point on its own body (nearer its origin) or on an ancestor body, so the figure
/// follows the kinematic tree without the robot file naming the links.
void add_stick_figure(io::Layout& layout, const robot::RobotDescription& robot,
                      const std::vector<std::string>& stick) {
  layout.stick_point_names = stick;
  for (const auto& name : stick) {
    const auto& point = robot.points[static_cast<size_t>(robot.point_index(name))];
    std::string to;
    for (int b = point.body_index; b >= 0 && to.empty(); b = robot.bodies[static_cast<size_t>(b)].parent_index)
      for (const auto& other : stick) {
        if (other == name) continue;
        const auto& op = robot.points[static_cast<size_t>(robot.point_index(other))];
        if (op.body_index == b && (b != point.body_index || op.position.norm() < point.position.norm())) {
          to = other;
          break;
        }
      }
    if (to.empty()) continue;
    const std::string group = name.find("_st") != std::string::npos   ? "stance leg"
                              : name.find("_sw") != std::string::npos ? "swing leg"
                                                                      : "torso";
    layout.stick_links.push_back({to, name, group});
  }
}

}  // namespace

io::GaitTable gait_table_of(const ClosedLoop& loop, const Eigen::VectorXd& p,
                            const std::vector<const DomainControllerDescription*>& domains,
                            const GaitTableOrigin& origin) {
  const auto& robot = loop.plant().description();
  const auto& layout = loop.parameter_layout();
  io::GaitTable t;
  t.identity.robot_name = robot.name;
  t.identity.robot_file_text = origin.robot_text;
  t.identity.problem_name = std::filesystem::path(origin.problem_file).stem().string();
  t.identity.problem_file_text = origin.problem_text;
  t.identity.created = io::utc_timestamp();
  io::add_robot_layout(t.layout, robot);
  for (const DomainControllerDescription* controller : domains)
    t.domains.push_back(gait_table_domain(loop, *controller, p));
  for (int i = 0; i < layout.size(); ++i) t.parameters.add("p." + layout.entry_name(i), p[i], "");
  if (const auto* beta = layout.find_block("beta"))
    for (int i = 0; i < beta->size; ++i) {
      std::string name = layout.entry_name(beta->offset + i);
      if (name.rfind("beta.", 0) == 0) name = name.substr(5);
      t.event_parameters.add(name, p[beta->offset + i], "");
    }
  for (const auto& a : robot.actuators)
    if (a.torque_limit) t.limits.add(a.name, -*a.torque_limit, *a.torque_limit, "N*m");
  for (const auto& l : robot.limits) t.limits.add(l.name, l.lower, l.upper, combination_unit(robot, l.coordinate.coefficients));
  add_stick_figure(t.layout, robot, loop.description().stick_figure_points);
  return t;
}

}  // namespace gait::hzd
