#include "gait/io/gait_library.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/io/atomic_file.hpp"
#include "gait/io/hdf5.hpp"
#include "gait_table_hdf5.hpp"

namespace gait::io {

namespace {

using h5::Id;
using h5::Place;

std::string format_speed(double speed) {
  std::ostringstream out;
  out.precision(10);
  out << speed << " m/s";
  return out.str();
}

bool same_speed(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(a)); }

template <typename A, typename B>
bool same_matrix(const A& a, const B& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}

bool same_named(const NamedVector& a, const NamedVector& b) {
  return a.names == b.names && a.units == b.units && same_matrix(a.values, b.values);
}

bool same_poincare(const std::optional<PoincareAnalysis>& a, const std::optional<PoincareAnalysis>& b) {
  if (a.has_value() != b.has_value()) return false;
  if (!a) return true;
  return a->state_names == b->state_names && same_matrix(a->jacobian, b->jacobian) &&
         same_matrix(a->jacobian_fd, b->jacobian_fd) && same_matrix(a->eigenvalues, b->eigenvalues) &&
         a->spectral_radius == b->spectral_radius;
}

double blend(double a, double b, double w) { return w == 0.0 ? a : w == 1.0 ? b : (1.0 - w) * a + w * b; }

template <typename M>
M blend(const M& a, const M& b, double w) {
  if (w == 0.0) return a;
  if (w == 1.0) return b;
  return (1.0 - w) * a + w * b;
}

}  // namespace

