#include "gait/io/gait_table.hpp"

#include <cmath>
#include <ctime>
#include <set>
#include <sstream>

#include "gait/errors.hpp"

namespace gait::io {

void NamedVector::add(const std::string& name, double value, const std::string& unit) {
  names.push_back(name);
  units.push_back(unit);
  values.conservativeResize(values.size() + 1);
  values[values.size() - 1] = value;
}

Eigen::Index NamedVector::find(const std::string& name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<Eigen::Index>(i);
  return -1;
}

double NamedVector::at(const std::string& name) const {
  const Eigen::Index i = find(name);
  if (i < 0 || i >= values.size()) throw DataError("no entry named '" + name + "'");
  return values[i];
}

void Limits::add(const std::string& name, double lower_bound, double upper_bound,
                 const std::string& unit) {
  names.push_back(name);
  units.push_back(unit);
  lower.conservativeResize(lower.size() + 1);
  upper.conservativeResize(upper.size() + 1);
  lower[lower.size() - 1] = lower_bound;
  upper[upper.size() - 1] = upper_bound;
}

const Domain* GaitTable::find_domain(const std::string& name) const {
  for (const auto& domain : domains)
    if (domain.name == name) return &domain;
  return nullptr;
}

bool is_valid_group_name(const std::string& name) {
  return !name.empty() && name != "." && name != ".." && name.find('/') == std::string::npos;
}

std::string utc_timestamp() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buffer;
}

namespace {

class Checker {
 public:
  explicit Checker(std::string context) : context_(std::move(context)) {}

  [[noreturn]] void fail(const std::string& where, const std::string& reason) const {
    throw DataError(context_ + ": " + where + ": " + reason);
  }

  void names(const std::string& where, const std::vector<std::string>& list) const {
    std::set<std::string> seen;
    for (const auto& name : list) {
      if (name.empty()) fail(where, "empty name");
      if (!seen.insert(name).second) fail(where, "duplicate name '" + name + "'");
    }
  }

  void group_name(const std::string& where, const std::string& name) const {
    if (!is_valid_group_name(name))
      fail(where, "name '" + name + "' cannot be an HDF5 group name (empty, '.', '..' or contains '/')");
  }

  void count(const std::string& where, std::size_t actual, Eigen::Index expected) const {
    if (static_cast<Eigen::Index>(actual) != expected)
      fail(where, "has " + std::to_string(actual) + " entries, expected " + std::to_string(expected));
  }

  void shape(const std::string& where, const Eigen::MatrixXd& m, Eigen::Index rows,
             Eigen::Index cols) const {
    if (m.rows() != rows || m.cols() != cols)
      fail(where, "is " + std::to_string(m.rows()) + "×" + std::to_string(m.cols()) + ", expected " +
                      std::to_string(rows) + "×" + std::to_string(cols));
  }

  /// Optional block: either absent (0×0) or rows × cols.
  void optional_shape(const std::string& where, const Eigen::MatrixXd& m, Eigen::Index rows,
                      Eigen::Index cols) const {
    if (m.size() == 0 && m.rows() == 0 && m.cols() == 0) return;
    shape(where, m, rows, cols);
  }

  void named_vector(const std::string& where, const NamedVector& v) const {
    count(where + " names", v.names.size(), v.values.size());
    count(where + " units", v.units.size(), v.values.size());
    names(where, v.names);
  }

 private:
  std::string context_;
};

void check_poincare(const Checker& check, const std::string& where, const PoincareAnalysis& map) {
  const auto n = static_cast<Eigen::Index>(map.state_names.size());
  check.names(where + " state_names", map.state_names);
  check.optional_shape(where + " jacobian", map.jacobian, n, n);
  check.optional_shape(where + " jacobian_fd", map.jacobian_fd, n, n);
  if (map.eigenvalues.size() != 0 && map.eigenvalues.size() != n)
    check.fail(where + " eigenvalues", "has " + std::to_string(map.eigenvalues.size()) +
                                           " entries, expected " + std::to_string(n));
}

}  // namespace

