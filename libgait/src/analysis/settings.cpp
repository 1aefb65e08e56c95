#include "gait/analysis/settings.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "gait/errors.hpp"

namespace gait::analysis {

namespace {

/// Strict reader of one TOML table: typed getters with file:line messages, unknown keys rejected.
class Reader {
 public:
  Reader(const toml::table& table, std::string path, std::string origin)
      : table_(table), path_(std::move(path)), origin_(std::move(origin)) {}

  [[noreturn]] void fail(const toml::node* node, const std::string& key, const std::string& reason) const {
    std::ostringstream s;
    s << origin_;
    const auto* where = node ? node : static_cast<const toml::node*>(&table_);
    if (where->source().begin.line > 0) s << ":" << where->source().begin.line;
    s << ": " << (path_.empty() ? key : path_ + "." + key) << ": " << reason;
    throw DataError(s.str());
  }

  void allow(const std::set<std::string>& keys) const {
    for (const auto& [k, v] : table_) {
      const std::string key(k.str());
      if (!keys.count(key)) {
        std::string known;
        for (const auto& a : keys) known += (known.empty() ? "" : ", ") + a;
        fail(&v, key, "unknown key (known: " + known + ")");
      }
    }
  }

  bool has(const std::string& key) const { return table_.contains(key); }
  const toml::node* node(const std::string& key) const { return table_.get(key); }

  double number(const toml::node& n, const std::string& key) const {
    if (const auto* f = n.as_floating_point()) return f->get();
    if (const auto* i = n.as_integer()) return static_cast<double>(i->get());
    fail(&n, key, "expected a number");
  }
  double number(const std::string& key, double fallback) const {
    const auto* n = node(key);
    return n ? number(*n, key) : fallback;
  }
  int integer(const std::string& key, int fallback) const {
    const auto* n = node(key);
    if (!n) return fallback;
    const auto* i = n->as_integer();
    if (!i) fail(n, key, "expected an integer");
    return static_cast<int>(i->get());
  }
  bool boolean(const std::string& key, bool fallback) const {
    const auto* n = node(key);
    if (!n) return fallback;
    const auto* b = n->as_boolean();
    if (!b) fail(n, key, "expected true or false");
    return b->get();
  }
  std::string string(const std::string& key, const std::string& fallback) const {
    const auto* n = node(key);
    if (!n) return fallback;
    const auto* s = n->as_string();
    if (!s) fail(n, key, "expected a string");
    return s->get();
  }
  std::string required_string(const std::string& key) const {
    if (!has(key)) fail(nullptr, key, "missing");
    return string(key, "");
  }
  std::vector<std::string> strings(const std::string& key) const {
    std::vector<std::string> out;
    const auto* n = node(key);
    if (!n) return out;
    const auto* a = n->as_array();
    if (!a) fail(n, key, "expected an array of strings");
    for (const auto& e : *a) {
      const auto* s = e.as_string();
      if (!s) fail(&e, key, "expected an array of strings");
      out.push_back(s->get());
    }
    return out;
  }
  /// A number or an array of numbers.
  std::vector<double> numbers(const std::string& key) const {
    std::vector<double> out;
    const auto* n = node(key);
    if (!n) return out;
    if (const auto* a = n->as_array()) {
      for (const auto& e : *a) out.push_back(number(e, key));
    } else {
      out.push_back(number(*n, key));
    }
    return out;
  }
  std::pair<double, double> interval(const toml::node& n, const std::string& key) const {
    const auto* a = n.as_array();
    if (!a || a->size() != 2) fail(&n, key, "expected [lower, upper]");
    const double lo = number(*a->get(0), key), hi = number(*a->get(1), key);
    if (!(lo <= hi)) fail(&n, key, "lower bound above upper bound");
    return {lo, hi};
  }
  Reader sub(const std::string& key) const {
    const auto* n = node(key);
    const auto* t = n ? n->as_table() : nullptr;
    if (!t) fail(n, key, "expected a table");
    return Reader(*t, path_.empty() ? key : path_ + "." + key, origin_);
  }
  const toml::table& table() const { return table_; }
  const std::string& path() const { return path_; }
  const std::string& origin() const { return origin_; }

