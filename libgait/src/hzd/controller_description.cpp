#include "gait/hzd/controller_description.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "../robot/toml_reader.hpp"
#include "gait/errors.hpp"
#include "gait/hzd/controller.hpp"
#include "problem_reader.hpp"

namespace gait::hzd {

using robot::detail::TableReader;

std::string DomainControllerDescription::subphase_domain_name(int j) const {
  if (subphases.size() <= 1) return domain;
  return domain + "_" + subphases.at(static_cast<size_t>(j));
}

const DomainControllerDescription* ControllerDescription::find_domain(const std::string& hybrid_domain) const {
  for (const auto& d : domains)
    if (d.domain == hybrid_domain) return &d;
  return nullptr;
}

namespace {

int index_of(const std::vector<std::string>& names, const std::string& name) {
  const auto it = std::find(names.begin(), names.end(), name);
  return it == names.end() ? -1 : static_cast<int>(it - names.begin());
}

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }

DomainControllerDescription read_domain(TableReader& t, const robot::RobotDescription& robot,
                                        const HybridModelInfo& hybrid, const robot::detail::CombinationResolver& resolver) {
  check_keys(t, {"domain", "phase", "degree", "outputs", "inputs", "virtual_compliance", "subphases", "clearance",
                 "phase_margin"});
  DomainControllerDescription d;
  const int n = robot.num_coordinates();
  d.domain = t.string("domain");
  std::vector<std::string> domain_names;
  for (const auto& hd : hybrid.domains) domain_names.push_back(hd.name);
  d.hybrid_domain = index_of(domain_names, d.domain);
  if (d.hybrid_domain < 0)
    t.fail("domain", "unknown hybrid-model domain '" + d.domain + "' (the robot file has: " + join(domain_names) + ")");
  const auto& inputs = hybrid.domains[static_cast<size_t>(d.hybrid_domain)].inputs;

  {
    TableReader phase = t.table("phase");
    check_keys(phase, {"name", "combination"});
    d.phase_name = phase.optional_string("name").value_or("theta");
    d.phase = phase.combination("combination", n, resolver);
    if (d.phase.coefficients.cwiseAbs().maxCoeff() == 0.0)
      phase.fail("combination", "the phase variable does not depend on any coordinate");
  }

  const double degree = t.number("degree");
  if (degree != std::floor(degree) || degree < 1 || degree > 20)
    t.fail("degree", "Bezier degree must be an integer between 1 and 20, got " + std::to_string(degree));
  d.degree = static_cast<int>(degree);

  std::set<std::string> output_names;
  for (TableReader& o : t.tables("outputs", true)) {
    check_keys(o, {"name", "combination"});
    OutputDescription out;
    out.name = o.string("name");
    if (!output_names.insert(out.name).second) o.fail("name", "output '" + out.name + "' is defined twice");
    out.combination = o.combination("combination", n, resolver);
    if (out.combination.coefficients.cwiseAbs().maxCoeff() == 0.0)
      o.fail("combination", "the output does not depend on any coordinate");
    d.outputs.push_back(std::move(out));
  }
  if (d.outputs.empty()) t.fail("outputs", "a controlled domain needs at least one output");

  std::set<std::string> used_inputs;
  auto use_input = [&](TableReader& where, const std::string& key, const std::string& input) {
    const int i = index_of(inputs, input);
    if (i < 0)
      where.fail(key, "'" + input + "' is not an input of domain '" + d.domain + "' (its inputs: " + join(inputs) + ")");
    if (!used_inputs.insert(input).second) where.fail(key, "input '" + input + "' is used twice");
    return i;
  };
  d.output_inputs = t.string_list("inputs");
  for (const auto& input : d.output_inputs) d.output_input_indices.push_back(use_input(t, "inputs", input));
  if (d.output_inputs.size() != d.outputs.size())
    t.fail("inputs", std::to_string(d.outputs.size()) + " outputs need as many output-driven inputs, got " +
                         std::to_string(d.output_inputs.size()));

  for (TableReader& v : t.tables("virtual_compliance", false)) {
    check_keys(v, {"input", "coordinate", "damping"});
    VirtualComplianceDescription vc;
    vc.input = v.string("input");
    vc.input_index = use_input(v, "input", vc.input);
    const toml::node* node = v.raw().get("coordinate");
    vc.coordinate_name = node && node->is_string() ? *node->value<std::string>() : "coordinate";
    vc.coordinate = v.combination("coordinate", n, resolver);
    vc.damping = v.optional_number("damping").value_or(0.0);
    if (vc.damping < 0.0) v.fail("damping", "must be >= 0");
    d.virtual_compliance.push_back(std::move(vc));
  }
  if (used_inputs.size() != inputs.size()) {
    std::vector<std::string> unused;
    for (const auto& i : inputs)
      if (!used_inputs.count(i)) unused.push_back(i);
    t.fail_here("every input of domain '" + d.domain + "' must be driven by an output or a virtual compliance; unused: " +
                join(unused));
  }

  if (t.has("subphases")) {
    d.subphases = t.string_list("subphases");
    std::set<std::string> unique(d.subphases.begin(), d.subphases.end());
    if (d.subphases.empty()) t.fail("subphases", "give at least one subphase name, or omit the key");
    if (unique.size() != d.subphases.size()) t.fail("subphases", "subphase names must be distinct");
  } else {
    t.mark_used("subphases");
    d.subphases = {d.domain};
  }

  if (auto c = t.optional_table("clearance")) {
    check_keys(*c, {"point", "height"});
    ClearanceDescription cl;
    cl.point = c->string("point");
    if (robot.point_index(cl.point) < 0) c->fail("point", "unknown point '" + cl.point + "'");
    cl.height = c->number("height");
    if (!(cl.height >= 0.0)) c->fail("height", "must be >= 0");
    d.clearance = cl;
  }
  d.phase_margin = t.optional_number("phase_margin").value_or(0.5);
  if (!positive_finite(d.phase_margin)) t.fail("phase_margin", "must be > 0");
  return d;
}

FallLimitDescription read_fall_limit(TableReader& t, const robot::RobotDescription& robot, const HybridModelInfo& hybrid,
                                     const robot::detail::CombinationResolver& resolver) {
  check_keys(t, {"name", "coordinate", "point", "lower", "upper", "domains"});
  FallLimitDescription f;
  f.name = t.string("name");
  const bool has_point = t.has("point"), has_coordinate = t.has("coordinate");
  if (has_point == has_coordinate) t.fail_here("give exactly one of 'coordinate' (a combination) and 'point' (its height)");
  if (has_point) {
    f.point = t.string("point");
    if (robot.point_index(f.point) < 0) t.fail("point", "unknown point '" + f.point + "'");
    t.mark_used("coordinate");
  } else {
    f.combination = t.combination("coordinate", robot.num_coordinates(), resolver);
    t.mark_used("point");
  }
  f.lower = t.optional_number("lower");
  f.upper = t.optional_number("upper");
  if (!f.lower && !f.upper) t.fail_here("a fall limit needs 'lower', 'upper' or both");
  if (f.lower && f.upper && !(*f.lower < *f.upper)) t.fail("upper", "must exceed lower");
  if (t.has("domains")) {
    f.domains = t.string_list("domains");
    for (const auto& name : f.domains) {
      bool known = false;
      for (const auto& d : hybrid.domains) known = known || d.name == name;
      if (!known) t.fail("domains", "unknown hybrid-model domain '" + name + "'");
    }
  } else {
    t.mark_used("domains");
  }
  return f;
}

EventParameterDescription read_event_parameter(TableReader& t, const ControllerDescription& c) {
  check_keys(t, {"name", "kind", "domain", "output", "input"});
  EventParameterDescription e;
  e.name = t.string("name");
  const std::string kind = t.string("kind");
  if (kind == "vc_stiffness")
    e.kind = EventParameterDescription::Kind::vc_stiffness;
  else if (kind == "vc_rest")
    e.kind = EventParameterDescription::Kind::vc_rest;
  else if (kind == "output_offset")
    e.kind = EventParameterDescription::Kind::output_offset;
  else if (kind == "switch_offset")
    e.kind = EventParameterDescription::Kind::switch_offset;
  else
    t.fail("kind", "unknown event-parameter kind '" + kind + "' (vc_stiffness, vc_rest, output_offset, switch_offset)");
  e.domain = t.string("domain");
  const bool vc = e.kind == EventParameterDescription::Kind::vc_stiffness ||
                  e.kind == EventParameterDescription::Kind::vc_rest;
  if (vc) {
    const DomainControllerDescription* owner = nullptr;
    for (const auto& d : c.domains)
      for (int j = 0; j < d.num_subphases(); ++j)
        if (d.subphase_domain_name(j) == e.domain) owner = &d;
    if (!owner) t.fail("domain", "no (sub)phase domain named '" + e.domain + "' (vc_* parameters name e.g. stance_compression)");
    e.target = t.string("input");
    bool found = false;
    for (const auto& v : owner->virtual_compliance) found = found || v.input == e.target;
    if (!found) t.fail("input", "'" + e.target + "' is not a virtual-compliance input of '" + owner->domain + "'");
    t.mark_used("output");
  } else {
    const DomainControllerDescription* d = c.find_domain(e.domain);
    if (!d) t.fail("domain", "no controlled domain named '" + e.domain + "'");
    if (e.kind == EventParameterDescription::Kind::output_offset) {
      e.target = t.string("output");
      bool found = false;
      for (const auto& o : d->outputs) found = found || o.name == e.target;
      if (!found) t.fail("output", "'" + e.target + "' is not an output of domain '" + e.domain + "'");
      if (d->degree < 2) t.fail("output", "an output offset moves alpha_k for k >= 2 and needs degree >= 2");
    } else {
      if (d->num_subphases() < 2) t.fail("domain", "domain '" + e.domain + "' has no subphase switch to offset");
      t.mark_used("output");
    }
    t.mark_used("input");
  }
  return e;
}

}  // namespace

