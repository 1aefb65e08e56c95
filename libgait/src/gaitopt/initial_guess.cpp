#include "gait/gaitopt/initial_guess.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "../robot/toml_reader.hpp"
#include "gait/control/bezier.hpp"
#include "gait/errors.hpp"
#include "gait/hzd/problem.hpp"
#include "gait/io/robot_layout.hpp"

namespace gait::gaitopt {

namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw NoInputError(path + ": cannot be opened for reading");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string relative_to(const std::string& base_file, const std::string& path) {
  const std::filesystem::path p(path);
  if (p.is_absolute()) return p.string();
  return (std::filesystem::path(base_file).parent_path() / p).lexically_normal().string();
}

hzd::HybridModelInfo hybrid_info(const hzd::HybridPlant& plant) {
  hzd::HybridModelInfo info;
  const auto& robot = plant.description();
  for (const auto& d : plant.domains()) {
    hzd::HybridModelInfo::Domain domain;
    domain.name = d.name;
    for (int a : d.inputs) domain.inputs.push_back(robot.actuators[static_cast<size_t>(a)].name);
    for (const auto& g : d.guards) domain.guards.push_back(g.name);
    info.domains.push_back(std::move(domain));
  }
  return info;
}

}  // namespace

OptimisationProblem load_optimisation_problem(const std::string& problem_file) {
  OptimisationProblem out;
  out.file = problem_file;
  const toml::table root = robot::detail::parse_toml_file(problem_file);
  robot::detail::ParseContext context;
  context.file = problem_file;
  robot::detail::TableReader top(root, "", context);
  robot::detail::TableReader robot_section = top.table("robot");
  out.robot_file = relative_to(problem_file, robot_section.string("file"));
  out.problem_text = read_text(problem_file);
  out.plant = hzd::load_plant(out.robot_file);
  out.robot_text = read_text(out.robot_file);
  hzd::ControllerDescription controller =
      hzd::load_controller_description(problem_file, out.plant->description(), hybrid_info(*out.plant));
  hzd::ClosedLoopOptions options;
  options.correction_polynomials = false;
  out.closed_loop = std::make_shared<const hzd::ClosedLoop>(out.plant, std::move(controller), options);
  out.description = load_optimisation_description(problem_file, *out.closed_loop);
  const char* section = top.has("gait") ? "gait" : top.has("initial_gait") ? "initial_gait" : nullptr;
  if (section) out.gait = hzd::load_gait(problem_file, section, *out.closed_loop);
  if (out.description.initial_guess.method == GuessMethod::gait && !out.gait)
    throw DataError(robot::detail::format_error(problem_file, 0, "optimisation.initial_guess.method",
                                                "\"gait\" needs a [gait] or [initial_gait] section"));
  return out;
}

void impose_invariance(const hzd::ClosedLoop& cl, const Phase& phase, const Eigen::VectorXd& start,
                       bool leading_coefficients, Eigen::VectorXd& p) {
  const auto& layout = cl.parameter_layout();
  const std::string name = cl.plant().domains()[static_cast<size_t>(phase.hybrid_domain)].name;
  const hzd::VirtualConstraintStructure& vs = cl.constraint_structure(phase.hybrid_domain);
  const int n = vs.num_coordinates();
  const Eigen::VectorXd q = start.head(n), dq = start.tail(n);
  const int theta = layout.block("theta." + name).offset;
  p[theta] = vs.phase_gradient.dot(q) + vs.phase_offset;
  if (!leading_coefficients) return;
  const double rate = vs.phase_gradient.dot(dq);
  if (!(std::abs(rate) > 1e-12))
    throw ConfigError("gait optimisation: the phase variable of '" + name + "' does not move at the start of '" +
                      phase.name + "' (zero rate): no hybrid-invariant coefficients exist");
  const int alpha = layout.block("alpha." + name).offset;
  const int P = vs.num_outputs();
  const Eigen::VectorXd y = vs.output_matrix * q + vs.output_offset, ydot = vs.output_matrix * dq;
  const double f = (p[theta + 1] - p[theta]) / (vs.degree * rate);
  for (int i = 0; i < P; ++i) {
    p[alpha + i] = y[i];
    p[alpha + i + P] = y[i] + ydot[i] * f;
  }
}