bool same_gait(const GaitTable& a, const GaitTable& b) {
  const Identity &ia = a.identity, &ib = b.identity;
  if (ia.robot_name != ib.robot_name || ia.robot_file_text != ib.robot_file_text ||
      ia.problem_name != ib.problem_name || ia.problem_file_text != ib.problem_file_text ||
      ia.toolkit_version != ib.toolkit_version)
    return false;
  const Layout &la = a.layout, &lb = b.layout;
  if (la.coordinate_names != lb.coordinate_names || la.coordinate_units != lb.coordinate_units ||
      la.input_names != lb.input_names || la.input_units != lb.input_units ||
      la.ground_force_names != lb.ground_force_names || la.ground_force_units != lb.ground_force_units ||
      la.stick_point_names != lb.stick_point_names || la.stick_links.size() != lb.stick_links.size())
    return false;
  for (std::size_t i = 0; i < la.stick_links.size(); ++i)
    if (la.stick_links[i].from != lb.stick_links[i].from || la.stick_links[i].to != lb.stick_links[i].to ||
        la.stick_links[i].group != lb.stick_links[i].group)
      return false;
  if (a.domains.size() != b.domains.size()) return false;
  for (std::size_t i = 0; i < a.domains.size(); ++i) {
    const Domain &x = a.domains[i], &y = b.domains[i];
    if (x.name != y.name || !same_matrix(x.phase.coefficients, y.phase.coefficients) ||
        x.phase.offset != y.phase.offset || x.phase.unit != y.phase.unit || x.theta_plus != y.theta_plus ||
        x.theta_minus != y.theta_minus || x.output_names != y.output_names || x.output_units != y.output_units ||
        !same_matrix(x.alpha, y.alpha) || x.subphases.size() != y.subphases.size())
      return false;
    for (std::size_t k = 0; k < x.subphases.size(); ++k)
      if (x.subphases[k].name != y.subphases[k].name || x.subphases[k].theta_begin != y.subphases[k].theta_begin ||
          x.subphases[k].theta_end != y.subphases[k].theta_end ||
          !same_named(x.subphases[k].parameters, y.subphases[k].parameters))
        return false;
  }
  if (!same_named(a.parameters, b.parameters) || !same_named(a.event_parameters, b.event_parameters) ||
      !same_named(a.metrics, b.metrics) || a.limits.names != b.limits.names || a.limits.units != b.limits.units ||
      !same_matrix(a.limits.lower, b.limits.lower) || !same_matrix(a.limits.upper, b.limits.upper))
    return false;
  if (a.fixed_point.has_value() != b.fixed_point.has_value()) return false;
  if (a.fixed_point && (a.fixed_point->section != b.fixed_point->section ||
                        a.fixed_point->state_names != b.fixed_point->state_names ||
                        a.fixed_point->state_units != b.fixed_point->state_units ||
                        !same_matrix(a.fixed_point->state, b.fixed_point->state)))
    return false;
  if (!same_poincare(a.restricted_map, b.restricted_map) || !same_poincare(a.full_order_map, b.full_order_map))
    return false;
  if (a.lqr.has_value() != b.lqr.has_value()) return false;
  if (a.lqr) {
    const LqrDesign &x = *a.lqr, &y = *b.lqr;
    if (x.state_names != y.state_names || x.parameter_names != y.parameter_names || !same_matrix(x.A, y.A) ||
        !same_matrix(x.B, y.B) || !same_matrix(x.gain, y.gain) || !same_matrix(x.Q, y.Q) || !same_matrix(x.R, y.R) ||
        !same_matrix(x.closed_loop_eigenvalues, y.closed_loop_eigenvalues) ||
        x.spectral_radius != y.spectral_radius || x.riccati_residual != y.riccati_residual)
      return false;
  }
  if (a.solver.has_value() != b.solver.has_value()) return false;
  if (a.solver) {
    const SolverStats &x = *a.solver, &y = *b.solver;
    if (x.name != y.name || x.status != y.status || x.iterations != y.iterations ||
        x.function_evaluations != y.function_evaluations || x.gradient_evaluations != y.gradient_evaluations ||
        x.wall_time != y.wall_time || x.objective != y.objective || x.constraint_violation != y.constraint_violation)
      return false;
  }
  if (a.trajectories.size() != b.trajectories.size()) return false;
  for (std::size_t i = 0; i < a.trajectories.size(); ++i) {
    const TrajectorySegment &x = a.trajectories[i], &y = b.trajectories[i];
    if (x.name != y.name || x.domain != y.domain || !same_matrix(x.t, y.t) || !same_matrix(x.q, y.q) ||
        !same_matrix(x.dq, y.dq) || !same_matrix(x.u, y.u) || !same_matrix(x.ground_force, y.ground_force) ||
        !same_matrix(x.y, y.y) || !same_matrix(x.stick_x, y.stick_x) || !same_matrix(x.stick_z, y.stick_z))
      return false;
  }
  return true;
}

std::string library_robot_name(const GaitLibrary& library) {
  return library.gaits.empty() ? library.robot_name : library.gaits.front().identity.robot_name;
}

std::string library_problem_name(const GaitLibrary& library) {
  return library.gaits.empty() ? library.problem_name : library.gaits.front().identity.problem_name;
}