 private:
  const toml::table& table_;
  std::string path_;
  std::string origin_;
};

StabilitySettings read_stability(const Reader& r) {
  r.allow({"section", "settle_steps", "settle_tolerance"});
  StabilitySettings s;
  s.section = r.string("section", s.section);
  if (r.has("section")) {
    try {
      s.section = canonical_section_name(s.section);
    } catch (const ConfigError& e) {
      r.fail(r.node("section"), "section", e.what());
    }
  }
  s.settle_steps = r.integer("settle_steps", s.settle_steps);
  if (s.settle_steps < 0) r.fail(r.node("settle_steps"), "settle_steps", "must be ≥ 0");
  s.settle_tolerance = r.number("settle_tolerance", s.settle_tolerance);
  if (!(s.settle_tolerance > 0)) r.fail(r.node("settle_tolerance"), "settle_tolerance", "must be > 0");
  return s;
}

BetaSettings read_beta(const Reader& r) {
  r.allow({"parameters", "Q", "R", "limits"});
  BetaSettings b;
  b.parameters = r.strings("parameters");
  b.Q = r.numbers("Q");
  b.R = r.numbers("R");
  for (double v : b.Q)
    if (!(v >= 0)) r.fail(r.node("Q"), "Q", "weights must be ≥ 0");
  for (double v : b.R)
    if (!(v > 0)) r.fail(r.node("R"), "R", "weights must be > 0");
  if (r.has("limits")) {
    const Reader l = r.sub("limits");
    for (const auto& [k, v] : l.table()) b.limits.emplace_back(std::string(k.str()), l.interval(v, std::string(k.str())));
  }
  return b;
}

GammaTerm read_gamma_term(const Reader& r) {
  r.allow({"name", "measurement", "targets", "gain", "side", "limits"});
  GammaTerm t;
  t.name = r.required_string("name");
  t.measurement = r.required_string("measurement");
  t.targets = r.strings("targets");
  if (t.targets.empty()) r.fail(nullptr, "targets", "give at least one parameter entry");
  if (!r.has("gain")) r.fail(nullptr, "gain", "missing");
  t.gain = r.number("gain", 0.0);
  try {
    t.side = parse_gamma_side(r.string("side", "both"));
  } catch (const ConfigError& e) {
    r.fail(r.node("side"), "side", e.what());
  }
  if (const auto* n = r.node("limits")) {
    const auto [lo, hi] = r.interval(*n, "limits");
    if (!(lo <= 0 && 0 <= hi)) r.fail(n, "limits", "must contain 0");
    t.lower = lo;
    t.upper = hi;
  }
  return t;
}

ValidationCase read_case(const Reader& r) {
  ValidationCase c;
  c.name = r.required_string("name");
  c.kind = r.required_string("kind");
  auto& p = c.perturbation;
  if (c.kind == "nominal") {
    r.allow({"name", "kind"});
  } else if (c.kind == "coordinate") {
    r.allow({"name", "kind", "coordinate", "delta", "delta_deg"});
    p.kind = Perturbation::Kind::coordinate;
    p.coordinate = r.required_string("coordinate");
    p.delta = r.has("delta_deg") ? r.number("delta_deg", 0) * 3.14159265358979323846 / 180.0 : r.number("delta", 0);
  } else if (c.kind == "speed") {
    r.allow({"name", "kind", "coordinate", "delta", "relative"});
    p.kind = Perturbation::Kind::speed;
    p.coordinate = r.required_string("coordinate");
    p.delta = r.number("delta", 0);
    p.relative = r.number("relative", 0);
  } else if (c.kind == "impact") {
    r.allow({"name", "kind", "coordinate", "move", "delta", "delta_deg"});
    p.kind = Perturbation::Kind::impact;
    p.coordinate = r.required_string("coordinate");
    p.move = r.string("move", "");
    p.delta = r.has("delta_deg") ? r.number("delta_deg", 0) * 3.14159265358979323846 / 180.0 : r.number("delta", 0);
  } else if (c.kind == "push") {
    r.allow({"name", "kind", "point", "impulse"});
    p.kind = Perturbation::Kind::push;
    p.point = r.required_string("point");
    const auto v = r.numbers("impulse");
    if (v.size() != 2) r.fail(r.node("impulse"), "impulse", "expected [x, z] in N s");
    p.impulse = Eigen::Vector2d(v[0], v[1]);
  } else if (c.kind == "body_mass") {
    r.allow({"name", "kind", "body", "scale"});
    c.body = r.required_string("body");
    c.scale = r.number("scale", 1.0);
    if (!(c.scale > 0)) r.fail(r.node("scale"), "scale", "must be > 0");
  } else if (c.kind == "spring_stiffness") {
    r.allow({"name", "kind", "springs", "scale"});
    c.springs = r.strings("springs");
    c.scale = r.number("scale", 1.0);
    if (!(c.scale > 0)) r.fail(r.node("scale"), "scale", "must be > 0");
  } else if (c.kind == "cable") {
    r.allow({"name", "kind", "stiffness", "corrected"});
    c.model.cable_stiffness = r.number("stiffness", 0.0);
    if (!(c.model.cable_stiffness > 0)) r.fail(r.node("stiffness"), "stiffness", "must be > 0");
    c.model.cable_corrected = r.boolean("corrected", false);
  } else if (c.kind == "ground") {
    r.allow({"name", "kind", "height"});
    if (!r.has("height")) r.fail(nullptr, "height", "missing");
    c.model.ground_height = r.number("height", 0.0);
  } else {
    r.fail(r.node("kind"), "kind",
           "'" + c.kind + "' is not nominal, coordinate, speed, impact, push, body_mass, spring_stiffness, cable or ground");
  }
  return c;
}

ValidationSettings read_validation(const Reader& r, bool* has_cases) {
  r.allow({"steps", "tolerance", "configurations", "cases"});
  ValidationSettings v;
  v.steps = r.integer("steps", v.steps);
  if (v.steps < 1) r.fail(r.node("steps"), "steps", "must be ≥ 1");
  v.tolerance = r.number("tolerance", v.tolerance);
  if (!(v.tolerance > 0)) r.fail(r.node("tolerance"), "tolerance", "must be > 0");
  for (const auto& name : r.strings("configurations")) {
    try {
      v.configurations.push_back(parse_loop_configuration(name));
    } catch (const ConfigError& e) {
      r.fail(r.node("configurations"), "configurations", e.what());
    }
  }
  if (const auto* n = r.node("cases")) {
    const auto* a = n->as_array();
    if (!a) r.fail(n, "cases", "expected [[validation.cases]] tables");
    std::set<std::string> names;
    for (const auto& e : *a) {
      const auto* t = e.as_table();
      if (!t) r.fail(&e, "cases", "expected [[validation.cases]] tables");
      ValidationCase c = read_case(Reader(*t, r.path() + ".cases", r.origin()));
      if (!names.insert(c.name).second) r.fail(&e, "cases", "case name '" + c.name + "' repeated");
      v.cases.push_back(std::move(c));
    }
    if (has_cases) *has_cases = true;
  }
  return v;
}

toml::table parse(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    std::ostringstream s;
    s << origin << ":" << e.source().begin.line << ": " << e.description();
    throw DataError(s.str());
  }
}

}  // namespace