GaitPoint chain_phases(const hzd::ClosedLoop& cl, const std::vector<Phase>& phases, const sim::SimulationOptions& options,
                       Eigen::VectorXd parameters, const Eigen::VectorXd& start, int first, bool exact,
                       Eigen::VectorXd* end_state) {
  const int K = static_cast<int>(phases.size());
  const int n = cl.plant().num_coordinates();
  const auto& st = cl.state_layout();
  GaitPoint g;
  g.starts.assign(static_cast<size_t>(K), Eigen::VectorXd());
  Eigen::VectorXd z = start;
  sim::Simulator simulator(cl, options);
  for (int j = 0; j < K; ++j) {
    const int k = (first + j) % K;
    const Phase& ph = phases[static_cast<size_t>(k)];
    g.starts[static_cast<size_t>(k)] = z;
    if (ph.first_of_domain) impose_invariance(cl, ph, z, exact, parameters);
    const Eigen::VectorXd x0 = cl.make_state(ph.domain, z.head(n), z.tail(n), parameters);
    const sim::SimulationResult run = simulator.run(
        ph.domain, 0.0, x0, parameters,
        sim::StopCondition::at_event(ph.domain, ph.end_guard, sim::StopCondition::Side::before_reset));
    if (run.stop_reason != sim::StopReason::reached_stop_event)
      throw ConfigError("the starting gait does not complete phase '" + ph.name + "': " + sim::to_string(run.stop_reason) +
                        (run.message.empty() ? "" : " (" + run.message + ")"));
    Eigen::VectorXd x_plus(cl.state_dim());
    cl.reset(ph.domain, ph.end_guard, run.final_state, parameters, x_plus);
    z.resize(2 * n);
    z << x_plus.segment(st.q_offset, n), x_plus.segment(st.dq_offset, n);
  }
  g.parameters = parameters;
  if (end_state) *end_state = z;
  return g;
}

int settle_gait(const hzd::ClosedLoop& cl, const std::vector<Phase>& phases, const sim::SimulationOptions& options,
                bool exact, int steps, GaitPoint& gait) {
  int done = 0;
  for (; done < steps; ++done) {
    Eigen::VectorXd next;
    GaitPoint stepped;
    try {
      stepped = chain_phases(cl, phases, options, gait.parameters, gait.starts.front(), 0, exact, &next);
    } catch (const ConfigError&) {
      break;  // the last complete step is kept
    }
    const double change = (next - gait.starts.front()).cwiseAbs().maxCoeff();
    gait = std::move(stepped);
    if (!std::isfinite(change)) break;
    gait.starts.front() = next;
    if (change <= 1e-10) break;
  }
  // The starts of the later phases follow the (possibly moved) first one.
  if (done > 0) gait = chain_phases(cl, phases, options, gait.parameters, gait.starts.front(), 0, exact);
  return done;
}

// ---------------------------------------------------------------------------------------------
// Reference motions (SLIP running, pendulum walking) and their conversion into a gait.

