#include "gait/hzd/gait.hpp"

#include <cmath>
#include <iomanip>
#include <sstream>

#include "gait/errors.hpp"
#include "problem_reader.hpp"

namespace gait::hzd {

using robot::detail::TableReader;

namespace {

std::vector<double> number_array(TableReader& t, const std::string& key, int expected) {
  const toml::node& node = t.require(key);
  const toml::array* array = node.as_array();
  if (!array) t.fail(key, "expected an array of " + std::to_string(expected) + " numbers, got " + robot::detail::describe_type(node));
  if (static_cast<int>(array->size()) != expected)
    t.fail(key, "expected " + std::to_string(expected) + " numbers, got " + std::to_string(array->size()));
  std::vector<double> out;
  for (size_t i = 0; i < array->size(); ++i) {
    const toml::node& e = *array->get(i);
    double v = 0.0;
    if (e.is_integer())
      v = static_cast<double>(*e.value<int64_t>());
    else if (e.is_floating_point())
      v = *e.value<double>();
    else
      t.fail(key, "entry " + std::to_string(i) + ": expected a number, got " + robot::detail::describe_type(e));
    if (!std::isfinite(v)) t.fail(key, "entry " + std::to_string(i) + " must be finite");
    out.push_back(v);
  }
  return out;
}

/// Reads { name = number, ... } in file order.
std::vector<std::pair<std::string, double>> named_numbers(TableReader& parent, const std::string& key,
                                                          const robot::RobotDescription& robot) {
  std::vector<std::pair<std::string, double>> out;
  TableReader t = parent.table(key);
  for (auto&& [name_key, node] : t.raw()) {
    const std::string name(name_key.str());
    if (robot.coordinate_index(name) < 0 && robot.defined_coordinates.find(name) == robot.defined_coordinates.end())
      t.fail(name, "unknown coordinate '" + name + "'");
    out.emplace_back(name, t.number(name));
  }
  return out;
}

}  // namespace

Gait load_gait(const std::string& file, const std::string& section, const ClosedLoop& closed_loop) {
  const toml::table root = robot::detail::parse_toml_file(file);
  robot::detail::ParseContext context;
  context.file = file;
  const auto& robot = closed_loop.plant().description();
  context.parameters = &robot.parameters;
  TableReader top(root, "", context);
  TableReader g = top.table(section);
  check_keys(g, {"domains", "event_parameters", "initial_state"});
  const ParameterLayout& layout = closed_loop.parameter_layout();
  Gait gait;
  gait.parameters = Eigen::VectorXd::Constant(layout.size(), std::nan(""));

  TableReader domains = g.table("domains");
  std::vector<const char*> domain_keys;
  for (const auto& d : closed_loop.description().domains) domain_keys.push_back(d.domain.c_str());
  for (auto&& [key, node] : domains.raw()) {
    bool known = false;
    for (const char* k : domain_keys) known = known || key.str() == k;
    if (!known) domains.fail(key.str(), "no controlled domain named '" + std::string(key.str()) + "'");
  }
  for (const auto& dc : closed_loop.description().domains) {
    TableReader d = domains.table(dc.domain);
    check_keys(d, {"theta", "alpha", "switch", "virtual_compliance"});
    const std::vector<double> theta = number_array(d, "theta", 2);
    if (theta[0] == theta[1]) d.fail("theta", "theta_plus and theta_minus must differ");
    gait.parameters[layout.entry("theta." + dc.domain + ".plus")] = theta[0];
    gait.parameters[layout.entry("theta." + dc.domain + ".minus")] = theta[1];

    TableReader alpha = d.table("alpha");
    for (auto&& [key, node] : alpha.raw()) {
      bool known = false;
      for (const auto& o : dc.outputs) known = known || key.str() == o.name;
      if (!known) alpha.fail(key.str(), "'" + std::string(key.str()) + "' is not an output of domain '" + dc.domain + "'");
    }
    for (const auto& o : dc.outputs) {
      const std::vector<double> a = number_array(alpha, o.name, dc.degree + 1);
      for (int k = 0; k <= dc.degree; ++k)
        gait.parameters[layout.entry("alpha." + dc.domain + "." + o.name + "." + std::to_string(k))] = a[static_cast<size_t>(k)];
    }

    if (dc.num_subphases() > 1) {
      TableReader sw = d.table("switch");
      for (auto&& [key, node] : sw.raw()) {
        bool known = false;
        for (int j = 1; j < dc.num_subphases(); ++j) known = known || key.str() == dc.subphases[static_cast<size_t>(j)];
        if (!known) sw.fail(key.str(), "no later subphase named '" + std::string(key.str()) + "' (the first subphase has no switch)");
      }
      for (int j = 1; j < dc.num_subphases(); ++j)
        gait.parameters[layout.entry("switch." + dc.domain + "." + dc.subphases[static_cast<size_t>(j)])] =
            sw.number(dc.subphases[static_cast<size_t>(j)]);
    } else if (d.has("switch")) {
      d.fail("switch", "domain '" + dc.domain + "' has a single subphase: no switch");
    }

    if (!dc.virtual_compliance.empty()) {
      TableReader vc = d.table("virtual_compliance");
      for (auto&& [key, node] : vc.raw()) {
        bool known = false;
        for (const auto& s : dc.subphases) known = known || key.str() == s;
        if (!known) vc.fail(key.str(), "no subphase named '" + std::string(key.str()) + "' in domain '" + dc.domain + "'");
      }
      for (int j = 0; j < dc.num_subphases(); ++j) {
        const std::string& sub = dc.subphases[static_cast<size_t>(j)];
        TableReader sv = vc.table(sub);
        for (auto&& [key, node] : sv.raw()) {
          bool known = false;
          for (const auto& v : dc.virtual_compliance) known = known || key.str() == v.input;
          if (!known) sv.fail(key.str(), "'" + std::string(key.str()) + "' is not a virtual-compliance input");
        }
        for (const auto& v : dc.virtual_compliance) {
          TableReader entry = sv.table(v.input);
          check_keys(entry, {"stiffness", "rest"});
          const std::string block = "vc." + dc.subphase_domain_name(j) + "." + v.input;
          gait.parameters[layout.entry(block + ".stiffness")] = entry.number("stiffness");
          gait.parameters[layout.entry(block + ".rest")] = entry.number("rest");
        }
      }
    } else if (d.has("virtual_compliance")) {
      d.fail("virtual_compliance", "domain '" + dc.domain + "' has no virtual-compliance input");
    }
  }

  for (const auto& e : closed_loop.description().event_parameters) gait.parameters[layout.entry("beta." + e.name)] = 0.0;
  if (auto ev = g.optional_table("event_parameters")) {
    for (auto&& [key, node] : ev->raw()) {
      const auto index = layout.find_entry("beta." + std::string(key.str()));
      if (!index) ev->fail(key.str(), "no event parameter named '" + std::string(key.str()) + "' in [controller]");
      gait.parameters[*index] = ev->number(key.str());
    }
  }

  if (auto s = g.optional_table("initial_state")) {
    check_keys(*s, {"domain", "theta", "theta_rate", "free", "free_rates", "guess", "q", "dq"});
    InitialStateSpec spec;
    spec.domain = s->string("domain");
    if (closed_loop.domain_index(spec.domain) < 0) {
      std::string known;
      for (int d = 0; d < closed_loop.num_domains(); ++d) known += (d ? ", " : "") + closed_loop.domain_name(d);
      s->fail("domain", "unknown closed-loop domain '" + spec.domain + "' (domains: " + known + ")");
    }
    const int n = robot.num_coordinates();
    if (s->has("q") || s->has("dq")) {
      spec.on_zero_dynamics = false;
      for (const char* k : {"theta", "theta_rate", "free", "free_rates", "guess"})
        if (s->has(k)) s->fail(k, "give either the full state (q, dq) or the zero-dynamics state, not both");
      spec.q = Eigen::VectorXd::Constant(n, std::nan(""));
      spec.dq = spec.q;
      for (const char* key : {"q", "dq"}) {
        TableReader t = s->table(key);
        Eigen::VectorXd& target = std::string(key) == "q" ? spec.q : spec.dq;
        for (auto&& [name_key, node] : t.raw()) {
          const int i = robot.coordinate_index(std::string(name_key.str()));
          if (i < 0) t.fail(name_key.str(), "unknown coordinate '" + std::string(name_key.str()) + "'");
          target[i] = t.number(name_key.str());
        }
        for (int i = 0; i < n; ++i)
          if (std::isnan(target[i])) t.fail_here("missing coordinate '" + robot.coordinates[static_cast<size_t>(i)].name + "'");
      }
    } else {
      spec.theta = s->number("theta");
      spec.theta_rate = s->number("theta_rate");
      if (s->has("free")) spec.free = named_numbers(*s, "free", robot);
      if (s->has("free_rates")) spec.free_rates = named_numbers(*s, "free_rates", robot);
      if (s->has("guess")) spec.guess = named_numbers(*s, "guess", robot);
    }
    gait.initial_state = spec;
  }

  for (Eigen::Index i = 0; i < gait.parameters.size(); ++i)
    if (std::isnan(gait.parameters[i]))
      g.fail_here("no value for parameter '" + layout.entry_name(static_cast<int>(i)) + "'");
  return gait;
}

std::pair<int, Eigen::VectorXd> initial_state(const ClosedLoop& closed_loop, const Gait& gait) {
  if (!gait.initial_state) throw DataError("the gait has no [initial_state]");
  const InitialStateSpec& spec = *gait.initial_state;
  const int d = closed_loop.domain_index(spec.domain);
  if (d < 0) throw DataError("initial state: unknown domain '" + spec.domain + "'");
  if (!spec.on_zero_dynamics) return {d, closed_loop.make_state(d, spec.q, spec.dq, gait.parameters)};
  const auto& robot = closed_loop.plant().description();
  const int n = robot.num_coordinates();
  Eigen::VectorXd guess = Eigen::VectorXd::Zero(n);
  // Limit midpoints are a configuration the robot file calls reasonable.
  for (const auto& limit : robot.limits) {
    int only = -1, count = 0;
    for (int k = 0; k < n; ++k)
      if (limit.coordinate.coefficients[k] != 0.0) {
        only = k;
        ++count;
      }
    if (count == 1 && limit.coordinate.coefficients[only] == 1.0 && limit.coordinate.offset == 0.0)
      guess[only] = 0.5 * (limit.lower + limit.upper);
  }
  for (const auto& [name, value] : spec.guess) {
    const int i = robot.coordinate_index(name);
    if (i < 0) throw DataError("initial state guess: '" + name + "' must be a generalised coordinate");
    guess[i] = value;
  }
  return {d, closed_loop.state_on_zero_dynamics(d, gait.parameters, spec.theta, spec.theta_rate, spec.free, spec.free_rates,
                                                guess)};
}

std::string format_gait(const ClosedLoop& closed_loop, const Eigen::VectorXd& p, const std::string& section,
                        const Eigen::VectorXd* x0, int domain) {
  const ParameterLayout& layout = closed_loop.parameter_layout();
  if (p.size() != layout.size()) throw ConfigError("format_gait: parameter vector has the wrong size");
  std::ostringstream out;
  out << std::setprecision(17);
  auto value = [&](const std::string& name) { return p[layout.entry(name)]; };
  for (const auto& dc : closed_loop.description().domains) {
    out << "[" << section << ".domains." << dc.domain << "]\n";
    out << "theta = [" << value("theta." + dc.domain + ".plus") << ", " << value("theta." + dc.domain + ".minus") << "]\n";
    if (dc.num_subphases() > 1) {
      out << "switch = { ";
      for (int j = 1; j < dc.num_subphases(); ++j)
        out << (j > 1 ? ", " : "") << dc.subphases[static_cast<size_t>(j)] << " = "
            << value("switch." + dc.domain + "." + dc.subphases[static_cast<size_t>(j)]);
      out << " }\n";
    }
    out << "\n[" << section << ".domains." << dc.domain << ".alpha]\n";
    for (const auto& o : dc.outputs) {
      out << o.name << " = [";
      for (int k = 0; k <= dc.degree; ++k)
        out << (k ? ", " : "") << value("alpha." + dc.domain + "." + o.name + "." + std::to_string(k));
      out << "]\n";
    }
    for (int j = 0; j < dc.num_subphases() && !dc.virtual_compliance.empty(); ++j) {
      out << "\n[" << section << ".domains." << dc.domain << ".virtual_compliance." << dc.subphases[static_cast<size_t>(j)] << "]\n";
      for (const auto& v : dc.virtual_compliance) {
        const std::string block = "vc." + dc.subphase_domain_name(j) + "." + v.input;
        out << v.input << " = { stiffness = " << value(block + ".stiffness") << ", rest = " << value(block + ".rest") << " }\n";
      }
    }
    out << "\n";
  }
  if (!closed_loop.description().event_parameters.empty()) {
    out << "[" << section << ".event_parameters]\n";
    for (const auto& e : closed_loop.description().event_parameters) out << e.name << " = " << value("beta." + e.name) << "\n";
    out << "\n";
  }
  if (x0) {
    const auto& robot = closed_loop.plant().description();
    const int n = robot.num_coordinates();
    if (x0->size() != closed_loop.state_dim()) throw ConfigError("format_gait: state has the wrong size");
    out << "[" << section << ".initial_state]\n";
    out << "domain = \"" << closed_loop.domain_name(domain) << "\"\n";
    out << "q = { ";
    for (int k = 0; k < n; ++k) out << (k ? ", " : "") << robot.coordinates[static_cast<size_t>(k)].name << " = " << (*x0)[k];
    out << " }\n";
    out << "dq = { ";
    for (int k = 0; k < n; ++k) out << (k ? ", " : "") << robot.coordinates[static_cast<size_t>(k)].name << " = " << (*x0)[n + k];
    out << " }\n";
  }
  return out.str();
}

}  // namespace gait::hzd
