#include "gait/gaitopt/optimise.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "gait/errors.hpp"
#include "gait/gaitopt/zero_dynamics_nlp.hpp"
#include "gait/hzd/gait_table_domain.hpp"
#include "gait/io/robot_layout.hpp"
#include "gait/opt/evaluator.hpp"

namespace gait::gaitopt {

namespace {

// The acceptance check and the periodic refinement simulate at tolerances this much tighter than
// the optimisation's, so that the 1e-6 periodicity asked for is measured well above the
// integration error. One MABEL step (design rel_tol 1e-8):
// - at a factor of 1e-2 the step map's error is ~4e-6 (against 1e-3), and the sampled run of the
//   check and the unsampled runs of the refinement disagree by 1.2e-6;
// - at 1e-3 it is ~3e-7 (against 1e-4);
// - at 1e-4 the sampled and unsampled runs agree within 1e-7, and the result is the same within
//   5e-8 whether CVODES's Newton matrix is the one-pass or the pairwise flow Jacobian.
constexpr double kPeriodicityToleranceFactor = 1e-4;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string format(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

// Points held on the ground in a hybrid-model domain.
std::vector<std::string> held_points(const hzd::HybridPlant& plant, int hybrid) {
  std::vector<std::string> out;
  for (const auto& c : plant.domains()[static_cast<size_t>(hybrid)].constraints)
    if (c.kind == hzd::PlantConstraint::Kind::point && std::find(out.begin(), out.end(), c.point) == out.end())
      out.push_back(c.point);
  return out;
}

bool ends_by_force(const hzd::HybridPlant& plant, const hzd::ClosedLoop& cl, const Phase& ph) {
  if (!ph.last_of_domain) return false;
  for (const auto& g : plant.domains()[static_cast<size_t>(ph.hybrid_domain)].guards)
    if (g.name == ph.end_guard_name) return g.kind == hzd::PlantGuard::Kind::constraint_force;
  (void)cl;
  return false;
}

}  // namespace

AcceptanceCriteria default_criteria(const OptimisationDescription& description) {
  AcceptanceCriteria c;
  c.fractions = description.constraints.domain_fractions;
  return c;
}

AcceptanceReport check_gait(const GaitNlp& nlp, const GaitPoint& gait, const AcceptanceCriteria& criteria,
                            double sample_dt) {
  AcceptanceReport report;
  GaitMetrics& m = report.metrics;
  const hzd::ClosedLoop& cl = nlp.closed_loop();
  const hzd::HybridPlant& plant = cl.plant();
  const auto& robot = plant.description();
  const auto& st = cl.state_layout();
  const auto& phases = nlp.phases();
  const int n = plant.num_coordinates();
  const int K = static_cast<int>(phases.size());
  const auto& guess = nlp.description().initial_guess;

  m.actuator_names.clear();
  m.peak_torque = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(robot.actuators.size()));
  m.torque_limit = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(robot.actuators.size()), kInf);
  for (size_t a = 0; a < robot.actuators.size(); ++a) {
    m.actuator_names.push_back(robot.actuators[a].name);
    if (robot.actuators[a].torque_limit) m.torque_limit[static_cast<Eigen::Index>(a)] = *robot.actuators[a].torque_limit;
  }
  m.min_normal_force = kInf;
  m.min_toe_clearance = kInf;

  // One step by single shooting: every phase from where the previous one ended.
  GaitPoint chained = gait;
  double path_total = 0.0;
  Eigen::VectorXd accumulators = Eigen::VectorXd::Zero(st.num_accumulators);
  std::map<int, double> domain_time;
  for (int k = 0; k < K; ++k) {
    PhaseOutcome out = nlp.simulate_phase(chained, k, sample_dt, kPeriodicityToleranceFactor);
    if (!out.ok) {
      m.failure = out.failure;
      report.phases.push_back(std::move(out));
      break;
    }
    m.step_time += out.duration;
    domain_time[phases[static_cast<size_t>(k)].hybrid_domain] += out.duration;
    accumulators += out.x_minus.segment(st.accumulator_offset, st.num_accumulators);
    Eigen::VectorXd next(2 * n);
    next << out.x_plus.segment(st.q_offset, n), out.x_plus.segment(st.dq_offset, n);
    if (k + 1 < K) {
      chained.starts[static_cast<size_t>(k + 1)] = next;
    } else {
      m.periodicity_error = (next - gait.starts[0]).cwiseAbs().maxCoeff();
      m.step_length = out.x_plus[st.memory_step_length];
    }
    report.phases.push_back(std::move(out));
  }
  m.simulated = m.failure.empty() && static_cast<int>(report.phases.size()) == K;