LoopConfiguration parse_loop_configuration(const std::string& name) {
  if (name == "none") return {"none", false, false};
  if (name == "beta") return {"beta", true, false};
  if (name == "gamma") return {"gamma", false, true};
  if (name == "beta+gamma" || name == "gamma+beta") return {"beta+gamma", true, true};
  throw ConfigError("outer-loop configuration '" + name + "' is not none, beta, gamma or beta+gamma");
}

std::vector<ValidationCase> default_validation_cases(const hzd::ClosedLoop& closed_loop,
                                                     const std::vector<std::string>& coordinates,
                                                     const Eigen::VectorXd& fixed_point) {
  std::vector<ValidationCase> cases;
  ValidationCase nominal;
  nominal.name = "nominal";
  nominal.kind = "nominal";
  cases.push_back(nominal);
  for (const double percent : {2.5, 5.0, 10.0})
    for (const double sign : {1.0, -1.0}) {
      ValidationCase c;
      c.kind = "speed";
      std::ostringstream name;
      name << "speed_" << (sign > 0 ? "plus_" : "minus_") << percent << "pct";
      c.name = name.str();
      c.perturbation.kind = Perturbation::Kind::speed;
      c.perturbation.coordinate = closed_loop.description().horizontal_coordinate;
      c.perturbation.relative = 0.01 * percent * sign;
      cases.push_back(c);
    }
  for (size_t i = 0; i < coordinates.size(); ++i)
    for (const double sign : {1.0, -1.0}) {
      ValidationCase c;
      c.kind = "coordinate";
      c.name = coordinates[i] + (sign > 0 ? "_plus" : "_minus");
      c.perturbation.kind = Perturbation::Kind::coordinate;
      c.perturbation.coordinate = coordinates[i];
      const double value = i < static_cast<size_t>(fixed_point.size()) ? fixed_point[static_cast<Eigen::Index>(i)] : 0.0;
      c.perturbation.delta = sign * (0.02 + 0.02 * std::abs(value));
      cases.push_back(c);
    }
  return cases;
}