namespace {

double smoothstep(double s) { return s * s * (3.0 - 2.0 * s); }

struct ReferenceSample {
  int phase = 0;
  Eigen::Vector2d hip, stance_toe, swing_toe;
  double leg_force = 0.0;  // along the stance leg, pushing the hip away from the toe (stance)
};

struct ReferenceMotion {
  std::vector<double> phase_begin, phase_end;  // per phase
  double step_time = 0.0;
  std::function<ReferenceSample(double t, int phase)> at;
  std::vector<std::string> notes;
  std::optional<SlipGait> slip;
};

// Which hybrid domains hold the stance toe on the ground.
bool holds_point(const hzd::HybridPlant& plant, int hybrid, const std::string& point) {
  for (const auto& c : plant.domains()[static_cast<size_t>(hybrid)].constraints)
    if (c.kind == hzd::PlantConstraint::Kind::point && c.point == point) return true;
  return false;
}

void split_interval(const std::vector<int>& members, double begin, double end, const std::vector<double>& cuts,
                    ReferenceMotion& m) {
  // members: phases of one domain in order; cuts: interior boundaries (members.size() − 1)
  double a = begin;
  for (size_t i = 0; i < members.size(); ++i) {
    const double b = i + 1 < members.size() ? cuts[i] : end;
    m.phase_begin[static_cast<size_t>(members[i])] = a;
    m.phase_end[static_cast<size_t>(members[i])] = b;
    a = b;
  }
}

ReferenceMotion slip_motion(const OptimisationProblem& problem, const std::vector<Phase>& phases, double speed) {
  const auto& g = problem.description.initial_guess;
  const hzd::HybridPlant& plant = *problem.plant;
  const auto& robot = plant.description();
  double mass = 0.0, translational = 0.0, weight_mass = 0.0;
  for (const auto& b : robot.bodies) mass += b.mass;
  if (robot.boom) {
    translational = robot.boom->translational_mass;
    weight_mass = robot.boom->weight_mass;
  }
  SlipModel model;
  model.mass = mass + translational;
  model.gravity = robot.gravity.norm() * (mass + weight_mass) / model.mass;
  model.rest_length = g.leg_length;
  model.stiffness = g.leg_stiffness;
  const SlipGait slip = solve_slip_running(model, {speed, g.flight_fraction});

  ReferenceMotion m;
  m.slip = slip;
  m.step_time = slip.step_time;
  const int K = static_cast<int>(phases.size());
  m.phase_begin.assign(static_cast<size_t>(K), 0.0);
  m.phase_end.assign(static_cast<size_t>(K), 0.0);
  std::vector<int> stance, flight;
  for (int k = 0; k < K; ++k)
    (holds_point(plant, phases[static_cast<size_t>(k)].hybrid_domain, g.stance_toe) ? stance : flight).push_back(k);
  if (stance.empty() || flight.empty())
    throw ConfigError("SLIP initial guess: the step needs a domain that holds '" + g.stance_toe +
                      "' on the ground (stance) followed by one that does not (flight)");
  for (int k : stance)
    if (k > stance.back() || k > flight.front())
      throw ConfigError("SLIP initial guess: the step must be stance phases followed by flight phases");
  std::vector<double> cuts;
  if (stance.size() == 2)
    cuts.push_back(slip.min_leg_time);
  else
    for (size_t i = 1; i < stance.size(); ++i) cuts.push_back(slip.stance_time * static_cast<double>(i) / stance.size());
  split_interval(stance, 0.0, slip.stance_time, cuts, m);
  std::vector<double> flight_cuts;
  for (size_t i = 1; i < flight.size(); ++i)
    flight_cuts.push_back(slip.stance_time + slip.flight_time * static_cast<double>(i) / flight.size());
  split_interval(flight, slip.stance_time, slip.step_time, flight_cuts, m);

  const double r0 = g.leg_length;
  const double theta = slip.touchdown_angle;
  const double trailing_length = r0 - g.trailing_retraction;
  const double trailing_angle = slip.liftoff_angle;
  const SlipSample first = slip.at(0.0);
  // The swing toe starts where the trailing leg ends the previous flight and lands one step ahead.
  const Eigen::Vector2d swing_start(first.x + trailing_length * std::sin(trailing_angle),
                                    first.z - trailing_length * std::cos(trailing_angle));
  const Eigen::Vector2d swing_end(slip.step_length, 0.0);
  const double height = g.swing_height;
  const double Ts = slip.stance_time, Tf = slip.flight_time, T = slip.step_time;
  m.at = [=](double t, int phase) {
    ReferenceSample r;
    r.phase = phase;
    const SlipSample h = slip.at(std::clamp(t, 0.0, T));
    r.hip = {h.x, h.z};
    if (t <= Ts) {
      r.stance_toe = {0.0, 0.0};
      r.leg_force = h.force;
    } else {
      const double tau = std::clamp((t - Ts) / Tf, 0.0, 1.0);
      const double length = r0 + (trailing_length - r0) * tau;
      const double angle = slip.liftoff_angle + (trailing_angle - slip.liftoff_angle) * tau;
      r.stance_toe = r.hip + Eigen::Vector2d(length * std::sin(angle), -length * std::cos(angle));
    }
    const double sigma = std::clamp(t / T, 0.0, 1.0);
    const double blend = smoothstep(sigma);
    r.swing_toe = swing_start + blend * (swing_end - swing_start);
    // Linear descent plus a parabolic bump: the toe leaves and meets the ground with a vertical
    // velocity, so that the touchdown guard is crossed transversally.
    r.swing_toe[1] = swing_start[1] * (1.0 - sigma) + 4.0 * height * sigma * (1 - sigma);
    return r;
  };
  std::ostringstream note;
  note << "SLIP: m = " << model.mass << " kg, k = " << model.stiffness << " N/m, r0 = " << r0
       << " m: touchdown angle " << theta << " rad, stance " << Ts << " s, flight " << Tf << " s, step length "
       << slip.step_length << " m, apex " << slip.apex_height << " m, deepest leg " << slip.min_leg_length << " m";
  m.notes.push_back(note.str());
  return m;
}

ReferenceMotion walking_motion(const OptimisationProblem& problem, const std::vector<Phase>& phases, double speed) {
  const auto& g = problem.description.initial_guess;
  const auto& robot = problem.plant->description();
  const int K = static_cast<int>(phases.size());
  const double r0 = g.leg_length, L = g.step_length;
  if (!(L < 2.0 * r0)) throw ConfigError("walking initial guess: step_length must be below twice leg_length");
  const double theta = std::asin(L / (2.0 * r0));
  const double gravity = robot.gravity.norm();
  const double T = L / speed;
  // Inverted pendulum: v(φ)² = v_mid² + 2 g r₀ (1 − cos φ); choose v_mid so that the sweep from θ
  // to −θ takes T. The sweep time falls monotonically with v_mid: bisection.
  const int grid = 2001;
  auto sweep_time = [&](double v_mid, std::vector<double>* times) {
    double t = 0.0;
    if (times) times->assign(grid, 0.0);
    for (int i = 1; i < grid; ++i) {
      const double a = theta - 2.0 * theta * (i - 1) / (grid - 1), b = theta - 2.0 * theta * i / (grid - 1);
      const double va = std::sqrt(v_mid * v_mid + 2 * gravity * r0 * (1 - std::cos(a)));
      const double vb = std::sqrt(v_mid * v_mid + 2 * gravity * r0 * (1 - std::cos(b)));
      t += 0.5 * r0 * (a - b) * (1.0 / va + 1.0 / vb);
      if (times) (*times)[static_cast<size_t>(i)] = t;
    }
    return t;
  };
  double lo = 1e-3, hi = 100.0;
  if (sweep_time(lo, nullptr) < T)
    throw ConfigError("walking initial guess: the step is too slow for an inverted pendulum of this length");
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (sweep_time(mid, nullptr) > T ? lo : hi) = mid;
  }
  std::vector<double> times;
  sweep_time(0.5 * (lo + hi), &times);
  const double scale = T / times.back();
  for (double& t : times) t *= scale;

