#include "gait/gaitopt/slip.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "gait/errors.hpp"
#include "gait/numerics/bracketed_root.hpp"

namespace gait::gaitopt {

namespace {

using State = Eigen::Vector4d;  // x, z, vx, vz

State stance_rate(const SlipModel& m, const State& s) {
  const double r = std::hypot(s[0], s[1]);
  const double force = m.stiffness * (m.rest_length - r);
  State rate;
  rate << s[2], s[3], force * s[0] / (r * m.mass), force * s[1] / (r * m.mass) - m.gravity;
  return rate;
}

State rk4_step(const SlipModel& m, const State& s, double h) {
  const State k1 = stance_rate(m, s);
  const State k2 = stance_rate(m, s + 0.5 * h * k1);
  const State k3 = stance_rate(m, s + 0.5 * h * k2);
  const State k4 = stance_rate(m, s + h * k3);
  return s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

SlipSample make_sample(const SlipModel& m, double t, const State& s) {
  SlipSample out;
  out.t = t;
  out.x = s[0];
  out.z = s[1];
  out.vx = s[2];
  out.vz = s[3];
  out.leg_length = std::hypot(s[0], s[1]);
  out.leg_angle = std::atan2(-s[0], s[1]);
  out.force = std::max(0.0, m.stiffness * (m.rest_length - out.leg_length));
  return out;
}

void require_positive(double value, const char* name) {
  if (!std::isfinite(value) || !(value > 0.0))
    throw DataError(std::string("SLIP initial guess: ") + name + " must be finite and > 0, got " +
                    std::to_string(value));
}

}  // namespace

namespace {

// Integrates the stance from s (at time 0) until the leg re-extends to r₀ (outwards); the last
// sample is the liftoff state. Empty if the hip reaches the ground or max_time passes first.
std::vector<SlipSample> integrate_to_extension(const SlipModel& model, State s, double step, double max_time) {
  std::vector<SlipSample> samples;
  double t = 0.0;
  samples.push_back(make_sample(model, t, s));
  const double r0 = model.rest_length;
  while (t < max_time) {
    const State next = rk4_step(model, s, step);
    if (!(next[1] > 0.0) || !next.allFinite()) return {};
    const double r_next = std::hypot(next[0], next[1]);
    if (r_next >= r0 && (next[0] * next[2] + next[1] * next[3]) > 0.0) {
      // Liftoff inside this step: regula falsi (Illinois) on r(τ) − r₀ over RK4 steps of size τ,
      // which is smooth in τ and in the initial state.
      // The bracket's b end keeps the sign of r_next − r₀: the leg at or just past r₀.
      const auto excess = [&](double tau) {
        const State at = rk4_step(model, s, tau);
        return std::hypot(at[0], at[1]) - r0;
      };
      const double b = numerics::illinois_root(excess, 0.0, step, std::hypot(s[0], s[1]) - r0, r_next - r0,
                                               1e-15 * step, 1e-15 * r0, 200).b;
      samples.push_back(make_sample(model, t + b, b == step ? next : rk4_step(model, s, b)));
      return samples;
    }
    s = next;
    t += step;
    samples.push_back(make_sample(model, t, s));
  }
  return {};
}

// One trial of the symmetric formulation: from mid-stance (leg vertical, hip at height z_mid
// moving forward at ẋ_mid, ż = 0) to liftoff; the first half of the stance is the mirror image,
// and the flight from liftoff back to the same height is ballistic, so the gait is periodic by
// construction and only speed and flight fraction remain as residuals.
struct Trial {
  bool valid = false;
  SlipSample liftoff;
  double stance_time = 0.0, flight_time = 0.0, step_length = 0.0;
  Eigen::Vector2d residual = Eigen::Vector2d::Constant(std::nan(""));
};

Trial run_trial(const SlipModel& m, const SlipTarget& target, const Eigen::Vector2d& u, double step,
                double max_time) {
  Trial trial;
  if (!(u[0] > 0.0 && u[0] < m.rest_length) || !(u[1] > 0.0)) return trial;
  State mid;
  mid << 0.0, u[0], u[1], 0.0;
  const std::vector<SlipSample> half = integrate_to_extension(m, mid, step, max_time);
  if (half.empty()) return trial;
  trial.liftoff = half.back();
  if (!(trial.liftoff.vz > 0.0)) return trial;  // no flight: not a running gait
  trial.stance_time = 2.0 * trial.liftoff.t;
  trial.flight_time = 2.0 * trial.liftoff.vz / m.gravity;
  trial.step_length = 2.0 * trial.liftoff.x + trial.liftoff.vx * trial.flight_time;
  const double step_time = trial.stance_time + trial.flight_time;
  trial.residual << (trial.step_length / step_time - target.speed) / target.speed,
      trial.flight_time / step_time - target.flight_fraction;
  trial.valid = trial.residual.allFinite();
  return trial;
}

}  // namespace

std::vector<SlipSample> simulate_slip_stance(const SlipModel& model, double touchdown_angle,
                                             const Eigen::Vector2d& touchdown_velocity, double step,
                                             double max_time) {
  State s;
  s << -model.rest_length * std::sin(touchdown_angle), model.rest_length * std::cos(touchdown_angle),
      touchdown_velocity[0], touchdown_velocity[1];
  // The leg must start compressing, or there is no stance.
  if (!(s[0] * s[2] + s[1] * s[3] < 0.0) || !(s[1] > 0.0)) return {};
  return integrate_to_extension(model, s, step, max_time);
}

SlipSample SlipGait::at(double t) const {
  if (!(t >= 0.0) || t > step_time * (1.0 + 1e-12) || stance.size() < 2)
    throw std::out_of_range("SlipGait::at: time " + std::to_string(t) + " outside [0, " + std::to_string(step_time) + "]");
  const SlipSample& lo = stance.back();
  if (t <= lo.t) {
    const auto it = std::upper_bound(stance.begin(), stance.end(), t,
                                     [](double value, const SlipSample& sample) { return value < sample.t; });
    const size_t j = std::clamp<size_t>(static_cast<size_t>(it - stance.begin()), 1, stance.size() - 1);
    const SlipSample& a = stance[j - 1];
    const SlipSample& b = stance[j];
    const double h = b.t - a.t;
    const double tau = h > 0.0 ? (t - a.t) / h : 0.0;
    // Cubic Hermite on positions (with the velocities) and on velocities (with the accelerations).
    const double h00 = 2 * tau * tau * tau - 3 * tau * tau + 1, h10 = tau * tau * tau - 2 * tau * tau + tau;
    const double h01 = -2 * tau * tau * tau + 3 * tau * tau, h11 = tau * tau * tau - tau * tau;
    State sa, sb;
    sa << a.x, a.z, a.vx, a.vz;
    sb << b.x, b.z, b.vx, b.vz;
    const State ra = stance_rate(model, sa), rb = stance_rate(model, sb);
    State s = h00 * sa + h10 * h * ra + h01 * sb + h11 * h * rb;
    return make_sample(model, t, s);
  }
  const double tau = t - lo.t;
  SlipSample f;
  f.t = t;
  f.x = lo.x + lo.vx * tau;
  f.z = lo.z + lo.vz * tau - 0.5 * model.gravity * tau * tau;
  f.vx = lo.vx;
  f.vz = lo.vz - model.gravity * tau;
  f.leg_length = model.rest_length;
  f.leg_angle = liftoff_angle;
  f.force = 0.0;
  return f;
}

SlipGait solve_slip_running(const SlipModel& model, const SlipTarget& target, const SlipSolveOptions& options) {
  require_positive(model.mass, "mass");
  require_positive(model.gravity, "gravity");
  require_positive(model.rest_length, "rest_length");
  require_positive(model.stiffness, "stiffness");
  require_positive(target.speed, "speed");
  if (!(target.flight_fraction > 0.0 && target.flight_fraction < 1.0))
    throw DataError("SLIP initial guess: flight_fraction must lie in (0, 1), got " +
                    std::to_string(target.flight_fraction));
  if (options.stance_steps < 10 || options.max_iterations < 1 || !(options.tolerance > 0.0))
    throw std::invalid_argument("solve_slip_running: bad solver options");

  // Estimates: a stance of half a spring-mass period at the mean speed, and a sinusoidal leg
  // force whose impulse carries the weight over the whole step, F_peak = π m g / (2 (1 − φ)).
  const double omega = std::sqrt(model.stiffness / model.mass);
  const double stance_estimate = M_PI / omega;
  const double peak_force = M_PI * model.mass * model.gravity / (2.0 * (1.0 - target.flight_fraction));
  Eigen::Vector2d u(std::max(0.5 * model.rest_length, model.rest_length - peak_force / model.stiffness),
                    target.speed);
  const double step = stance_estimate / options.stance_steps;
  const double max_time = 20.0 * stance_estimate;
  const Eigen::Vector2d fd_steps(1e-7 * model.rest_length, 1e-7 * std::max(target.speed, 0.1));

  Trial trial = run_trial(model, target, u, step, max_time);
  // A too deep or too shallow mid-stance gives no flight: move toward the rest length.
  for (int k = 0; k < 40 && !trial.valid; ++k) {
    u[0] = 0.5 * (u[0] + model.rest_length);
    trial = run_trial(model, target, u, step, max_time);
  }
  if (!trial.valid)
    throw ConfigError("no periodic SLIP gait: no mid-stance height gives a flight phase at " +
                      std::to_string(target.speed) + " m/s; check leg_stiffness, leg_length and speed");
  int iteration = 0;
  for (; iteration < options.max_iterations && trial.residual.cwiseAbs().maxCoeff() > options.tolerance; ++iteration) {
    Eigen::Matrix2d jac;
    bool smooth = true;
    for (int k = 0; k < 2 && smooth; ++k) {
      Eigen::Vector2d up = u, um = u;
      up[k] += fd_steps[k];
      um[k] -= fd_steps[k];
      const Trial tp = run_trial(model, target, up, step, max_time);
      const Trial tm = run_trial(model, target, um, step, max_time);
      smooth = tp.valid && tm.valid;
      if (smooth) jac.col(k) = (tp.residual - tm.residual) / (2.0 * fd_steps[k]);
    }
    if (!smooth) break;
    const Eigen::Vector2d delta = jac.colPivHouseholderQr().solve(-trial.residual);
    if (!delta.allFinite()) break;
    bool accepted = false;
    for (double lambda = 1.0; lambda > 1e-6 && !accepted; lambda *= 0.5) {
      const Trial candidate = run_trial(model, target, u + lambda * delta, step, max_time);
      if (candidate.valid && candidate.residual.norm() < trial.residual.norm()) {
        u += lambda * delta;
        trial = candidate;
        accepted = true;
      }
    }
    if (!accepted) break;
  }
  if (trial.residual.cwiseAbs().maxCoeff() > options.tolerance) {
    std::ostringstream os;
    os << "no periodic SLIP gait at speed " << target.speed << " m/s with flight fraction " << target.flight_fraction
       << " (leg stiffness " << model.stiffness << " N/m, length " << model.rest_length
       << " m): Newton stopped with residuals " << trial.residual.transpose()
       << " (speed, flight fraction); try a stiffer or softer leg or another flight fraction";
    throw ConfigError(os.str());
  }

  // The touchdown state is the mirror image of the liftoff state; the stance is integrated once
  // more from there so that the samples run from touchdown to liftoff.
  const SlipSample& lo = trial.liftoff;
  const double touchdown_angle = -lo.leg_angle;
  const Eigen::Vector2d touchdown_velocity(lo.vx, -lo.vz);
  std::vector<SlipSample> stance = simulate_slip_stance(model, touchdown_angle, touchdown_velocity, step, max_time);
  if (stance.empty()) throw ConfigError("no periodic SLIP gait: the mirrored touchdown state gives no stance");

  SlipGait gait;
  gait.model = model;
  gait.target = target;
  gait.touchdown_angle = touchdown_angle;
  gait.touchdown_velocity = touchdown_velocity;
  gait.stance = std::move(stance);
  const SlipSample& end = gait.stance.back();
  gait.liftoff_angle = end.leg_angle;
  gait.liftoff_velocity << end.vx, end.vz;
  gait.stance_time = end.t;
  gait.flight_time = 2.0 * end.vz / model.gravity;
  gait.step_time = gait.stance_time + gait.flight_time;
  gait.step_length = (end.x + model.rest_length * std::sin(touchdown_angle)) + end.vx * gait.flight_time;
  gait.touchdown_height = model.rest_length * std::cos(touchdown_angle);
  gait.apex_height = end.z + end.vz * end.vz / (2.0 * model.gravity);
  gait.min_leg_length = model.rest_length;
  for (const auto& sample : gait.stance) {
    if (sample.leg_length < gait.min_leg_length) {
      gait.min_leg_length = sample.leg_length;
      gait.min_leg_time = sample.t;
    }
    gait.peak_force = std::max(gait.peak_force, sample.force);
  }
  gait.residual_norm = trial.residual.norm();
  gait.newton_iterations = iteration;
  return gait;
}

}  // namespace gait::gaitopt