void validate_library(const GaitLibrary& library, const std::string& context) {
  if (library.gaits.empty() && library.failures.empty())
    throw DataError(context + ": a gait library needs at least one gait or recorded failure");
  if (library.speeds.size() != library.gaits.size())
    throw DataError(context + ": " + std::to_string(library.speeds.size()) + " speeds for " +
                    std::to_string(library.gaits.size()) + " gaits");
  for (std::size_t i = 0; i < library.gaits.size(); ++i) {
    const double speed = library.speeds[i];
    if (!std::isfinite(speed)) throw DataError(context + ": speed " + std::to_string(i) + " is not finite");
    if (i > 0 && !(speed > library.speeds[i - 1]))
      throw DataError(context + ": speeds must be strictly increasing (" + format_speed(library.speeds[i - 1]) +
                      " then " + format_speed(speed) + ")");
    const GaitTable& gait = library.gaits[i];
    const GaitTable& first = library.gaits.front();
    validate(gait, context + ": gait " + std::to_string(i));
    if (gait.identity.robot_name != first.identity.robot_name ||
        gait.identity.robot_file_text != first.identity.robot_file_text)
      throw DataError(context + ": gait at " + format_speed(speed) + " is for robot '" + gait.identity.robot_name +
                      "', gait at " + format_speed(library.speeds.front()) + " for robot '" +
                      first.identity.robot_name + "' (names or robot files differ)");
    if (gait.identity.problem_name != first.identity.problem_name)
      throw DataError(context + ": gait at " + format_speed(speed) + " solves problem '" +
                      gait.identity.problem_name + "', not '" + first.identity.problem_name + "'");
  }
  const std::string robot = library_robot_name(library), problem = library_problem_name(library);
  if (!library.robot_name.empty() && library.robot_name != robot)
    throw DataError(context + ": the library names robot '" + library.robot_name + "', its gaits robot '" + robot + "'");
  if (!library.problem_name.empty() && library.problem_name != problem)
    throw DataError(context + ": the library names problem '" + library.problem_name + "', its gaits problem '" +
                    problem + "'");
  if (robot.empty() || problem.empty())
    throw DataError(context + ": a library without gaits must name its robot and problem");
  for (std::size_t i = 0; i < library.failures.size(); ++i) {
    const double speed = library.failures[i].speed;
    if (!std::isfinite(speed)) throw DataError(context + ": failed speed " + std::to_string(i) + " is not finite");
    if (i > 0 && !(speed > library.failures[i - 1].speed))
      throw DataError(context + ": failed speeds must be strictly increasing (" +
                      format_speed(library.failures[i - 1].speed) + " then " + format_speed(speed) + ")");
    for (double solved : library.speeds)
      if (same_speed(solved, speed))
        throw DataError(context + ": " + format_speed(speed) + " is recorded both as a gait and as a failure");
  }
}

void write_gait_library(const GaitLibrary& library, const std::filesystem::path& path) {
  const std::string label = detail::quoted(path);
  validate_library(library, "gait library for " + label);
  std::string image;
  {
    const h5::ErrorSilencer silence;
    const h5::Writer w(label);
    h5::MemoryFile file(w, path.string());
    const Place root{file.id(), "/"};
    w.attr_string(root, "schema", kGaitLibrarySchema);
    w.attr_int(root, "schema_version", kGaitLibrarySchemaVersion);
    w.attr_string(root, "toolkit_version", kVersion);
    w.attr_string(root, "created", utc_timestamp());
    {
      Id group = w.create_group(root, "library");
      const Place at{group.get(), "/library"};
      w.attr_string(at, "robot_name", library_robot_name(library));
      w.attr_string(at, "problem_name", library_problem_name(library));
      {
        Id speeds = w.vector(at, "speeds", Eigen::Map<const Eigen::VectorXd>(
                                               library.speeds.data(), static_cast<Eigen::Index>(library.speeds.size())));
        w.attr_string(Place{speeds.get(), "/library/speeds"}, "unit", "m/s");
      }
      Id gaits = w.create_group(at, "gaits");
      const Place gaits_at{gaits.get(), "/library/gaits"};
      for (std::size_t i = 0; i < library.gaits.size(); ++i) {
        const std::string name = std::to_string(i);
        Id gait = w.create_group(gaits_at, name);
        const Place gait_at{gait.get(), gaits_at.child(name)};
        detail::write_table_at(w, gait_at, library.gaits[i]);
        w.attr_double(gait_at, "speed", library.speeds[i]);
      }
      if (!library.failures.empty()) {
        Id failures = w.create_group(at, "failures");
        const Place failures_at{failures.get(), "/library/failures"};
        Eigen::VectorXd speeds(static_cast<Eigen::Index>(library.failures.size()));
        std::vector<std::string> statuses, reasons;
        for (std::size_t i = 0; i < library.failures.size(); ++i) {
          speeds[static_cast<Eigen::Index>(i)] = library.failures[i].speed;
          statuses.push_back(library.failures[i].status);
          reasons.push_back(library.failures[i].reason);
        }
        Id speeds_set = w.vector(failures_at, "speeds", speeds);
        w.attr_string(Place{speeds_set.get(), "/library/failures/speeds"}, "unit", "m/s");
        w.attr_strings(failures_at, "statuses", statuses);
        w.attr_strings(failures_at, "reasons", reasons);
      }
    }
    image = file.finish();
  }
  write_text_atomically(path, image);
}