  ReferenceMotion m;
  m.step_time = T;
  m.phase_begin.assign(static_cast<size_t>(K), 0.0);
  m.phase_end.assign(static_cast<size_t>(K), 0.0);
  std::vector<int> all;
  for (int k = 0; k < K; ++k) all.push_back(k);
  std::vector<double> cuts;
  for (int k = 1; k < K; ++k) cuts.push_back(T * k / K);
  split_interval(all, 0.0, T, cuts, m);
  const double height = g.swing_height;
  m.at = [=](double t, int phase) {
    ReferenceSample r;
    r.phase = phase;
    const double tc = std::clamp(t, 0.0, T);
    const auto it = std::upper_bound(times.begin(), times.end(), tc);
    const size_t j = std::clamp<size_t>(static_cast<size_t>(it - times.begin()), 1, times.size() - 1);
    const double w = (tc - times[j - 1]) / std::max(times[j] - times[j - 1], 1e-300);
    const double a = theta - 2.0 * theta * (static_cast<double>(j - 1) + w) / (grid - 1);
    r.hip = {-r0 * std::sin(a), r0 * std::cos(a)};
    r.stance_toe = {0.0, 0.0};
    const double sigma = tc / T;
    // A parabolic arc: the toe lifts off and lands with a vertical velocity (transversal guard).
    r.swing_toe = {-L + 2.0 * L * smoothstep(sigma), 4.0 * height * sigma * (1 - sigma)};
    return r;
  };
  std::ostringstream note;
  note << "walking: inverted pendulum r0 = " << r0 << " m, step " << L << " m in " << T << " s, leg sweep +-" << theta
       << " rad";
  m.notes.push_back(note.str());
  return m;
}

// Inverse kinematics of the reference: configurations q with the hip and both toes where the
// reference puts them, the posture coordinates held, the domain's pinned coordinates at their
// values and every unpinned spring in static balance with the stance-leg force.
class ReferenceKinematics {
 public:
  ReferenceKinematics(const OptimisationProblem& problem, const std::vector<Phase>& phases)
      : plant_(*problem.plant), robot_(problem.plant->description()), phases_(phases),
        guess_(problem.description.initial_guess) {
    hip_ = robot_.point_index(guess_.hip_point);
    stance_ = robot_.point_index(guess_.stance_toe);
    swing_ = robot_.point_index(guess_.swing_toe);
    n_ = robot_.num_coordinates();
    q_ = Eigen::VectorXd::Zero(n_);
    for (const auto& limit : robot_.limits) {
      int only = -1, count = 0;
      for (int k = 0; k < n_; ++k)
        if (limit.coordinate.coefficients[k] != 0.0) {
          only = k;
          ++count;
        }
      if (count == 1 && limit.coordinate.coefficients[only] == 1.0 && limit.coordinate.offset == 0.0)
        q_[only] = 0.5 * (limit.lower + limit.upper);
    }
    for (const auto& [name, value] : guess_.ik_start) q_[robot_.coordinate_index(name)] = value;
  }