  if (m.simulated) {
    m.speed = m.step_length / m.step_time;
    for (const auto& [hd, t] : domain_time) {
      m.domain_names.push_back(plant.domains()[static_cast<size_t>(hd)].name);
      m.domain_fractions.push_back(t / m.step_time);
      if (!held_points(plant, hd).empty() &&
          std::find(held_points(plant, hd).begin(), held_points(plant, hd).end(), guess.stance_toe) !=
              held_points(plant, hd).end())
        m.contact_fraction += t / m.step_time;
    }
    const Eigen::VectorXd w = nlp.encode(gait);
    m.cost = nlp.cost(w);

    // Path integrals, scaled as in the NLP's "path" set.
    const opt::Problem& problem = nlp.problem();
    for (const auto& span : problem.layout().constraint_sets())
      if (span.name == "path") {
        const opt::ConstraintSet& set = problem.constraint_set("path");
        opt::Evaluator evaluator(problem);
        const opt::Solution s = evaluator.solution(w);
        const Eigen::VectorXd g = s.constraint_values("path");
        for (Eigen::Index r = 0; r < g.size(); ++r)
          path_total = std::max(path_total, path_row_integral(g[r] / set.scaling()[r],
                                                              nlp.description().constraints.path_tolerance));
      }
    m.max_path_integral = path_total;

    // Samples: torques, forces, clearance, workspace.
    const int swing = robot.point_index(guess.swing_toe), stance = robot.point_index(guess.stance_toe);
    for (int k = 0; k < K; ++k) {
      const Phase& ph = phases[static_cast<size_t>(k)];
      const auto& run = report.phases[static_cast<size_t>(k)].simulation;
      const auto held = held_points(plant, ph.hybrid_domain);
      const bool force_end = ends_by_force(plant, cl, ph);
      const double duration = report.phases[static_cast<size_t>(k)].duration;
      for (const auto& seg : run.segments) {
        std::vector<Eigen::Index> torque;
        for (const auto& a : robot.actuators) torque.push_back(seg.output_index("u." + a.name));
        Eigen::Index normal = -1, tangential = -1;
        if (std::find(held.begin(), held.end(), guess.stance_toe) != held.end()) {
          normal = seg.output_index("lambda." + guess.stance_toe + ".z");
          tangential = seg.output_index("lambda." + guess.stance_toe + ".x");
        }
        const auto X = seg.states();
        const auto Y = seg.outputs();
        for (Eigen::Index j = 0; j < seg.size(); ++j) {
          const double t = seg.time[static_cast<size_t>(j)];
          const Eigen::VectorXd q = X.col(j).segment(st.q_offset, n);
          for (size_t a = 0; a < torque.size(); ++a)
            if (torque[a] >= 0)
              m.peak_torque[static_cast<Eigen::Index>(a)] =
                  std::max(m.peak_torque[static_cast<Eigen::Index>(a)], std::abs(Y(torque[a], j)));
          const bool interior = t > 0.05 * duration && t < 0.95 * duration;
          if (normal >= 0 && (!force_end || t < 0.99 * duration)) {
            const double fn = Y(normal, j);
            m.min_normal_force = std::min(m.min_normal_force, fn);
            if (tangential >= 0 && fn > 0.0)
              m.max_friction_ratio = std::max(m.max_friction_ratio, std::abs(Y(tangential, j)) / fn);
          }
          // Toes not held on the ground must stay above it (away from the phase's ends).
          for (int point : {stance, swing}) {
            if (point < 0) continue;
            if (std::find(held.begin(), held.end(), robot.points[static_cast<size_t>(point)].name) != held.end()) continue;
            const double z = plant.point_position(point, q)[1];
            if (interior) m.min_toe_clearance = std::min(m.min_toe_clearance, z);
            if (point == swing) m.peak_swing_height = std::max(m.peak_swing_height, z);
          }
          for (const auto& limit : robot.limits) {
            const double v = limit.coordinate.value(q);
            m.max_workspace_excess = std::max({m.max_workspace_excess, limit.lower - v, v - limit.upper});
          }
        }
      }
    }
    m.peak_torque_ratio = 0.0;
    for (Eigen::Index a = 0; a < m.peak_torque.size(); ++a)
      if (std::isfinite(m.torque_limit[a])) m.peak_torque_ratio = std::max(m.peak_torque_ratio, m.peak_torque[a] / m.torque_limit[a]);
  }