namespace {

GaitLibrary read_library_at(const h5::Reader& r, const Place& root) {
  detail::check_schema(r, root, kGaitLibrarySchema, kGaitLibrarySchemaVersion);
  GaitLibrary library;
  Id group = r.open_group(root, "library");
  const Place at{group.get(), "/library"};
  Id speeds = r.open_dataset(at, "speeds");
  const Eigen::VectorXd v = r.vector(Place{speeds.get(), "/library/speeds"});
  library.speeds.assign(v.data(), v.data() + v.size());
  Id gaits = r.open_group(at, "gaits");
  const Place gaits_at{gaits.get(), "/library/gaits"};
  for (std::size_t i = 0; i < library.speeds.size(); ++i) {
    const std::string name = std::to_string(i);
    Id gait = r.open_group(gaits_at, name);
    library.gaits.push_back(detail::read_table_at(r, Place{gait.get(), gaits_at.child(name)}));
  }
  library.robot_name = r.attr_string(at, "robot_name");
  library.problem_name = r.attr_string(at, "problem_name");
  if (r.has_link(at, "failures")) {
    Id failures = r.open_group(at, "failures");
    const Place failures_at{failures.get(), "/library/failures"};
    Id speeds_set = r.open_dataset(failures_at, "speeds");
    const Eigen::VectorXd failed = r.vector(Place{speeds_set.get(), "/library/failures/speeds"});
    const std::vector<std::string> statuses = r.attr_strings(failures_at, "statuses");
    const std::vector<std::string> reasons = r.attr_strings(failures_at, "reasons");
    if (statuses.size() != static_cast<std::size_t>(failed.size()) ||
        reasons.size() != static_cast<std::size_t>(failed.size()))
      r.fail("/library/failures", std::to_string(failed.size()) + " speeds, " + std::to_string(statuses.size()) +
                                      " statuses and " + std::to_string(reasons.size()) + " reasons");
    for (Eigen::Index i = 0; i < failed.size(); ++i)
      library.failures.push_back({failed[i], statuses[static_cast<std::size_t>(i)], reasons[static_cast<std::size_t>(i)]});
  }
  validate_library(library, r.label());
  return library;
}

}  // namespace

GaitLibrary read_gait_library(const std::filesystem::path& path) {
  const h5::ErrorSilencer silence;
  const h5::Reader reader(detail::quoted(path));
  Id file = reader.open_file(path);
  return read_library_at(reader, Place{file.get(), "/"});
}

GaitLibrary read_gait_shard(const std::filesystem::path& path) {
  const h5::ErrorSilencer silence;
  const h5::Reader reader(detail::quoted(path));
  Id file = reader.open_file(path);
  const Place root{file.get(), "/"};
  if (reader.has_attr(root, "schema") && reader.attr_string(root, "schema") == kGaitTableSchema) {
    GaitLibrary library;
    library.gaits.push_back(detail::read_table_at(reader, root));
    // The design target is the grid coordinate (a sweep's speeds are targets); the achieved
    // speed differs from it by the optimiser's speed tolerance.
    Eigen::Index speed = library.gaits.front().metrics.find("target_speed");
    if (speed < 0) speed = library.gaits.front().metrics.find("speed");
    if (speed < 0)
      reader.fail("/metrics", "a gait table used as a shard needs the metric 'target_speed' or 'speed' to place it on the grid");
    library.speeds.push_back(library.gaits.front().metrics.values[speed]);
    return library;
  }
  return read_library_at(reader, root);
}