  /// Solves for the sample; continues from the last solution. Throws ConfigError if it fails.
  Eigen::VectorXd solve(const ReferenceSample& r) {
    const int hybrid = phases_[static_cast<size_t>(r.phase)].hybrid_domain;
    auto residual = [&](const Eigen::VectorXd& q) {
      std::vector<double> out;
      auto add_point = [&](int point, const Eigen::Vector2d& target) {
        const auto p = plant_.point_position(point, q);
        out.push_back(p[0] - target[0]);
        out.push_back(p[1] - target[1]);
      };
      add_point(hip_, r.hip);
      add_point(stance_, r.stance_toe);
      add_point(swing_, r.swing_toe);
      for (const auto& [name, value] : guess_.posture) out.push_back(q[robot_.coordinate_index(name)] - value);
      std::vector<bool> pinned(static_cast<size_t>(n_), false);
      for (const auto& c : plant_.domains()[static_cast<size_t>(hybrid)].constraints)
        if (c.kind == hzd::PlantConstraint::Kind::coordinate) {
          out.push_back(q[c.coordinate] - c.value);
          pinned[static_cast<size_t>(c.coordinate)] = true;
        }
      const auto hip = plant_.point_position(hip_, q), toe = plant_.point_position(stance_, q);
      Eigen::Vector2d force = Eigen::Vector2d::Zero();
      if (r.leg_force > 0.0 && (hip - toe).norm() > 0.0) force = r.leg_force * (hip - toe).normalized();
      const Eigen::MatrixXd J = plant_.point_jacobian(stance_, q);
      const Eigen::VectorXd generalised = J.transpose() * force;
      for (const auto& s : robot_.springs) {
        Eigen::Index j = -1;
        double best = 0.0;
        bool touches_pinned = false;
        for (int k = 0; k < n_; ++k) {
          const double c = s.deflection.coefficients[k];
          if (c == 0.0) continue;
          if (pinned[static_cast<size_t>(k)]) touches_pinned = true;
          if (std::abs(c) > best) {
            best = std::abs(c);
            j = k;
          }
        }
        if (touches_pinned || j < 0 || s.stiffness <= 0.0) continue;
        const double c = s.deflection.coefficients[j];
        const double deflection = s.deflection.value(q) - s.rest;
        // c (−k (s − rest)) + Q_ground,j = 0, in units of q_j.
        out.push_back((-c * s.stiffness * deflection + generalised[j]) / (s.stiffness * c * c));
      }
      return Eigen::Map<Eigen::VectorXd>(out.data(), static_cast<Eigen::Index>(out.size())).eval();
    };
    Eigen::VectorXd q = q_;
    Eigen::VectorXd F = residual(q);
    for (int it = 0; it < 100 && F.cwiseAbs().maxCoeff() > 1e-11; ++it) {
      Eigen::MatrixXd J(F.size(), n_);
      for (int k = 0; k < n_; ++k) {
        const double h = 1e-7 * std::max(1.0, std::abs(q[k]));
        Eigen::VectorXd qp = q, qm = q;
        qp[k] += h;
        qm[k] -= h;
        J.col(k) = (residual(qp) - residual(qm)) / (2 * h);
      }
      const Eigen::VectorXd step = J.completeOrthogonalDecomposition().solve(-F);
      double lambda = 1.0;
      for (; lambda > 1e-4; lambda *= 0.5) {
        const Eigen::VectorXd candidate = q + lambda * step;
        const Eigen::VectorXd Fc = residual(candidate);
        if (Fc.norm() < F.norm()) {
          q = candidate;
          F = Fc;
          break;
        }
      }
      if (lambda <= 1e-4) break;
    }
    if (!(F.cwiseAbs().maxCoeff() <= 1e-8))
      throw ConfigError("initial guess: no configuration reaches the reference (hip at (" + std::to_string(r.hip[0]) +
                        ", " + std::to_string(r.hip[1]) + ") m, residual " + std::to_string(F.cwiseAbs().maxCoeff()) +
                        "); adjust leg_length, swing_height or ik_start");
    q_ = q;
    return q;
  }

  void restart(const Eigen::VectorXd& q) { q_ = q; }
  const Eigen::VectorXd& last() const { return q_; }

 private:
  const hzd::HybridPlant& plant_;
  const robot::RobotDescription& robot_;
  const std::vector<Phase>& phases_;
  const GuessSettings& guess_;
  int hip_ = -1, stance_ = -1, swing_ = -1, n_ = 0;
  Eigen::VectorXd q_;
};

struct PhaseSamples {
  std::vector<double> t;
  std::vector<Eigen::VectorXd> q, dq, ddq;
};

// q, q̇, q̈ along phase k at `count` times from its begin to its end (one-sided differences at
// the ends so that every sample lies inside the phase).
PhaseSamples sample_phase(ReferenceKinematics& ik, const ReferenceMotion& m, int k, int count) {
  const double a = m.phase_begin[static_cast<size_t>(k)], b = m.phase_end[static_cast<size_t>(k)];
  const double h = 1e-4 * (b - a);
  PhaseSamples s;
  for (int i = 0; i < count; ++i) {
    const double t = a + (b - a) * i / (count - 1);
    const double t0 = std::clamp(t - h, a, b - 2 * h);  // three points t0, t0 + h, t0 + 2h inside [a, b]
    Eigen::VectorXd q[3];
    for (int j = 0; j < 3; ++j) q[j] = ik.solve(m.at(t0 + j * h, k));
    const double u = (t - t0) / h;  // 0, 1 or 2: position of t among the three points
    // Quadratic through the three points, differentiated at t.
    const Eigen::VectorXd d1 = (q[1] - q[0]) / h, d2 = (q[2] - 2 * q[1] + q[0]) / (h * h);
    s.t.push_back(t);
    s.q.push_back(ik.solve(m.at(t, k)));
    s.dq.push_back(d1 + d2 * h * (u - 0.5));
    s.ddq.push_back(d2);
  }
  return s;
}

Eigen::MatrixXd fit_bezier(const std::vector<double>& s, const Eigen::MatrixXd& values, int degree) {
  // values: samples × outputs; least squares in the Bernstein basis.
  Eigen::MatrixXd B(static_cast<Eigen::Index>(s.size()), degree + 1);
  for (size_t i = 0; i < s.size(); ++i) B.row(static_cast<Eigen::Index>(i)) = control::bernstein_basis(degree, s[i]).transpose();
  return B.colPivHouseholderQr().solve(values).transpose();  // outputs × (M + 1)
}