  auto add = [&](const std::string& name, bool passed, double value, const std::string& detail) {
    report.checks.push_back({name, passed, value, detail});
  };
  add("simulates", m.simulated, m.simulated ? 1.0 : 0.0,
      m.simulated ? "one step simulates through every phase" : "the step does not complete: " + m.failure);
  if (m.simulated) {
    add("periodic", m.periodicity_error <= criteria.periodicity, m.periodicity_error,
        "max |x(T) - x(0)| = " + format(m.periodicity_error) + " (<= " + format(criteria.periodicity) + ")");
    const double v_error = std::abs(m.speed - nlp.target_speed()) / nlp.target_speed();
    add("speed", v_error <= criteria.speed_relative, m.speed,
        "speed " + format(m.speed) + " m/s, target " + format(nlp.target_speed()) + " m/s (+-" +
            format(100 * criteria.speed_relative) + " %)");
    for (const auto& f : criteria.fractions) {
      double fraction = 0.0;
      for (size_t i = 0; i < m.domain_names.size(); ++i)
        if (m.domain_names[i] == f.domain) fraction = m.domain_fractions[i];
      add("fraction." + f.domain, fraction >= f.lower - criteria.fraction && fraction <= f.upper + criteria.fraction, fraction,
          f.domain + " is " + format(100 * fraction) + " % of the step (" + format(100 * f.lower) + "-" +
              format(100 * f.upper) + " %)");
    }
    bool torque_ok = true;
    std::string worst;
    for (Eigen::Index a = 0; a < m.peak_torque.size(); ++a)
      if (std::isfinite(m.torque_limit[a]) && m.peak_torque[a] > m.torque_limit[a] * (1.0 + criteria.torque_relative)) {
        torque_ok = false;
        worst += " " + m.actuator_names[static_cast<size_t>(a)] + " " + format(m.peak_torque[a]);
      }
    const bool any_limit = (m.torque_limit.array().isFinite()).any();
    add("torque_limits", torque_ok, m.peak_torque_ratio,
        any_limit ? "peak torque / limit = " + format(m.peak_torque_ratio) + (worst.empty() ? "" : ", over:" + worst)
                  : "the robot file states no torque limits (peak torque " + format(m.peak_torque.cwiseAbs().maxCoeff()) +
                        " N m)");
    if (std::isfinite(m.min_normal_force))
      add("normal_force", m.min_normal_force > criteria.min_normal_force, m.min_normal_force,
          "min normal force in stance " + format(m.min_normal_force) + " N (> " + format(criteria.min_normal_force) + ")");
    if (std::isfinite(m.min_toe_clearance))
      add("clearance", m.min_toe_clearance > criteria.clearance, m.min_toe_clearance,
          "lowest toe off the ground " + format(m.min_toe_clearance) + " m, peak swing height " +
              format(m.peak_swing_height) + " m");
    add("workspace", m.max_workspace_excess <= criteria.workspace, m.max_workspace_excess,
        "largest excess over a robot-file limit " + format(m.max_workspace_excess));
  }
  report.passed = true;
  for (const auto& c : report.checks) report.passed = report.passed && c.passed;
  return report;
}