ControllerDescription load_controller_description(const std::string& problem_file, const robot::RobotDescription& robot,
                                                  const HybridModelInfo& hybrid) {
  const toml::table root = robot::detail::parse_toml_file(problem_file);
  robot::detail::ParseContext context;
  context.file = problem_file;
  context.parameters = &robot.parameters;
  TableReader top(root, "", context);
  TableReader t = top.table("controller");
  check_keys(t, {"kind", "epsilon", "kp", "kd", "correction_polynomials", "correction_width", "correction_degree",
                 "re_origin", "stick_figure", "path_constraints", "fall_limits", "domains", "event_parameters"});
  const auto resolver = make_resolver(robot);

  ControllerDescription c;
  c.file = problem_file;
  c.kind = t.optional_string("kind").value_or("io_linearization");
  if (index_of(controller_kinds(), c.kind) < 0)
    t.fail("kind", "unknown controller '" + c.kind + "' (known: " + join(controller_kinds()) + ")");
  c.epsilon = t.number("epsilon");
  if (!positive_finite(c.epsilon)) t.fail("epsilon", "must be > 0");
  c.kp = t.number("kp");
  if (!(c.kp >= 0.0)) t.fail("kp", "must be >= 0");
  c.kd = t.number("kd");
  if (!(c.kd >= 0.0)) t.fail("kd", "must be >= 0");
  c.correction_polynomials = t.optional_boolean("correction_polynomials").value_or(true);
  c.correction_width = t.optional_number("correction_width").value_or(0.5);
  if (!positive_finite(c.correction_width)) t.fail("correction_width", "must be > 0");
  const double degree = t.optional_number("correction_degree").value_or(4.0);
  if (degree != std::floor(degree) || degree < 3 || degree > 10)
    t.fail("correction_degree", "must be an integer between 3 and 10");
  c.correction_degree = static_cast<int>(degree);

  {
    TableReader r = t.table("re_origin");
    check_keys(r, {"coordinate", "guard", "point"});
    c.horizontal_coordinate = r.string("coordinate");
    c.horizontal_index = robot.coordinate_index(c.horizontal_coordinate);
    if (c.horizontal_index < 0) r.fail("coordinate", "unknown coordinate '" + c.horizontal_coordinate + "'");
    c.re_origin_guard = r.string("guard");
    bool found = false;
    std::vector<std::string> all_guards;
    for (const auto& d : hybrid.domains)
      for (const auto& g : d.guards) {
        found = found || g == c.re_origin_guard;
        all_guards.push_back(g);
      }
    if (!found) r.fail("guard", "unknown guard '" + c.re_origin_guard + "' (the hybrid model has: " + join(all_guards) + ")");
    c.re_origin_point = r.string("point");
    if (robot.point_index(c.re_origin_point) < 0) r.fail("point", "unknown point '" + c.re_origin_point + "'");
  }

  if (t.has("stick_figure")) {
    c.stick_figure_points = t.string_list("stick_figure");
    for (const auto& p : c.stick_figure_points)
      if (robot.point_index(p) < 0) t.fail("stick_figure", "unknown point '" + p + "'");
  } else {
    t.mark_used("stick_figure");
    for (const auto& p : robot.points) c.stick_figure_points.push_back(p.name);
  }

  if (auto pc = t.optional_table("path_constraints")) {
    check_keys(*pc, {"min_normal_force", "friction_coefficient", "min_phase_rate"});
    c.path.min_normal_force = pc->optional_number("min_normal_force").value_or(0.0);
    c.path.friction_coefficient = pc->optional_number("friction_coefficient").value_or(1.0);
    if (!positive_finite(c.path.friction_coefficient)) pc->fail("friction_coefficient", "must be > 0");
    c.path.min_phase_rate = pc->optional_number("min_phase_rate").value_or(0.0);
  }

  for (TableReader& f : t.tables("fall_limits", false)) c.fall_limits.push_back(read_fall_limit(f, robot, hybrid, resolver));

  for (TableReader& d : t.tables("domains", true)) {
    DomainControllerDescription dc = read_domain(d, robot, hybrid, resolver);
    if (c.find_domain(dc.domain)) d.fail("domain", "domain '" + dc.domain + "' has two controllers");
    c.domains.push_back(std::move(dc));
  }
  for (const auto& hd : hybrid.domains)
    if (!c.find_domain(hd.name))
      t.fail("domains", "hybrid-model domain '" + hd.name + "' has no controller ([[controller.domains]] with domain = \"" +
                            hd.name + "\")");
  // Closed-loop domains are listed in hybrid-model order.
  std::sort(c.domains.begin(), c.domains.end(),
            [](const auto& a, const auto& b) { return a.hybrid_domain < b.hybrid_domain; });

  std::set<std::string> beta_names;
  for (TableReader& e : t.tables("event_parameters", false)) {
    EventParameterDescription ep = read_event_parameter(e, c);
    if (!beta_names.insert(ep.name).second) e.fail("name", "event parameter '" + ep.name + "' is defined twice");
    c.event_parameters.push_back(std::move(ep));
  }
  return c;
}

}  // namespace gait::hzd