GaitPoint gait_from_reference(const OptimisationProblem& problem, const std::vector<Phase>& phases,
                              const ReferenceMotion& m, GuessReport* report) {
  const hzd::ClosedLoop& cl = *problem.closed_loop;
  const hzd::HybridPlant& plant = *problem.plant;
  const auto& layout = cl.parameter_layout();
  const int K = static_cast<int>(phases.size());
  const int n = plant.num_coordinates();
  ReferenceKinematics ik(problem, phases);
  std::vector<PhaseSamples> samples;
  for (int k = 0; k < K; ++k) samples.push_back(sample_phase(ik, m, k, 61));

  Eigen::VectorXd p = Eigen::VectorXd::Zero(layout.size());
  std::vector<int> seen;
  for (int k = 0; k < K; ++k) {
    const Phase& ph = phases[static_cast<size_t>(k)];
    if (!ph.first_of_domain) continue;
    const std::string name = plant.domains()[static_cast<size_t>(ph.hybrid_domain)].name;
    const auto& vs = cl.constraint_structure(ph.hybrid_domain);
    std::vector<int> members;
    for (int j = 0; j < K; ++j)
      if (phases[static_cast<size_t>(j)].hybrid_domain == ph.hybrid_domain) members.push_back(j);
    std::vector<Eigen::VectorXd> qs;
    for (int j : members)
      for (size_t i = 0; i < samples[static_cast<size_t>(j)].q.size(); ++i) qs.push_back(samples[static_cast<size_t>(j)].q[i]);
    // The domain's last phase ends where s = phase_end, inside the polynomial's range.
    const double theta_plus = vs.phase_gradient.dot(qs.front()) + vs.phase_offset;
    const double theta_end = vs.phase_gradient.dot(qs.back()) + vs.phase_offset;
    const double theta_minus = theta_plus + (theta_end - theta_plus) / problem.description.constraints.phase_end;
    if (theta_plus == theta_end) throw ConfigError("initial guess: the phase variable of '" + name + "' does not move");
    std::vector<double> s;
    Eigen::MatrixXd Y(static_cast<Eigen::Index>(qs.size()), vs.num_outputs());
    for (size_t i = 0; i < qs.size(); ++i) {
      s.push_back((vs.phase_gradient.dot(qs[i]) + vs.phase_offset - theta_plus) / (theta_minus - theta_plus));
      Y.row(static_cast<Eigen::Index>(i)) = (vs.output_matrix * qs[i] + vs.output_offset).transpose();
    }
    const Eigen::MatrixXd alpha = fit_bezier(s, Y, vs.degree);
    const auto& block = layout.block("alpha." + name);
    for (int kk = 0; kk <= vs.degree; ++kk)
      for (int i = 0; i < vs.num_outputs(); ++i) p[block.offset + i + vs.num_outputs() * kk] = alpha(i, kk);
    p[layout.entry("theta." + name + ".plus")] = theta_plus;
    p[layout.entry("theta." + name + ".minus")] = theta_minus;
    const auto& dc = cl.domain_controller(ph.domain);
    for (size_t j = 1; j < members.size(); ++j) {
      const auto& first = samples[static_cast<size_t>(members[j])].q.front();
      p[layout.entry("switch." + name + "." + dc.subphases[j])] = vs.phase_gradient.dot(first) + vs.phase_offset;
    }
    // Virtual compliance: fit u = −k (c·q − q̄) to the inverse-dynamics inputs of each subphase.
    for (int j : members) {
      const Phase& sub = phases[static_cast<size_t>(j)];
      const PhaseSamples& S = samples[static_cast<size_t>(j)];
      for (const auto& vc : dc.virtual_compliance) {
        Eigen::MatrixXd A(static_cast<Eigen::Index>(S.q.size()), 2);
        Eigen::VectorXd u(static_cast<Eigen::Index>(S.q.size()));
        for (size_t i = 0; i < S.q.size(); ++i) {
          hzd::AffineDynamics<double> dyn;
          plant.dynamics(sub.hybrid_domain, S.q[i], S.dq[i], dyn);
          const Eigen::VectorXd inputs = dyn.ddq_input.completeOrthogonalDecomposition().solve(S.ddq[i] - dyn.ddq_drift);
          A(static_cast<Eigen::Index>(i), 0) = -vc.coordinate.value(S.q[i]);
          A(static_cast<Eigen::Index>(i), 1) = 1.0;
          u[static_cast<Eigen::Index>(i)] = inputs[vc.input_index];
        }
        Eigen::Vector2d kb = A.colPivHouseholderQr().solve(u);
        const double slope = kb[0];
        double stiffness = slope, rest = 0.0;
        const double mean_c = -A.col(0).mean();
        const bool spring_like = stiffness > 0.0 && std::isfinite(stiffness);
        if (!spring_like) {
          // No spring-like relation in the reference: a soft compliance about the mean position.
          stiffness = 1.0;
          rest = mean_c + u.mean() / stiffness;
        } else {
          rest = kb[1] / stiffness;
        }
        p[layout.entry("vc." + sub.name + "." + vc.input + ".stiffness")] = stiffness;
        p[layout.entry("vc." + sub.name + "." + vc.input + ".rest")] = rest;
        if (report) {
          std::ostringstream note;
          note << sub.name << ": virtual compliance of " << vc.input << " fitted as k_vc = " << stiffness
               << ", q_bar = " << rest;
          // A reference leg stiffer than the robot's series spring makes the motor lengthen the
          // leg under load: the inputs fall as the coordinate rises and no k_vc > 0 fits them.
          if (!spring_like)
            note << " (the reference's inputs give slope " << slope << " <= 0: no spring-like relation, so a soft "
                 << "compliance about the mean; with a series spring, the reference leg is likely stiffer than the "
                 << "spring allows: lower leg_stiffness)";
          report->notes.push_back(note.str());
        }
      }
    }
  }
  GaitPoint g;
  g.parameters = p;
  for (int k = 0; k < K; ++k) {
    Eigen::VectorXd z(2 * n);
    z << samples[static_cast<size_t>(k)].q.front(), samples[static_cast<size_t>(k)].dq.front();
    g.starts.push_back(z);
  }
  return g;
}