std::vector<LoopConfiguration> default_configurations(bool with_gamma) {
  std::vector<LoopConfiguration> out{parse_loop_configuration("none"), parse_loop_configuration("beta")};
  if (with_gamma) {
    out.push_back(parse_loop_configuration("gamma"));
    out.push_back(parse_loop_configuration("beta+gamma"));
  }
  return out;
}

std::string default_section(const hzd::ClosedLoop& closed_loop) {
  for (int d = 0; d < closed_loop.num_domains(); ++d)
    for (int g = 0; g < closed_loop.num_guards(d); ++g)
      if (closed_loop.guard_name(d, g).rfind("switch_to_", 0) == 0) return "sc_sd";
  return "touchdown";
}

AnalysisSettings parse_analysis_settings(const std::string& text, const std::string& origin) {
  const toml::table root = parse(text, origin);
  const Reader top(root, "", origin);
  AnalysisSettings s;
  if (top.has("stability")) s.stability = read_stability(top.sub("stability"));
  if (top.has("outer_loop")) {
    const Reader o = top.sub("outer_loop");
    o.allow({"beta", "gamma"});
    if (o.has("beta")) s.beta = read_beta(o.sub("beta"));
    if (const auto* n = o.node("gamma")) {
      const auto* a = n->as_array();
      if (!a) o.fail(n, "gamma", "expected [[outer_loop.gamma]] tables");
      for (const auto& e : *a) {
        const auto* t = e.as_table();
        if (!t) o.fail(&e, "gamma", "expected [[outer_loop.gamma]] tables");
        s.gamma.terms.push_back(read_gamma_term(Reader(*t, "outer_loop.gamma", origin)));
      }
    }
  }
  if (top.has("validation")) s.validation = read_validation(top.sub("validation"), &s.has_validation_cases);
  return s;
}

AnalysisSettings apply_campaign_file(const AnalysisSettings& base, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw NoInputError("campaign file '" + path + "' cannot be read");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const toml::table root = parse(buffer.str(), path);
  const Reader top(root, "", path);
  top.allow({"validation", "stability", "outer_loop"});
  if (!top.has("validation")) top.fail(nullptr, "validation", "a campaign file needs a [validation] section");
  const AnalysisSettings file = parse_analysis_settings(buffer.str(), path);
  AnalysisSettings out = base;
  if (top.has("stability")) out.stability = file.stability;
  if (top.has("outer_loop")) {
    const Reader o = top.sub("outer_loop");
    if (o.has("beta")) out.beta = file.beta;
    if (o.has("gamma")) out.gamma = file.gamma;
  }
  out.validation = file.validation;
  out.has_validation_cases = file.has_validation_cases;
  return out;
}