namespace {

// One chained step from `start` (the first phase's (q, q̇)): the post-reset (q, q̇) after the last
// phase, and the later phases' starts. False if a phase does not reach its guard.
bool chained_step(const GaitNlp& nlp, const GaitPoint& gait, const Eigen::VectorXd& start, Eigen::VectorXd& end,
                  std::vector<Eigen::VectorXd>* starts) {
  const auto& st = nlp.closed_loop().state_layout();
  const int n = nlp.closed_loop().plant().num_coordinates();
  GaitPoint chained = gait;
  chained.starts[0] = start;
  const int K = static_cast<int>(nlp.phases().size());
  for (int k = 0; k < K; ++k) {
    const PhaseOutcome out = nlp.simulate_phase(chained, k, 0.0, kPeriodicityToleranceFactor);
    if (!out.ok) return false;
    Eigen::VectorXd next(2 * n);
    next << out.x_plus.segment(st.q_offset, n), out.x_plus.segment(st.dq_offset, n);
    if (k + 1 < K)
      chained.starts[static_cast<size_t>(k + 1)] = next;
    else
      end = next;
  }
  if (starts) *starts = chained.starts;
  return true;
}

// The central-difference step of the periodic refinement, in units of the NLP's scales.
constexpr double kRefinementStep = 1e-4;

// Whether a robot-file limit on one coordinate lies within a few refinement steps of q.
bool near_hard_stop(const robot::LimitDescription& limit, const Eigen::VectorXd& q, const Eigen::VectorXd& q_scale,
                    double* bound) {
  const double value = limit.coordinate.value(q);
  const double room = 10 * kRefinementStep * limit.coordinate.coefficients.cwiseAbs().dot(q_scale);
  if (std::abs(value - limit.lower) <= room) {
    if (bound) *bound = limit.lower;
    return true;
  }
  if (std::abs(value - limit.upper) <= room) {
    if (bound) *bound = limit.upper;
    return true;
  }
  return false;
}

// Puts the first domain's coordinate constraints exactly on their values with zero rate, and
// single-coordinate limits that q is near exactly on their bound; true if x changed. Newton
// cannot remove a residual along a held direction, and the step map puts these there.
bool snap_onto_domain(const GaitNlp& nlp, Eigen::VectorXd& x, const Eigen::VectorXd& scale) {
  const hzd::HybridPlant& plant = nlp.closed_loop().plant();
  const int n = plant.num_coordinates();
  bool changed = false;
  const hzd::PlantDomain& domain = plant.domains().at(static_cast<size_t>(nlp.phases().at(0).hybrid_domain));
  for (const hzd::PlantConstraint& c : domain.constraints) {
    if (c.kind != hzd::PlantConstraint::Kind::coordinate) continue;
    if (x[c.coordinate] != c.value || x[n + c.coordinate] != 0.0) changed = true;
    x[c.coordinate] = c.value;
    x[n + c.coordinate] = 0.0;
  }
  for (const robot::LimitDescription& limit : plant.description().limits) {
    const Eigen::VectorXd& c = limit.coordinate.coefficients;
    Eigen::Index j;
    if (c.cwiseAbs().maxCoeff(&j) == 0.0 || (c.array() != 0.0).count() != 1) continue;
    double bound = 0.0;
    if (!near_hard_stop(limit, x.head(n), scale.head(n), &bound)) continue;
    const double target = (bound - limit.coordinate.offset) / c[j];
    if (x[j] != target) {
      x[j] = target;
      changed = true;
    }
  }
  return changed;
}

// The null space of `rows` (each scaled by `column_scale`), as columns scaled back.
Eigen::MatrixXd scaled_null_space(const std::vector<Eigen::RowVectorXd>& rows, const Eigen::VectorXd& column_scale) {
  const Eigen::Index n = column_scale.size();
  if (rows.empty()) return column_scale.asDiagonal() * Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd phi(static_cast<Eigen::Index>(rows.size()), n);
  for (size_t i = 0; i < rows.size(); ++i) phi.row(static_cast<Eigen::Index>(i)) = rows[i];
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(phi * column_scale.asDiagonal(), Eigen::ComputeFullV);
  Eigen::Index rank = 0;
  const auto& sigma = svd.singularValues();
  while (rank < sigma.size() && sigma[rank] > 1e-10 * sigma[0]) ++rank;
  return column_scale.asDiagonal() * svd.matrixV().rightCols(n - rank);
}

// Directions of (q, q̇) (columns, in units of `scale` per entry) along which the first phase's
// start stays a state of its domain. Positions: the coordinate constraints and the hard stops
// hold (a point constraint holds its point where the phase starts, so translating the robot
// with its toe is a state too, and the re-origin needs that direction); velocities: every
// constraint row holds, Φ(q) q̇ = 0.
Eigen::MatrixXd consistent_directions(const GaitNlp& nlp, const Eigen::VectorXd& x, const Eigen::VectorXd& scale) {
  const hzd::HybridPlant& plant = nlp.closed_loop().plant();
  const int n = plant.num_coordinates();
  const int hybrid = nlp.phases().at(0).hybrid_domain;
  const hzd::PlantDomain& domain = plant.domains().at(static_cast<size_t>(hybrid));
  const Eigen::VectorXd q = x.head(n);
  const Eigen::MatrixXd held = plant.constraint_jacobian(hybrid, q);
  std::vector<Eigen::RowVectorXd> position_rows, velocity_rows;
  for (size_t i = 0; i < domain.constraints.size(); ++i) {
    const Eigen::RowVectorXd row = held.row(static_cast<Eigen::Index>(i));
    if (domain.constraints[i].kind == hzd::PlantConstraint::Kind::coordinate) position_rows.push_back(row);
    velocity_rows.push_back(row);
  }
  // A combination within a few difference steps of a robot-file limit is held too: that is a hard
  // stop (MABEL's B-spring pulley, 3e-7 rad off its stop at touchdown), where the dynamics have a
  // kink that central differences straddle (they made entries of dP/dx reach 8e3).
  const Eigen::VectorXd q_scale = scale.head(n);
  for (const robot::LimitDescription& limit : plant.description().limits)
    if (near_hard_stop(limit, q, q_scale, nullptr)) position_rows.push_back(limit.coordinate.coefficients.transpose());
  const Eigen::MatrixXd positions = scaled_null_space(position_rows, q_scale);
  const Eigen::MatrixXd velocities = scaled_null_space(velocity_rows, scale.tail(n));
  Eigen::MatrixXd directions = Eigen::MatrixXd::Zero(2 * n, positions.cols() + velocities.cols());
  directions.topLeftCorner(n, positions.cols()) = positions;
  directions.bottomRightCorner(n, velocities.cols()) = velocities;
  return directions;
}

}  // namespace