sim::SimulationOptions guess_simulation_options(const OptimisationDescription& d) {
  sim::SimulationOptions o;
  o.rel_tol = d.simulation.rel_tol;
  o.abs_tol = d.simulation.abs_tol;
  o.t_max = d.simulation.max_phase_time;
  o.max_events = 1;
  o.max_num_steps = 20000;
  o.record_trajectory = false;
  o.record_events = false;
  return o;
}

void settle(const OptimisationProblem& problem, const std::vector<Phase>& phases, bool exact, GaitPoint& g,
            GuessReport* report) {
  const int steps = problem.description.initial_guess.settle_steps;
  if (steps <= 0) return;
  const int n = problem.plant->num_coordinates();
  const sim::SimulationOptions o = guess_simulation_options(problem.description);
  // Periodicity defect before and after: the start of the next step against this one's.
  auto defect = [&](const GaitPoint& gait) {
    Eigen::VectorXd next;
    try {
      chain_phases(*problem.closed_loop, phases, o, gait.parameters, gait.starts.front(), 0, exact, &next);
    } catch (const ConfigError&) {
      return std::numeric_limits<double>::infinity();
    }
    return (next - gait.starts.front()).cwiseAbs().maxCoeff();
  };
  const double before = defect(g);
  GaitPoint settled = g;
  const int done = settle_gait(*problem.closed_loop, phases, o, exact, steps, settled);
  const double after = defect(settled);
  (void)n;
  if (after < before) g = std::move(settled);
  if (report) {
    std::ostringstream note;
    note << "settling: " << done << " closed-loop steps, periodicity defect " << before << " -> " << after
         << (after < before ? "" : " (kept the unsettled start)");
    report->notes.push_back(note.str());
  }
}

}  // namespace

