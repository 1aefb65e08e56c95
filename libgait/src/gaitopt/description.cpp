#include "gait/gaitopt/description.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "../hzd/problem_reader.hpp"
#include "../robot/toml_reader.hpp"
#include "gait/errors.hpp"

namespace gait::gaitopt {

using robot::detail::TableReader;

std::string to_string(CostKind kind) {
  switch (kind) {
    case CostKind::energy_per_distance: return "energy_per_distance";
    case CostKind::torque_squared: return "torque_squared";
    case CostKind::cost_of_transport: return "cost_of_transport";
  }
  return "?";
}

std::string to_string(InvarianceMode mode) { return mode == InvarianceMode::exact ? "exact" : "constraint"; }

std::string to_string(GuessMethod method) {
  switch (method) {
    case GuessMethod::slip: return "slip";
    case GuessMethod::walking: return "walking";
    case GuessMethod::gait: return "gait";
  }
  return "?";
}

std::string to_string(Formulation formulation) {
  switch (formulation) {
    case Formulation::multiple_shooting: return "multiple_shooting";
    case Formulation::zero_dynamics: return "zero_dynamics";
  }
  return "?";
}

OptimisationDescription with_zero_dynamics_options(OptimisationDescription description, const std::string& solver) {
  const auto extra = description.zero_dynamics.options_by_solver.find(solver);
  if (extra == description.zero_dynamics.options_by_solver.end()) return description;
  auto& target = solver == description.solver.name ? description.solver.options : description.solver.options_by_solver[solver];
  for (const auto& [key, value] : extra->second) target[key] = value;
  return description;
}

std::optional<Formulation> formulation_from_string(const std::string& name) {
  for (Formulation f : {Formulation::multiple_shooting, Formulation::zero_dynamics})
    if (to_string(f) == name) return f;
  return std::nullopt;
}

namespace {

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }

double positive(TableReader& t, const char* key, double fallback) {
  const double v = t.optional_number(key).value_or(fallback);
  if (!positive_finite(v)) t.fail(key, "must be finite and > 0");
  return v;
}

int positive_integer(TableReader& t, const char* key, int fallback) {
  const double v = t.optional_number(key).value_or(fallback);
  if (v != std::floor(v) || v < 1 || v > 1e9) t.fail(key, "must be a positive integer");
  return static_cast<int>(v);
}

std::pair<double, double> number_pair(TableReader& t, const std::string& key) {
  const toml::node& node = t.require(key);
  const toml::array* a = node.as_array();
  if (!a || a->size() != 2) t.fail(key, "expected [lower, upper], two numbers");
  double v[2];
  for (int i = 0; i < 2; ++i) {
    const toml::node& e = *a->get(static_cast<size_t>(i));
    if (e.is_integer())
      v[i] = static_cast<double>(*e.value<int64_t>());
    else if (e.is_floating_point())
      v[i] = *e.value<double>();
    else
      t.fail(key, "expected [lower, upper], two numbers");
  }
  if (!(v[0] <= v[1])) t.fail(key, "lower must not exceed upper");
  return {v[0], v[1]};
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

// An inline table { name = number, ... } of coordinates (or defined coordinates) of the robot.
std::vector<std::pair<std::string, double>> coordinate_values(TableReader& t, const char* key,
                                                              const robot::RobotDescription& robot) {
  std::vector<std::pair<std::string, double>> out;
  const toml::node* node = t.get(key);
  if (!node) return out;
  const toml::table* table = node->as_table();
  if (!table) t.fail(key, "expected an inline table { coordinate = value, ... }");
  for (auto&& [name, value] : *table) {
    const std::string n(name.str());
    if (robot.coordinate_index(n) < 0)
      t.fail(key, "'" + n + "' is not a generalised coordinate of " + robot.name);
    double v = 0.0;
    if (value.is_integer())
      v = static_cast<double>(*value.value<int64_t>());
    else if (value.is_floating_point())
      v = *value.value<double>();
    else
      t.fail(key, "'" + n + "': expected a number");
    out.emplace_back(n, v);
  }
  return out;
}

void read_variables(TableReader& t, const hzd::ClosedLoop& cl, VariableSettings& v) {
  hzd::check_keys(t, {"hybrid_invariance", "fixed", "virtual_compliance", "switches", "bounds"});
  const std::string mode = t.optional_string("hybrid_invariance").value_or("exact");
  if (mode == "exact")
    v.hybrid_invariance = InvarianceMode::exact;
  else if (mode == "constraint")
    v.hybrid_invariance = InvarianceMode::constraint;
  else
    t.fail("hybrid_invariance", "expected \"exact\" or \"constraint\", got \"" + mode + "\"");
  const auto& layout = cl.parameter_layout();
  if (t.has("fixed")) {
    v.fixed = t.string_list("fixed");
    for (const auto& name : v.fixed) {
      const auto index = layout.find_entry(name);
      if (!index)
        t.fail("fixed", "'" + name + "' is not a gait parameter (names look like alpha.<domain>.<output>.<k>, "
                        "theta.<domain>.minus, switch.<domain>.<subphase>, vc.<subphase domain>.<input>.stiffness)");
      v.fixed_indices.push_back(*index);
    }
  } else {
    t.mark_used("fixed");
  }
  v.virtual_compliance = t.optional_boolean("virtual_compliance").value_or(true);
  v.switches = t.optional_boolean("switches").value_or(true);
  std::set<std::string> seen;
  for (TableReader& b : t.tables("bounds", false)) {
    hzd::check_keys(b, {"name", "lower", "upper"});
    ParameterBound bound;
    bound.name = b.string("name");
    const auto index = layout.find_entry(bound.name);
    if (!index) b.fail("name", "'" + bound.name + "' is not a gait parameter");
    if (!seen.insert(bound.name).second) b.fail("name", "'" + bound.name + "' is bounded twice");
    bound.index = *index;
    bound.lower = b.optional_number("lower").value_or(-1e300);
    bound.upper = b.optional_number("upper").value_or(1e300);
    if (!b.has("lower") && !b.has("upper")) b.fail_here("give 'lower', 'upper' or both");
    if (!(bound.lower <= bound.upper)) b.fail("upper", "must not be below lower");
    v.bounds.push_back(bound);
  }
}

void read_cost(TableReader& t, CostSettings& c) {
  hzd::check_keys(t, {"kind", "loss_coefficient"});
  const std::string kind = t.optional_string("kind").value_or("energy_per_distance");
  if (kind == "energy_per_distance")
    c.kind = CostKind::energy_per_distance;
  else if (kind == "torque_squared")
    c.kind = CostKind::torque_squared;
  else if (kind == "cost_of_transport")
    c.kind = CostKind::cost_of_transport;
  else
    t.fail("kind", "unknown cost '" + kind + "' (energy_per_distance, torque_squared, cost_of_transport)");
  c.loss_coefficient = positive(t, "loss_coefficient", 1.0);
  if (c.kind != CostKind::cost_of_transport && t.has("loss_coefficient"))
    t.fail("loss_coefficient", "only used by kind = \"cost_of_transport\"");
}

// The index of a hybrid-model domain named by key `domain` of t; unknown names fail, listing the robot's.
int hybrid_domain_index(TableReader& t, const hzd::ClosedLoop& cl, const std::string& domain) {
  const int index = cl.plant().domain_index(domain);
  if (index < 0) {
    std::vector<std::string> names;
    for (const auto& d : cl.plant().domains()) names.push_back(d.name);
    t.fail(domain, "unknown hybrid-model domain (the robot has: " + join(names) + ")");
  }
  return index;
}

void read_constraints(TableReader& t, const hzd::ClosedLoop& cl, ConstraintSettings& c) {
  hzd::check_keys(t, {"torque_limits", "workspace", "normal_force", "friction", "clearance", "phase_monotone", "speed",
                      "speed_tolerance", "domain_fractions", "path_tolerance", "phase_end",
                      "contact_start_force", "end_bounds"});
  c.torque_limits = t.optional_boolean("torque_limits").value_or(true);
  c.workspace = t.optional_boolean("workspace").value_or(true);
  c.normal_force = t.optional_boolean("normal_force").value_or(true);
  c.friction = t.optional_boolean("friction").value_or(true);
  c.clearance = t.optional_boolean("clearance").value_or(true);
  c.phase_monotone = t.optional_boolean("phase_monotone").value_or(true);
  c.speed = t.optional_boolean("speed").value_or(true);
  c.speed_tolerance = t.optional_number("speed_tolerance").value_or(0.0);
  if (!(c.speed_tolerance >= 0.0)) t.fail("speed_tolerance", "must be >= 0");
  c.path_tolerance = positive(t, "path_tolerance", 1e-8);
  c.phase_end = t.optional_number("phase_end").value_or(0.98);
  c.contact_start_force = t.optional_number("contact_start_force").value_or(0.0);
  if (!(c.contact_start_force >= 0.0 && c.contact_start_force < 1.0)) t.fail("contact_start_force", "must lie in [0, 1) (a fraction of the body weight)");
  if (!(c.phase_end > 0.5 && c.phase_end <= 1.0)) t.fail("phase_end", "must lie in (0.5, 1]");
  if (const toml::node* node = t.get("domain_fractions")) {
    const toml::table* table = node->as_table();
    if (!table) t.fail("domain_fractions", "expected an inline table { <domain> = [lower, upper], ... }");
    TableReader fractions(*table, t.child_path("domain_fractions"), t.context());
    for (auto&& [key, value] : *table) {
      (void)value;
      DomainFraction f;
      f.domain = std::string(key.str());
      f.hybrid_domain = hybrid_domain_index(fractions, cl, f.domain);
      const auto [lo, hi] = number_pair(fractions, f.domain);
      if (lo < 0.0 || hi > 1.0) fractions.fail(f.domain, "fractions lie in [0, 1]");
      f.lower = lo;
      f.upper = hi;
      c.domain_fractions.push_back(f);
    }
  }
  if (const toml::node* node = t.get("end_bounds")) {
    const char* expected = "expected { <domain> = { <coordinate> = [lower, upper], ... }, ... }";
    const toml::table* table = node->as_table();
    if (!table) t.fail("end_bounds", expected);
    TableReader bounds(*table, t.child_path("end_bounds"), t.context());
    for (auto&& [key, value] : *table) {
      const std::string domain(key.str());
      const int hybrid_domain = hybrid_domain_index(bounds, cl, domain);
      const toml::table* per_coordinate = value.as_table();
      if (!per_coordinate) bounds.fail(domain, expected);
      TableReader coordinates(*per_coordinate, bounds.child_path(domain), t.context());
      for (auto&& [coordinate_key, range] : *per_coordinate) {
        (void)range;
        EndBound b;
        b.domain = domain;
        b.hybrid_domain = hybrid_domain;
        b.coordinate = std::string(coordinate_key.str());
        b.coordinate_index = cl.plant().description().coordinate_index(b.coordinate);
        if (b.coordinate_index < 0) coordinates.fail(b.coordinate, "unknown coordinate of the robot");
        std::tie(b.lower, b.upper) = number_pair(coordinates, b.coordinate);
        c.end_bounds.push_back(b);
      }
    }
  }
}

void read_scaling(TableReader& t, ScalingSettings& s) {
  hzd::check_keys(t, {"length", "time", "force", "torque"});
  s.length = positive(t, "length", 1.0);
  s.time = positive(t, "time", 0.5);
  if (t.has("force")) s.force = positive(t, "force", 1.0);
  if (t.has("torque")) s.torque = positive(t, "torque", 1.0);
  t.mark_used("force");
  t.mark_used("torque");
}

opt::DerivativeMode derivative_mode(TableReader& t, const char* key) {
  const std::string mode = t.optional_string(key).value_or("exact");
  if (mode == "exact") return opt::DerivativeMode::exact;
  if (mode == "forward_difference") return opt::DerivativeMode::forward_difference;
  if (mode == "central_difference") return opt::DerivativeMode::central_difference;
  t.fail(key, "expected \"exact\", \"forward_difference\" or \"central_difference\", got \"" + mode + "\"");
}

std::map<std::string, opt::OptionValue> solver_option_table(TableReader& t, const std::string& key,
                                                            const toml::node& node) {
  const toml::table* table = node.as_table();
  if (!table) t.fail(key, "expected a table { name = value, ... } of solver options");
  std::map<std::string, opt::OptionValue> options;
  for (auto&& [option, value] : *table) {
    const std::string name(option.str());
    if (value.is_integer())
      options[name] = static_cast<int>(*value.value<int64_t>());
    else if (value.is_floating_point())
      options[name] = *value.value<double>();
    else if (value.is_string())
      options[name] = *value.value<std::string>();
    else
      t.fail(key, "'" + name + "': expected an integer, a number or a string");
  }
  return options;
}

// The table `options_by_solver` of t: solver name -> its options. A solver named `main_solver`
// may not appear (its options go in `options`); "" allows every solver.
std::map<std::string, std::map<std::string, opt::OptionValue>> options_by_solver(TableReader& t,
                                                                                  const std::string& main_solver) {
  std::map<std::string, std::map<std::string, opt::OptionValue>> out;
  const toml::node* node = t.get("options_by_solver");
  if (!node) return out;
  const toml::table* table = node->as_table();
  if (!table) t.fail("options_by_solver", "expected a table of solver names, each with a table of options");
  for (auto&& [key, value] : *table) {
    const std::string solver(key.str());
    if (!opt::is_solver_name(solver))
      t.fail("options_by_solver", "unknown solver '" + solver + "' (" + join(opt::solver_names()) + ")");
    if (solver == main_solver)
      t.fail("options_by_solver", "'" + solver + "' is the solver `name`: its options go in 'options'");
    out[solver] = solver_option_table(t, "options_by_solver." + solver, value);
  }
  return out;
}

void read_solver(TableReader& t, SolverSettings& s) {
  hzd::check_keys(t, {"name", "tolerance", "constraint_tolerance", "max_iterations", "max_time", "derivatives",
                      "print_level", "options", "options_by_solver", "feasibility_stages", "feasibility_speed_step",
                      "polish", "finish_with"});
  s.name = t.optional_string("name").value_or("ipopt");
  if (!opt::is_solver_name(s.name)) t.fail("name", "unknown solver '" + s.name + "' (" + join(opt::solver_names()) + ")");
  s.tolerance = positive(t, "tolerance", 1e-6);
  s.constraint_tolerance = positive(t, "constraint_tolerance", 1e-7);
  s.max_iterations = positive_integer(t, "max_iterations", 500);
  if (t.has("max_time")) s.max_time = positive(t, "max_time", 1.0);
  t.mark_used("max_time");
  s.derivatives = derivative_mode(t, "derivatives");
  const double level = t.optional_number("print_level").value_or(0.0);
  if (level != std::floor(level) || level < 0 || level > 12) t.fail("print_level", "must be an integer 0..12");
  s.print_level = static_cast<int>(level);
  if (const toml::node* node = t.get("options")) s.options = solver_option_table(t, "options", *node);
  s.options_by_solver = options_by_solver(t, s.name);
  if (const toml::node* node = t.get("feasibility_stages")) {
    const char* expected = "expected an array of stages, each an array of constraint groups to relax, e.g. "
                           "[[\"speed\", \"domain_fractions\"], []]";
    const toml::array* stages = node->as_array();
    if (!stages) t.fail("feasibility_stages", expected);
    for (const toml::node& stage : *stages) {
      const toml::array* groups = stage.as_array();
      if (!groups) t.fail("feasibility_stages", expected);
      std::vector<std::string> names;
      for (const toml::node& group : *groups) {
        const auto name = group.value<std::string>();
        if (!name) t.fail("feasibility_stages", expected);
        const auto& valid = relaxable_constraint_groups();
        if (std::find(valid.begin(), valid.end(), *name) == valid.end())
          t.fail("feasibility_stages", "unknown constraint group '" + *name + "' (" + join(valid) + ")");
        names.push_back(*name);
      }
      s.feasibility_stages.push_back(names);
    }
  }
  s.feasibility_speed_step = positive(t, "feasibility_speed_step", 0.05);
  s.polish = t.optional_boolean("polish").value_or(false);
  if (const auto finish = t.optional_string("finish_with")) {
    if (!opt::is_solver_name(*finish) || *finish == "lm")
      t.fail("finish_with", "expected a solver that minimises the cost (ipopt, nlopt-slsqp, nlopt-cobyla, fpsqp), got '" +
                                *finish + "'");
    s.finish_with = *finish;
  }
}

void read_simulation(TableReader& t, SimulationSettings& s) {
  hzd::check_keys(t, {"rel_tol", "abs_tol", "max_phase_time", "model_jacobians", "difference_step",
                      "sensitivity_error_control", "sensitivity_columns"});
  s.rel_tol = positive(t, "rel_tol", 1e-8);
  s.abs_tol = positive(t, "abs_tol", 1e-9);
  s.max_phase_time = positive(t, "max_phase_time", 3.0);
  const std::string jacobians = t.optional_string("model_jacobians").value_or("central_difference");
  if (jacobians == "automatic")
    s.model_jacobians = ModelJacobians::automatic;
  else if (jacobians == "central_difference")
    s.model_jacobians = ModelJacobians::central_difference;
  else
    t.fail("model_jacobians", "expected \"automatic\" or \"central_difference\", got \"" + jacobians + "\"");
  s.difference_step = positive(t, "difference_step", 6e-6);
  s.sensitivity_error_control = t.optional_boolean("sensitivity_error_control").value_or(false);
  const std::string columns = t.optional_string("sensitivity_columns").value_or("decision_variables");
  if (columns == "decision_variables")
    s.seeded_sensitivities = true;
  else if (columns == "state_and_parameters")
    s.seeded_sensitivities = false;
  else
    t.fail("sensitivity_columns", "expected \"decision_variables\" or \"state_and_parameters\", got \"" + columns + "\"");
  if (s.difference_step > 1e-2) t.fail("difference_step", "must be <= 1e-2 (a relative step)");
}

void read_guess(TableReader& t, const hzd::ClosedLoop& cl, GuessSettings& g) {
  hzd::check_keys(t, {"method", "hip", "stance_toe", "swing_toe", "leg_length", "leg_stiffness", "flight_fraction",
                      "step_length", "swing_height", "trailing_retraction", "posture", "ik_start", "settle_steps"});
  const auto& robot = cl.plant().description();
  const std::string method = t.optional_string("method").value_or("gait");
  if (method == "slip")
    g.method = GuessMethod::slip;
  else if (method == "walking")
    g.method = GuessMethod::walking;
  else if (method == "gait")
    g.method = GuessMethod::gait;
  else
    t.fail("method", "unknown initial-guess method '" + method + "' (slip, walking, gait)");
  auto point = [&](const char* key, const std::string& fallback) {
    const std::string name = t.optional_string(key).value_or(fallback);
    if (g.method != GuessMethod::gait && robot.point_index(name) < 0)
      t.fail(key, "unknown point '" + name + "' of " + robot.name);
    return name;
  };
  g.hip_point = point("hip", "hip");
  g.stance_toe = point("stance_toe", "toe_st");
  g.swing_toe = point("swing_toe", "toe_sw");
  const bool heuristic = g.method != GuessMethod::gait;
  auto needed = [&](const char* key, bool required) {
    if (required && !t.has(key)) t.fail_here("initial-guess method \"" + method + "\" needs '" + key + "'");
    if (!t.has(key)) {
      t.mark_used(key);
      return 0.0;
    }
    return positive(t, key, 1.0);
  };
  g.leg_length = needed("leg_length", heuristic);
  g.leg_stiffness = needed("leg_stiffness", g.method == GuessMethod::slip);
  g.step_length = needed("step_length", g.method == GuessMethod::walking);
  g.flight_fraction = t.optional_number("flight_fraction").value_or(0.3);
  if (!(g.flight_fraction > 0.0 && g.flight_fraction < 1.0)) t.fail("flight_fraction", "must lie in (0, 1)");
  g.swing_height = t.optional_number("swing_height").value_or(0.1);
  g.trailing_retraction = t.optional_number("trailing_retraction").value_or(0.05);
  if (heuristic && !(g.swing_height >= 0.0 && g.swing_height < g.leg_length))
    t.fail("swing_height", "must lie in [0, leg_length)");
  if (heuristic && !(g.trailing_retraction >= 0.0 && g.trailing_retraction < g.leg_length))
    t.fail("trailing_retraction", "must lie in [0, leg_length)");
  if (t.has("settle_steps")) {
    const double steps = t.optional_number("settle_steps").value_or(0.0);
    if (steps != std::floor(steps) || steps < 0 || steps > 10000) t.fail("settle_steps", "must be an integer 0..10000");
    g.settle_steps = static_cast<int>(steps);
  }
  t.mark_used("settle_steps");
  g.posture = coordinate_values(t, "posture", robot);
  g.ik_start = coordinate_values(t, "ik_start", robot);
}

}  // namespace

const std::vector<std::string>& relaxable_constraint_groups() {
  static const std::vector<std::string> names = {"speed",         "domain_fractions", "contact_start_force",
                                                 "clearance",     "friction",         "torque_limits",
                                                 "normal_force",  "phase_monotone",   "workspace",
                                                 "end_bounds"};
  return names;
}

ConstraintSettings relaxed(ConstraintSettings c, const std::vector<std::string>& groups) {
  for (const std::string& g : groups) {
    if (g == "speed")
      c.speed = false;
    else if (g == "domain_fractions")
      c.domain_fractions.clear();
    else if (g == "contact_start_force")
      c.contact_start_force = 0.0;
    else if (g == "clearance")
      c.clearance = false;
    else if (g == "friction")
      c.friction = false;
    else if (g == "torque_limits")
      c.torque_limits = false;
    else if (g == "normal_force")
      c.normal_force = false;
    else if (g == "phase_monotone")
      c.phase_monotone = false;
    else if (g == "workspace")
      c.workspace = false;
    else if (g == "end_bounds")
      c.end_bounds.clear();
    else
      throw ConfigError("unknown constraint group '" + g + "' (" + join(relaxable_constraint_groups()) + ")");
  }
  return c;
}

OptimisationDescription load_optimisation_description(const std::string& problem_file,
                                                      const hzd::ClosedLoop& closed_loop) {
  const toml::table root = robot::detail::parse_toml_file(problem_file);
  robot::detail::ParseContext context;
  context.file = problem_file;
  context.parameters = &closed_loop.plant().description().parameters;
  TableReader top(root, "", context);
  OptimisationDescription d;
  d.file = problem_file;
  if (!top.has("optimisation")) {
    if (top.has("optimization"))
      top.fail("optimization", "the section is spelt [optimisation] (see docs/problem-files.md)");
    top.fail_here("the problem file has no [optimisation] section (see docs/optimisation-problems.md)");
  }
  TableReader t = top.table("optimisation");
  hzd::check_keys(t, {"speed", "formulation", "zero_dynamics", "variables", "cost", "constraints", "scaling", "solver",
                      "simulation", "initial_guess"});
  d.speed = t.number("speed");
  if (!positive_finite(d.speed)) t.fail("speed", "must be > 0 (m/s)");
  if (const auto name = t.optional_string("formulation")) {
    const auto formulation = formulation_from_string(*name);
    if (!formulation) t.fail("formulation", "expected \"multiple_shooting\" or \"zero_dynamics\", got '" + *name + "'");
    d.formulation = *formulation;
  }
  const toml::table none;
  auto section = [&](const char* key) {
    if (auto s = t.optional_table(key)) return *s;
    return TableReader(none, t.child_path(key), context);
  };
  {
    TableReader s = section("variables");
    read_variables(s, closed_loop, d.variables);
  }
  {
    TableReader s = section("cost");
    read_cost(s, d.cost);
  }
  {
    TableReader s = section("constraints");
    read_constraints(s, closed_loop, d.constraints);
  }
  {
    TableReader s = section("scaling");
    read_scaling(s, d.scaling);
  }
  {
    TableReader s = section("solver");
    read_solver(s, d.solver);
  }
  {
    TableReader s = section("zero_dynamics");
    hzd::check_keys(s, {"intervals", "solver", "options_by_solver"});
    d.zero_dynamics.intervals = positive_integer(s, "intervals", 24);
    if (d.zero_dynamics.intervals < 2) s.fail("intervals", "must be >= 2");
    d.zero_dynamics.solver = s.optional_string("solver").value_or("nlopt-slsqp");
    if (!opt::is_solver_name(d.zero_dynamics.solver) || d.zero_dynamics.solver == "lm")
      s.fail("solver", "expected a solver that minimises the cost (" + join(opt::solver_names()) + " but lm), got '" +
                           d.zero_dynamics.solver + "'");
    d.zero_dynamics.options_by_solver = options_by_solver(s, "");
  }
  {
    TableReader s = section("simulation");
    read_simulation(s, d.simulation);
  }
  {
    TableReader s = section("initial_guess");
    read_guess(s, closed_loop, d.initial_guess);
  }
  for (const auto& b : d.variables.bounds)
    for (int f : d.variables.fixed_indices)
      if (f == b.index) {
        TableReader v = section("variables");
        v.fail("bounds", "'" + b.name + "' is both fixed and bounded");
      }
  return d;
}

}  // namespace gait::gaitopt