PeriodicRefinement refine_periodic_start(const GaitNlp& nlp, GaitPoint& gait, double tolerance, int max_steps) {
  PeriodicRefinement r;
  Eigen::VectorXd x = gait.starts.at(0), end;
  std::vector<Eigen::VectorXd> starts;  // the phase starts of one chained step from x
  if (!chained_step(nlp, gait, x, end, &starts)) {
    r.message = "one chained step from the first phase's start does not complete";
    return r;
  }
  Eigen::VectorXd F = end - x;
  r.initial_error = r.final_error = F.cwiseAbs().maxCoeff();
  const Eigen::Index m = x.size();
  const Scales& sc = nlp.scales();
  Eigen::VectorXd scale(m);
  scale << sc.coordinate, sc.coordinate / sc.time;
  for (; r.newton_steps < max_steps && r.final_error > tolerance; ++r.newton_steps) {
    // Held coordinates sit exactly where the step map puts them (MABEL: the swing B-spring pulley
    // at rest with zero rate, the stance one at its stop at touchdown).
    if (snap_onto_domain(nlp, x, scale)) {
      if (!chained_step(nlp, gait, x, end, &starts)) {
        r.message = "the chained step from the start on its held coordinates does not complete";
        return r;
      }
      F = end - x;
      r.final_error = F.cwiseAbs().maxCoeff();
      if (r.final_error <= tolerance) break;
    }
    // Perturbations that keep the start consistent with its domain's constraints: a start that
    // violates them (the stance toe off the ground) is not a state of the closed loop, and
    // differences through such starts stalled Newton at 1e-4 on MABEL.
    const Eigen::MatrixXd directions = consistent_directions(nlp, x, scale);
    const Eigen::Index d = directions.cols();
    Eigen::MatrixXd J(m, d);  // dF/dδ along the directions, central differences
    for (Eigen::Index j = 0; j < d; ++j) {
      // Far from the orbit a step well above the simulation's noise; close to it a step of the
      // order of the residual, so that the quotient's truncation error stays below what Newton
      // must remove: with 1e-4 throughout, MABEL stalled at 1.7e-6.
      const double h = std::clamp(r.final_error, kRefinementStep * 1e-3, kRefinementStep);
      Eigen::VectorXd xp = x + h * directions.col(j), xm = x - h * directions.col(j), ep, em;
      if (!chained_step(nlp, gait, xp, ep, nullptr) || !chained_step(nlp, gait, xm, em, nullptr)) {
        r.message = "a perturbed chained step does not complete";
        return r;
      }
      J.col(j) = (ep - xp - (em - xm)) / (2 * h);
    }
    const Eigen::VectorXd dx = directions * J.colPivHouseholderQr().solve(-F);
    // Backtracking: far from the orbit a full step can leave the gait's domain of attraction.
    bool lowered = false;
    for (double fraction = 1.0; fraction >= 1.0 / 16 && !lowered; fraction /= 2) {
      Eigen::VectorXd trial = x + fraction * dx, trial_end;
      std::vector<Eigen::VectorXd> trial_starts;
      if (!chained_step(nlp, gait, trial, trial_end, &trial_starts)) continue;
      const Eigen::VectorXd trial_F = trial_end - trial;
      if (!(trial_F.cwiseAbs().maxCoeff() < r.final_error)) continue;
      x = trial;
      starts = std::move(trial_starts);
      F = trial_F;
      r.final_error = F.cwiseAbs().maxCoeff();
      lowered = true;
    }
    if (!lowered) break;  // at the simulation's noise, or no step along dx completes
  }
  r.converged = r.final_error <= tolerance;
  if (!r.converged) {
    char text[64];
    std::snprintf(text, sizeof text, "%.3e", r.final_error);
    r.message = "max |P(x) - x| stayed at " + std::string(text) + " after " + std::to_string(r.newton_steps) +
                " Newton steps";
    return r;
  }
  gait.starts = std::move(starts);
  return r;
}