GaitPoint initial_gait(const OptimisationProblem& problem, double target_speed, GuessReport* report) {
  const hzd::ClosedLoop& cl = *problem.closed_loop;
  const std::vector<Phase> phases = step_phases(cl);
  const bool exact = problem.description.variables.hybrid_invariance == InvarianceMode::exact;
  const GuessMethod method = problem.description.initial_guess.method;
  if (report) report->method = to_string(method);
  if (method == GuessMethod::gait) {
    const auto [domain, x0] = hzd::initial_state(cl, *problem.gait);
    int first = -1;
    for (size_t k = 0; k < phases.size(); ++k)
      if (phases[k].domain == domain) first = static_cast<int>(k);
    if (first < 0) throw ConfigError("the gait's initial state is in domain '" + cl.domain_name(domain) + "', not in the step");
    const int n = cl.plant().num_coordinates();
    const auto& st = cl.state_layout();
    Eigen::VectorXd z(2 * n);
    z << x0.segment(st.q_offset, n), x0.segment(st.dq_offset, n);
    sim::SimulationOptions o;
    o.rel_tol = problem.description.simulation.rel_tol;
    o.abs_tol = problem.description.simulation.abs_tol;
    o.t_max = problem.description.simulation.max_phase_time;
    o.max_events = 1;
    o.max_num_steps = 20000;
    o.record_trajectory = false;
    o.record_events = false;
    if (report) report->notes.push_back("starting gait: the problem's gait section, simulated through one step");
    GaitPoint g = chain_phases(cl, phases, o, problem.gait->parameters, z, first, exact);
    // Re-express each domain's curve over a phase range whose end the phase reaches at
    // s = phase_end, then simulate again.
    const double target = problem.description.constraints.phase_end;
    bool changed = false;
    for (const auto& ph : phases) {
      if (!ph.last_of_domain) continue;
      const int k = static_cast<int>(&ph - phases.data());
      const std::string name = cl.plant().domains()[static_cast<size_t>(ph.hybrid_domain)].name;
      const auto& vs = cl.constraint_structure(ph.hybrid_domain);
      const auto& layout = cl.parameter_layout();
      sim::Simulator simulator(cl, o);
      const Eigen::VectorXd& zk = g.starts[static_cast<size_t>(k)];
      const Eigen::VectorXd x0k = cl.make_state(ph.domain, zk.head(n), zk.tail(n), g.parameters);
      const auto run = simulator.run(ph.domain, 0.0, x0k, g.parameters,
                                     sim::StopCondition::at_event(ph.domain, ph.end_guard, sim::StopCondition::Side::before_reset));
      const double theta_end = vs.phase_gradient.dot(run.final_state.segment(st.q_offset, n)) + vs.phase_offset;
      const int t0 = layout.entry("theta." + name + ".plus"), t1 = layout.entry("theta." + name + ".minus");
      const double tp = g.parameters[t0], tm = g.parameters[t1];
      const double s_end = (theta_end - tp) / (tm - tp);
      if (std::abs(s_end - target) < 1e-3 || !(s_end > 0.0)) continue;
      const double tm_new = tp + (theta_end - tp) / target;
      const auto& block = layout.block("alpha." + name);
      const int P = vs.num_outputs(), M = vs.degree;
      Eigen::MatrixXd alpha(P, M + 1);
      for (int kk = 0; kk <= M; ++kk)
        for (int i = 0; i < P; ++i) alpha(i, kk) = g.parameters[block.offset + i + P * kk];
      const control::Bezier<double> old_curve(alpha);
      const int samples = 4 * (M + 1);
      std::vector<double> s_new;
      Eigen::MatrixXd values(samples, P);
      for (int j = 0; j < samples; ++j) {
        const double sn = static_cast<double>(j) / (samples - 1);
        const double so = sn * (tm_new - tp) / (tm - tp);
        s_new.push_back(sn);
        // Beyond s = 1 the closed loop continues the curve by its second-order Taylor expansion.
        const double ds = so - 1.0;
        values.row(j) = (so <= 1.0 ? old_curve.value(so)
                                   : Eigen::VectorXd(old_curve.value(1.0) + ds * old_curve.d_ds(1.0) +
                                                     0.5 * ds * ds * old_curve.d2_ds2(1.0)))
                            .transpose();
      }
      const Eigen::MatrixXd fitted = fit_bezier(s_new, values, M);
      for (int kk = 0; kk <= M; ++kk)
        for (int i = 0; i < P; ++i) g.parameters[block.offset + i + P * kk] = fitted(i, kk);
      g.parameters[t1] = tm_new;
      changed = true;
      if (report) {
        std::ostringstream note;
        note << name << ": the starting gait ends at s = " << s_end << "; its curve is re-expressed over theta in [" << tp
             << ", " << tm_new << "] so that it ends at s = " << target;
        report->notes.push_back(note.str());
      }
    }
    if (changed) g = chain_phases(cl, phases, o, g.parameters, g.starts[static_cast<size_t>(first)], first, exact);
    settle(problem, phases, exact, g, report);
    return g;
  }
  const ReferenceMotion motion = method == GuessMethod::slip ? slip_motion(problem, phases, target_speed)
                                                             : walking_motion(problem, phases, target_speed);
  if (report) {
    report->notes.insert(report->notes.end(), motion.notes.begin(), motion.notes.end());
    report->slip = motion.slip;
  }
  GaitPoint g = gait_from_reference(problem, phases, motion, report);
  for (size_t k = 0; k < phases.size(); ++k)
    if (phases[k].first_of_domain) impose_invariance(cl, phases[k], g.starts[k], exact, g.parameters);
  settle(problem, phases, exact, g, report);
  return g;
}

GaitPoint gait_from_table(const io::GaitTable& table, const hzd::ClosedLoop& cl) {
  const auto& layout = cl.parameter_layout();
  const std::vector<Phase> phases = step_phases(cl);
  const auto& robot = cl.plant().description();
  GaitPoint g;
  g.parameters.resize(layout.size());
  auto missing_entry = [](const std::string& name) {
    return DataError("gait table: parameter '" + name + "' is missing (a warm start needs a table written by "
                     "`gait optimize` for the same controller)");
  };
  auto value = [&](const std::string& name) {
    const Eigen::Index i = table.parameters.find(name);
    if (i < 0) throw missing_entry(name);
    return table.parameters.values[i];
  };
  for (int i = 0; i < layout.size(); ++i) g.parameters[i] = value("p." + layout.entry_name(i));
  for (const auto& ph : phases) {
    std::string missing;
    const auto z = io::start_state(table, robot, ph.name, &missing);
    if (!z) throw missing_entry(missing);
    g.starts.push_back(*z);
  }
  return g;
}

}  // namespace gait::gaitopt