GaitLibrary merge_gait_libraries(const std::vector<GaitLibrary>& shards, const std::vector<std::string>& shard_names) {
  if (shards.size() != shard_names.size()) throw std::invalid_argument("merge_gait_libraries: one name per shard");
  if (shards.empty()) throw DataError("merge: no shards given");
  struct Entry {
    double speed;
    const GaitTable* gait;
    std::size_t shard;
  };
  struct Failure {
    const FailedSpeed* failure;
    std::size_t shard;
  };
  std::vector<Entry> entries;
  std::vector<Failure> failures;
  // Robot files can only be compared between shards that hold gaits.
  std::optional<std::size_t> robot_reference;
  for (std::size_t s = 0; s < shards.size(); ++s) {
    validate_library(shards[s], shard_names[s]);
    if (library_robot_name(shards[s]) != library_robot_name(shards[0]))
      throw DataError("merge: " + shard_names[s] + " is for robot '" + library_robot_name(shards[s]) + "', " +
                      shard_names[0] + " for robot '" + library_robot_name(shards[0]) + "'");
    if (library_problem_name(shards[s]) != library_problem_name(shards[0]))
      throw DataError("merge: " + shard_names[s] + " solves problem '" + library_problem_name(shards[s]) + "', " +
                      shard_names[0] + " problem '" + library_problem_name(shards[0]) + "'");
    if (!shards[s].gaits.empty()) {
      if (!robot_reference) robot_reference = s;
      const std::size_t r = *robot_reference;
      if (shards[s].gaits.front().identity.robot_file_text != shards[r].gaits.front().identity.robot_file_text)
        throw DataError("merge: " + shard_names[s] + " and " + shard_names[r] + " are for robot '" +
                        library_robot_name(shards[s]) + "' with different robot files");
    }
    for (std::size_t i = 0; i < shards[s].gaits.size(); ++i)
      entries.push_back({shards[s].speeds[i], &shards[s].gaits[i], s});
    for (const FailedSpeed& f : shards[s].failures) failures.push_back({&f, s});
  }
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return a.speed < b.speed; });
  std::stable_sort(failures.begin(), failures.end(),
                   [](const Failure& a, const Failure& b) { return a.failure->speed < b.failure->speed; });
  GaitLibrary merged;
  merged.robot_name = library_robot_name(shards[0]);
  merged.problem_name = library_problem_name(shards[0]);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    if (!merged.speeds.empty() && same_speed(merged.speeds.back(), entries[i].speed)) {
      const Entry& previous = entries[i - 1];
      if (!same_gait(*previous.gait, *entries[i].gait))
        throw DataError("merge: speed " + format_speed(entries[i].speed) + " occurs in " +
                        shard_names[previous.shard] + " and " + shard_names[entries[i].shard] +
                        " with different gaits");
      continue;
    }
    merged.speeds.push_back(entries[i].speed);
    merged.gaits.push_back(*entries[i].gait);
  }
  for (const Failure& f : failures) {
    const double speed = f.failure->speed;
    const bool solved = std::any_of(merged.speeds.begin(), merged.speeds.end(),
                                    [speed](double v) { return same_speed(v, speed); });
    if (solved || (!merged.failures.empty() && same_speed(merged.failures.back().speed, speed))) continue;
    merged.failures.push_back(*f.failure);
  }
  validate_library(merged, "merged library");
  return merged;
}