opt::SolverOptions solver_options(const OptimisationDescription& description, const OptimiseOptions& options) {
  const SolverSettings& s = description.solver;
  opt::SolverOptions o;
  o.max_iterations = options.max_iterations.value_or(s.max_iterations);
  o.max_wall_time = options.max_time.value_or(s.max_time);
  o.tolerance = s.tolerance;
  o.constraint_tolerance = s.constraint_tolerance;
  o.print_level = s.print_level;
  o.derivative_test = options.derivative_test;
  o.derivatives = options.derivatives.value_or(s.derivatives);
  o.progress = options.progress;
  o.stop_request = options.stop_request;
  const std::string solver = options.solver.value_or(s.name);
  // Pass-through options belong to the solver they are written for.
  if (solver == s.name) {
    o.solver_specific = s.options;
  } else if (const auto it = s.options_by_solver.find(solver); it != s.options_by_solver.end()) {
    o.solver_specific = it->second;
  }
  // An explicit limit (--max-iterations) overrides the file's, its pass-through iteration limits
  // (NLopt's maxeval, Ipopt's max_iter) included: they would otherwise be applied after it.
  if (options.max_iterations) {
    o.solver_specific.erase("maxeval");
    o.solver_specific.erase("max_iter");
  }
  return o;
}

namespace {
// The solve of either transcription, judged by the multiple-shooting NLP `judge` (its simulation).
template <class Transcription>
OptimiseResult solve_and_check(const Transcription& transcription, const GaitNlp& judge, opt::Solver& solver,
                               const OptimiseOptions& options, const AcceptanceCriteria& criteria) {
  OptimiseResult result;
  const opt::SolverOptions o = solver_options(judge.description(), options);
  result.solve = solver.solve(transcription.problem(), o);
  const opt::Solution& best = !result.solve.best_point.empty() ? result.solve.best_point : result.solve.final_point;
  const Eigen::VectorXd w = best.empty() ? transcription.problem().initial_point() : best.x();
  result.best = transcription.decode(w);
  result.best_cost = best.empty() ? transcription.cost(w) : best.objective() / transcription.cost_weight();
  if (options.refine_periodic_start && !best.empty() && best.max_violation() <= 1e-3)
    result.refinement = refine_periodic_start(judge, result.best);
  result.acceptance = check_gait(judge, result.best, criteria);
  return result;
}
}  // namespace