ValidationSettings load_campaign(const std::string& path, bool* has_cases) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw NoInputError("campaign file '" + path + "' cannot be read");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const toml::table root = parse(buffer.str(), path);
  const Reader top(root, "", path);
  top.allow({"validation", "stability", "outer_loop"});
  if (!top.has("validation")) top.fail(nullptr, "validation", "a campaign file needs a [validation] section");
  ValidationSettings v = read_validation(top.sub("validation"), has_cases);
  return v;
}

EventLqrSettings event_lqr_settings(const BetaSettings& beta, const PeriodicOrbit& orbit) {
  EventLqrSettings s;
  s.parameters = beta.parameters;
  // The states and parameters the design will have (same rules as design_event_lqr).
  std::vector<std::string> used;
  if (beta.parameters.empty()) {
    used = orbit.parameter_names;
  } else {
    for (const auto& p : beta.parameters) used.push_back(p.rfind("beta.", 0) == 0 ? p : "beta." + p);
  }
  int remembered = 0;
  for (const auto& u : used) {
    const auto it = std::find(orbit.parameter_names.begin(), orbit.parameter_names.end(), u);
    if (it == orbit.parameter_names.end()) continue;  // design_event_lqr reports it
    const int pos = static_cast<int>(it - orbit.parameter_names.begin());
    if (std::find(orbit.section_moving_parameters.begin(), orbit.section_moving_parameters.end(), pos) !=
        orbit.section_moving_parameters.end())
      ++remembered;
  }
  const int N = static_cast<int>(orbit.coordinate_names.size());
  const int Nx = N + remembered;
  const int P = static_cast<int>(used.size());
  if (beta.Q.size() == 1) {
    s.Q = Eigen::MatrixXd::Zero(Nx, Nx);
    s.Q.topLeftCorner(N, N) = beta.Q[0] * Eigen::MatrixXd::Identity(N, N);
  } else if (!beta.Q.empty()) {
    if (static_cast<int>(beta.Q.size()) != Nx)
      throw ConfigError("Γ^β: Q has " + std::to_string(beta.Q.size()) + " diagonal entries, the design has " +
                        std::to_string(Nx) + " states");
    s.Q = Eigen::Map<const Eigen::VectorXd>(beta.Q.data(), Nx).asDiagonal();
  }
  if (beta.R.size() == 1) {
    s.R = beta.R[0] * Eigen::MatrixXd::Identity(P, P);
  } else if (!beta.R.empty()) {
    if (static_cast<int>(beta.R.size()) != P)
      throw ConfigError("Γ^β: R has " + std::to_string(beta.R.size()) + " diagonal entries, the design has " +
                        std::to_string(P) + " parameters");
    s.R = Eigen::Map<const Eigen::VectorXd>(beta.R.data(), P).asDiagonal();
  }
  if (!beta.limits.empty()) {
    s.lower = Eigen::VectorXd::Constant(P, -std::numeric_limits<double>::infinity());
    s.upper = Eigen::VectorXd::Constant(P, std::numeric_limits<double>::infinity());
    for (const auto& [name, range] : beta.limits) {
      const std::string full = name.rfind("beta.", 0) == 0 ? name : "beta." + name;
      const auto it = std::find(used.begin(), used.end(), full);
      if (it == used.end()) throw ConfigError("Γ^β limits: '" + name + "' is not one of the event parameters used");
      s.lower[it - used.begin()] = range.first;
      s.upper[it - used.begin()] = range.second;
    }
  }
  return s;
}

}  // namespace gait::analysis