void validate(const GaitTable& table, const std::string& context) {
  const Checker check(context);
  const Layout& layout = table.layout;
  const Eigen::Index n = layout.coordinate_count();
  check.names("layout coordinate_names", layout.coordinate_names);
  check.count("layout coordinate_units", layout.coordinate_units.size(), n);
  check.names("layout input_names", layout.input_names);
  check.count("layout input_units", layout.input_units.size(),
              static_cast<Eigen::Index>(layout.input_names.size()));
  check.names("layout ground_force_names", layout.ground_force_names);
  check.count("layout ground_force_units", layout.ground_force_units.size(),
              static_cast<Eigen::Index>(layout.ground_force_names.size()));
  check.names("layout stick_point_names", layout.stick_point_names);
  const std::set<std::string> points(layout.stick_point_names.begin(), layout.stick_point_names.end());
  for (const auto& link : layout.stick_links) {
    if (!points.count(link.from) || !points.count(link.to))
      check.fail("layout stick_links", "link '" + link.from + "'–'" + link.to +
                                           "' names a point that is not in stick_point_names");
  }

  if (table.domains.empty()) check.fail("domains", "a gait table needs at least one domain");
  std::set<std::string> domain_names;
  for (const auto& domain : table.domains) {
    const std::string where = "domain '" + domain.name + "'";
    check.group_name("domains", domain.name);
    if (!domain_names.insert(domain.name).second) check.fail("domains", "duplicate name '" + domain.name + "'");
    check.count(where + " phase coefficients", static_cast<std::size_t>(domain.phase.coefficients.size()), n);
    check.names(where + " output_names", domain.output_names);
    check.count(where + " output_units", domain.output_units.size(),
                static_cast<Eigen::Index>(domain.output_names.size()));
    if (domain.alpha.rows() != static_cast<Eigen::Index>(domain.output_names.size()) || domain.alpha.cols() < 1)
      check.fail(where + " alpha", "is " + std::to_string(domain.alpha.rows()) + "×" +
                                       std::to_string(domain.alpha.cols()) + ", expected " +
                                       std::to_string(domain.output_names.size()) + "×(degree+1)");
    if (!(domain.theta_minus != domain.theta_plus))
      check.fail(where, "θ⁺ and θ⁻ must differ (s = (θ − θ⁺)/(θ⁻ − θ⁺))");
    std::set<std::string> subphase_names;
    for (std::size_t k = 0; k < domain.subphases.size(); ++k) {
      const Subphase& sub = domain.subphases[k];
      const std::string sub_where = where + " subphase '" + sub.name + "'";
      check.group_name(where + " subphases", sub.name);
      if (!subphase_names.insert(sub.name).second)
        check.fail(where + " subphases", "duplicate name '" + sub.name + "'");
      check.named_vector(sub_where + " parameters", sub.parameters);
      const double expected_begin = k == 0 ? domain.theta_plus : domain.subphases[k - 1].theta_end;
      if (sub.theta_begin != expected_begin)
        check.fail(sub_where, k == 0 ? "the first subphase must begin at θ⁺"
                                     : "must begin where the previous subphase ends");
      if (k + 1 == domain.subphases.size() && sub.theta_end != domain.theta_minus)
        check.fail(sub_where, "the last subphase must end at θ⁻");
    }
  }

  check.named_vector("parameters", table.parameters);
  check.named_vector("event_parameters", table.event_parameters);
  check.named_vector("metrics", table.metrics);
  check.count("limits upper", static_cast<std::size_t>(table.limits.upper.size()), table.limits.lower.size());
  check.count("limits names", table.limits.names.size(), table.limits.lower.size());
  check.count("limits units", table.limits.units.size(), table.limits.lower.size());
  check.names("limits", table.limits.names);

  if (table.fixed_point) {
    const FixedPoint& fp = *table.fixed_point;
    check.names("fixed_point state_names", fp.state_names);
    check.count("fixed_point state_names", fp.state_names.size(), fp.state.size());
    check.count("fixed_point state_units", fp.state_units.size(), fp.state.size());
  }
  if (table.restricted_map) check_poincare(check, "restricted_map", *table.restricted_map);
  if (table.full_order_map) check_poincare(check, "full_order_map", *table.full_order_map);
  if (table.lqr) {
    const LqrDesign& lqr = *table.lqr;
    const auto nx = static_cast<Eigen::Index>(lqr.state_names.size());
    const auto np = static_cast<Eigen::Index>(lqr.parameter_names.size());
    check.names("lqr state_names", lqr.state_names);
    check.names("lqr parameter_names", lqr.parameter_names);
    check.shape("lqr gain", lqr.gain, np, nx);
    check.shape("lqr Q", lqr.Q, nx, nx);
    check.shape("lqr R", lqr.R, np, np);
    check.optional_shape("lqr A", lqr.A, nx, nx);
    check.optional_shape("lqr B", lqr.B, nx, np);
    if (lqr.closed_loop_eigenvalues.size() != 0 && lqr.closed_loop_eigenvalues.size() != nx)
      check.fail("lqr closed_loop_eigenvalues", "has " + std::to_string(lqr.closed_loop_eigenvalues.size()) +
                                                    " entries, expected " + std::to_string(nx));
  }

  std::set<std::string> segment_names;
  const auto m = static_cast<Eigen::Index>(layout.input_names.size());
  const auto k = static_cast<Eigen::Index>(layout.ground_force_names.size());
  const auto p = static_cast<Eigen::Index>(layout.stick_point_names.size());
  for (const auto& segment : table.trajectories) {
    const std::string where = "trajectory '" + segment.name + "'";
    check.group_name("trajectories", segment.name);
    if (!segment_names.insert(segment.name).second)
      check.fail("trajectories", "duplicate name '" + segment.name + "'");
    const Domain* domain = table.find_domain(segment.domain);
    if (!domain) check.fail(where, "refers to unknown domain '" + segment.domain + "'");
    const Eigen::Index samples = segment.t.size();
    for (Eigen::Index i = 1; i < samples; ++i)
      if (!(segment.t[i] >= segment.t[i - 1])) check.fail(where + " t", "is not non-decreasing");
    check.shape(where + " q", segment.q, samples, n);
    check.shape(where + " dq", segment.dq, samples, n);
    check.optional_shape(where + " u", segment.u, samples, m);
    check.optional_shape(where + " ground_force", segment.ground_force, samples, k);
    check.optional_shape(where + " y", segment.y, samples, static_cast<Eigen::Index>(domain->output_names.size()));
    check.optional_shape(where + " stick_x", segment.stick_x, samples, p);
    check.optional_shape(where + " stick_z", segment.stick_z, samples, p);
    if ((segment.stick_x.size() == 0) != (segment.stick_z.size() == 0))
      check.fail(where, "stick_x and stick_z must be both present or both absent");
  }
}

}  // namespace gait::io