OptimiseResult optimise(const GaitNlp& nlp, opt::Solver& solver, const OptimiseOptions& options,
                        const AcceptanceCriteria& criteria) {
  return solve_and_check(nlp, nlp, solver, options, criteria);
}

OptimiseResult optimise(const ZeroDynamicsNlp& nlp, opt::Solver& solver, const OptimiseOptions& options,
                        const AcceptanceCriteria& criteria) {
  return solve_and_check(nlp, nlp.nlp(), solver, options, criteria);
}

// ---------------------------------------------------------------------------------------------

io::GaitTable make_gait_table(const OptimisationProblem& problem, const GaitNlp& nlp, const GaitPoint& gait,
                              const AcceptanceReport& acceptance, const opt::SolveResult* solve) {
  const hzd::ClosedLoop& cl = nlp.closed_loop();
  const hzd::HybridPlant& plant = cl.plant();
  const auto& robot = plant.description();
  const auto& st = cl.state_layout();
  const auto& phases = nlp.phases();
  const Scales& sc = nlp.scales();
  const int n = plant.num_coordinates();
  // Domains in the order the step visits them.
  std::vector<const hzd::DomainControllerDescription*> domains;
  for (const Phase& ph : phases)
    if (ph.first_of_domain) domains.push_back(&cl.domain_controller(ph.domain));
  io::GaitTable t = hzd::gait_table_of(cl, gait.parameters, domains,
                                       {problem.robot_text, problem.file, problem.problem_text});

  const std::string toe = nlp.description().initial_guess.stance_toe;
  t.layout.ground_force_names = {toe + ".x", toe + ".z"};
  t.layout.ground_force_units = {"N", "N"};
  const auto& stick = t.layout.stick_point_names;

  for (size_t k = 0; k < phases.size(); ++k) io::add_start_state(t, robot, phases[k].name, gait.starts[k]);

  const GaitMetrics& m = acceptance.metrics;
  t.metrics.add("target_speed", nlp.target_speed(), "m/s");
  if (m.simulated) {
    t.metrics.add("speed", m.speed, "m/s");
    t.metrics.add("step_length", m.step_length, "m");
    t.metrics.add("step_time", m.step_time, "s");
    t.metrics.add("stance_fraction", m.contact_fraction, "");
    t.metrics.add("flight_fraction", 1.0 - m.contact_fraction, "");
    for (size_t i = 0; i < m.domain_names.size(); ++i) t.metrics.add("fraction." + m.domain_names[i], m.domain_fractions[i], "");
    t.metrics.add("cost", m.cost, to_string(nlp.description().cost.kind));
    for (Eigen::Index a = 0; a < m.peak_torque.size(); ++a)
      t.metrics.add("peak_torque." + m.actuator_names[static_cast<size_t>(a)], m.peak_torque[a], "N*m");
    t.metrics.add("peak_torque_ratio", m.peak_torque_ratio, "");
    if (std::isfinite(m.min_normal_force)) t.metrics.add("min_normal_force", m.min_normal_force, "N");
    t.metrics.add("max_friction_ratio", m.max_friction_ratio, "");
    if (std::isfinite(m.min_toe_clearance)) t.metrics.add("min_toe_clearance", m.min_toe_clearance, "m");
    t.metrics.add("peak_swing_height", m.peak_swing_height, "m");
    t.metrics.add("periodicity_error", m.periodicity_error, "");
    t.metrics.add("max_path_integral", m.max_path_integral, "");
    t.metrics.add("max_workspace_excess", m.max_workspace_excess, "");
  }
  t.metrics.add("accepted", acceptance.passed ? 1.0 : 0.0, "");

  if (solve) {
    io::SolverStats s;
    s.name = solve->solver;
    s.status = std::string(opt::to_string(solve->status)) + " (" + solve->solver_status + ")";
    s.iterations = solve->iterations;
    s.function_evaluations = solve->evaluations.objective;
    s.gradient_evaluations = solve->evaluations.gradient;
    s.wall_time = solve->wall_time;
    const opt::Solution& best = !solve->best_point.empty() ? solve->best_point : solve->final_point;
    s.objective = best.empty() ? std::nan("") : best.objective() / nlp.cost_weight();
    s.constraint_violation = best.empty() ? std::nan("") : best.max_violation();
    t.solver = s;
  }

  // Sampled trajectories, time since the start of the step.
  double t0 = 0.0;
  for (size_t k = 0; k < acceptance.phases.size(); ++k) {
    const PhaseOutcome& out = acceptance.phases[k];
    const Phase& ph = phases[k];
    const std::string domain = plant.domains()[static_cast<size_t>(ph.hybrid_domain)].name;
    io::TrajectorySegment seg;
    seg.name = std::to_string(k) + "_" + ph.name;
    seg.domain = domain;
    std::vector<int> cols;
    const auto& dc = cl.domain_controller(ph.domain);
    Eigen::Index total = 0;
    for (const auto& s : out.simulation.segments) total += s.size();
    if (total == 0) continue;
    seg.t.resize(total);
    seg.q.resize(total, n);
    seg.dq.resize(total, n);
    seg.u.resize(total, static_cast<Eigen::Index>(robot.actuators.size()));
    seg.ground_force = Eigen::MatrixXd::Zero(total, 2);
    seg.y.resize(total, dc.num_outputs());
    seg.stick_x.resize(total, static_cast<Eigen::Index>(stick.size()));
    seg.stick_z.resize(total, static_cast<Eigen::Index>(stick.size()));
    Eigen::Index row = 0;
    for (const auto& s : out.simulation.segments) {
      const auto X = s.states();
      const auto Y = s.outputs();
      const Eigen::Index fx = s.output_index("lambda." + toe + ".x"), fz = s.output_index("lambda." + toe + ".z");
      std::vector<Eigen::Index> u_rows, y_rows, stick_x_rows, stick_z_rows;
      for (const auto& a : robot.actuators) u_rows.push_back(s.output_index("u." + a.name));
      for (const auto& output : dc.outputs) y_rows.push_back(s.output_index("y." + output.name));
      for (const auto& point : stick) {
        stick_x_rows.push_back(s.output_index("point." + point + ".x"));
        stick_z_rows.push_back(s.output_index("point." + point + ".z"));
      }
      // A channel the segment lacks is written as zeros.
      auto sample = [&](Eigen::Index channel, Eigen::Index j) { return channel >= 0 ? Y(channel, j) : 0.0; };
      for (Eigen::Index j = 0; j < s.size(); ++j, ++row) {
        seg.t[row] = t0 + s.time[static_cast<size_t>(j)];
        seg.q.row(row) = X.col(j).segment(st.q_offset, n).transpose();
        seg.dq.row(row) = X.col(j).segment(st.dq_offset, n).transpose();
        for (size_t a = 0; a < u_rows.size(); ++a) seg.u(row, static_cast<Eigen::Index>(a)) = sample(u_rows[a], j);
        if (fx >= 0) seg.ground_force(row, 0) = Y(fx, j);
        if (fz >= 0) seg.ground_force(row, 1) = Y(fz, j);
        for (size_t i = 0; i < y_rows.size(); ++i) seg.y(row, static_cast<Eigen::Index>(i)) = sample(y_rows[i], j);
        for (size_t p = 0; p < stick.size(); ++p) {
          seg.stick_x(row, static_cast<Eigen::Index>(p)) = sample(stick_x_rows[p], j);
          seg.stick_z(row, static_cast<Eigen::Index>(p)) = sample(stick_z_rows[p], j);
        }
      }
    }
    t0 += out.duration;
    t.trajectories.push_back(std::move(seg));
  }
  (void)sc;
  return t;
}

}  // namespace gait::gaitopt