GaitTable interpolate_gait(const GaitLibrary& library, double speed) {
  validate_library(library, "gait library");
  if (library.gaits.empty())
    throw ConfigError("the gait library has no gait to interpolate (all " + std::to_string(library.failures.size()) +
                      " of its speeds failed)");
  const auto& v = library.speeds;
  if (!(speed >= v.front() && speed <= v.back()))
    throw ConfigError("speed " + format_speed(speed) + " is outside the gait library's grid [" +
                      format_speed(v.front()) + ", " + format_speed(v.back()) + "]; gaits are not extrapolated");
  const std::size_t upper = static_cast<std::size_t>(std::lower_bound(v.begin(), v.end(), speed) - v.begin());
  const std::size_t j = upper;
  const std::size_t i = v[upper] == speed ? upper : upper - 1;
  const double w = i == j ? 0.0 : (speed - v[i]) / (v[j] - v[i]);
  const GaitTable& a = library.gaits[i];
  const GaitTable& b = library.gaits[j];
  const auto mismatch = [&](const std::string& what) -> DataError {
    return DataError("gait library: gaits at " + format_speed(v[i]) + " and " + format_speed(v[j]) +
                     " cannot be interpolated: " + what + " differ");
  };
  const auto blend_named = [&](const NamedVector& x, const NamedVector& y, const std::string& what) {
    if (x.names != y.names) throw mismatch(what + " names");
    NamedVector out = x;
    out.values = blend(x.values, y.values, w);
    return out;
  };

  GaitTable result;
  result.identity = a.identity;
  result.layout = a.layout;
  if (a.domains.size() != b.domains.size()) throw mismatch("domain counts");
  for (std::size_t d = 0; d < a.domains.size(); ++d) {
    const Domain &x = a.domains[d], &y = b.domains[d];
    const std::string where = "domain '" + x.name + "'";
    if (x.name != y.name) throw mismatch("domain names");
    if (x.output_names != y.output_names) throw mismatch(where + " output names");
    if (x.alpha.rows() != y.alpha.rows() || x.alpha.cols() != y.alpha.cols()) throw mismatch(where + " Bézier degrees");
    if (!same_matrix(x.phase.coefficients, y.phase.coefficients))
      throw mismatch(where + " phase-variable coefficients");
    if (x.subphases.size() != y.subphases.size()) throw mismatch(where + " subphases");
    Domain out = x;
    out.alpha = blend(x.alpha, y.alpha, w);
    out.theta_plus = blend(x.theta_plus, y.theta_plus, w);
    out.theta_minus = blend(x.theta_minus, y.theta_minus, w);
    out.phase.offset = blend(x.phase.offset, y.phase.offset, w);
    for (std::size_t k = 0; k < x.subphases.size(); ++k) {
      if (x.subphases[k].name != y.subphases[k].name) throw mismatch(where + " subphase names");
      out.subphases[k].theta_begin = blend(x.subphases[k].theta_begin, y.subphases[k].theta_begin, w);
      out.subphases[k].theta_end = blend(x.subphases[k].theta_end, y.subphases[k].theta_end, w);
      out.subphases[k].parameters =
          blend_named(x.subphases[k].parameters, y.subphases[k].parameters, where + " subphase parameter");
    }
    // Endpoints shared with θ± are blended identically, so the subphases still tile [θ⁺, θ⁻].
    if (!out.subphases.empty()) {
      out.subphases.front().theta_begin = out.theta_plus;
      out.subphases.back().theta_end = out.theta_minus;
      for (std::size_t k = 1; k < out.subphases.size(); ++k) out.subphases[k].theta_begin = out.subphases[k - 1].theta_end;
    }
    result.domains.push_back(std::move(out));
  }
  result.parameters = blend_named(a.parameters, b.parameters, "parameter");
  result.event_parameters = blend_named(a.event_parameters, b.event_parameters, "event parameter");
  result.metrics = blend_named(a.metrics, b.metrics, "metric");
  if (a.limits.names != b.limits.names) throw mismatch("limit names");
  result.limits = a.limits;
  result.limits.lower = blend(a.limits.lower, b.limits.lower, w);
  result.limits.upper = blend(a.limits.upper, b.limits.upper, w);
  validate(result, "interpolated gait at " + format_speed(speed));
  return result;
}

}  // namespace gait::io
