// The SLIP running gait used as the cold-start guess of the gait optimiser: checked against
// physics that the solver does not use (energy, an independent polar-coordinate integration of
// one full step, the vertical-hopping closed form) rather than against its own numbers.
#include <gtest/gtest.h>

#include <cmath>

#include "gait/errors.hpp"
#include "gait/gaitopt/slip.hpp"

namespace {

using gait::gaitopt::SlipGait;
using gait::gaitopt::SlipModel;
using gait::gaitopt::SlipTarget;

// A runner of roughly MABEL's size (test-only numbers).
SlipModel runner() {
  SlipModel m;
  m.mass = 58.0;
  m.gravity = 9.81;
  m.rest_length = 0.95;
  m.stiffness = 9000.0;
  return m;
}

double energy(const SlipModel& m, double x, double z, double vx, double vz) {
  const double r = std::hypot(x, z);
  const double compression = std::max(0.0, m.rest_length - r);
  return 0.5 * m.mass * (vx * vx + vz * vz) + m.mass * m.gravity * z + 0.5 * m.stiffness * compression * compression;
}

// Stance in polar coordinates about the toe (r, leg angle φ from the vertical, toe forward > 0,
// so the hip is at (−r sin φ, r cos φ)), RK4 with its own step and a bisection liftoff:
//   r̈ = r φ̇² + (k/m)(r₀ − r) − g cos φ,   φ̈ = (g sin φ − 2 ṙ φ̇)/r.
struct Polar {
  double r, phi, dr, dphi;
};
Polar polar_rate(const SlipModel& m, const Polar& s) {
  return {s.dr, s.dphi,
          s.r * s.dphi * s.dphi + m.stiffness / m.mass * (m.rest_length - s.r) - m.gravity * std::cos(s.phi),
          (m.gravity * std::sin(s.phi) - 2.0 * s.dr * s.dphi) / s.r};
}
Polar axpy(const Polar& a, double h, const Polar& b) {
  return {a.r + h * b.r, a.phi + h * b.phi, a.dr + h * b.dr, a.dphi + h * b.dphi};
}
Polar polar_step(const SlipModel& m, const Polar& s, double h) {
  const Polar k1 = polar_rate(m, s), k2 = polar_rate(m, axpy(s, h / 2, k1)), k3 = polar_rate(m, axpy(s, h / 2, k2)),
              k4 = polar_rate(m, axpy(s, h, k3));
  return {s.r + h / 6 * (k1.r + 2 * k2.r + 2 * k3.r + k4.r), s.phi + h / 6 * (k1.phi + 2 * k2.phi + 2 * k3.phi + k4.phi),
          s.dr + h / 6 * (k1.dr + 2 * k2.dr + 2 * k3.dr + k4.dr),
          s.dphi + h / 6 * (k1.dphi + 2 * k2.dphi + 2 * k3.dphi + k4.dphi)};
}

struct StepResult {
  double stance_time, flight_time, vx, vz, step_length;
};

// One full step from the SLIP's touchdown state, integrated independently.
StepResult independent_step(const SlipModel& m, const SlipGait& g) {
  const double theta = g.touchdown_angle;
  const double vx = g.touchdown_velocity[0], vz = g.touchdown_velocity[1];
  // Hip (x, z) = (−r sin φ, r cos φ): ẋ = −ṙ sin φ − r φ̇ cos φ, ż = ṙ cos φ − r φ̇ sin φ.
  Polar s{m.rest_length, theta, -vx * std::sin(theta) + vz * std::cos(theta), 0.0};
  s.dphi = -(vx * std::cos(theta) + vz * std::sin(theta)) / m.rest_length;
  const double h = 1e-5;
  double t = 0.0;
  for (;;) {
    const Polar next = polar_step(m, s, h);
    if (next.r >= m.rest_length && next.dr > 0.0) {
      double a = 0.0, b = h;
      for (int i = 0; i < 60; ++i) {
        const double c = 0.5 * (a + b);
        (polar_step(m, s, c).r >= m.rest_length ? b : a) = c;
      }
      s = polar_step(m, s, b);
      t += b;
      break;
    }
    s = next;
    t += h;
    if (t > 5.0) ADD_FAILURE() << "no liftoff";
    if (t > 5.0) break;
  }
  const double x_lo = -s.r * std::sin(s.phi), z_lo = s.r * std::cos(s.phi);
  const double vx_lo = -s.dr * std::sin(s.phi) - s.r * s.dphi * std::cos(s.phi);
  const double vz_lo = s.dr * std::cos(s.phi) - s.r * s.dphi * std::sin(s.phi);
  const double z_td = m.rest_length * std::cos(theta);
  const double t_flight = (vz_lo + std::sqrt(vz_lo * vz_lo + 2 * m.gravity * (z_lo - z_td))) / m.gravity;
  return {t, t_flight, vx_lo, vz_lo - m.gravity * t_flight, x_lo + m.rest_length * std::sin(theta) + vx_lo * t_flight};
}

TEST(SlipRunning, ReachesTargetSpeedAndFlightFraction) {
  const SlipModel m = runner();
  const SlipTarget target{1.34, 0.31};
  const SlipGait g = gait::gaitopt::solve_slip_running(m, target);
  EXPECT_NEAR(g.step_length / g.step_time, target.speed, 1e-8);
  EXPECT_NEAR(g.flight_time / g.step_time, target.flight_fraction, 1e-8);
  EXPECT_GT(g.touchdown_angle, 0.0);
  EXPECT_LT(g.touchdown_velocity[1], 0.0);
  EXPECT_LT(g.min_leg_length, m.rest_length);
}

TEST(SlipRunning, StanceConservesEnergy) {
  const SlipModel m = runner();
  const SlipGait g = gait::gaitopt::solve_slip_running(m, {1.34, 0.31});
  const auto& first = g.stance.front();
  const double e0 = energy(m, first.x, first.z, first.vx, first.vz);
  double worst = 0.0;
  for (const auto& s : g.stance) worst = std::max(worst, std::abs(energy(m, s.x, s.z, s.vx, s.vz) - e0));
  EXPECT_LT(worst / (m.mass * m.gravity * m.rest_length), 1e-9);
}

TEST(SlipRunning, IndependentIntegrationReturnsToTouchdownState) {
  const SlipModel m = runner();
  const SlipGait g = gait::gaitopt::solve_slip_running(m, {1.34, 0.31});
  const StepResult r = independent_step(m, g);
  EXPECT_NEAR(r.vx, g.touchdown_velocity[0], 1e-6);
  EXPECT_NEAR(r.vz, g.touchdown_velocity[1], 1e-6);
  EXPECT_NEAR(r.stance_time, g.stance_time, 1e-6);
  EXPECT_NEAR(r.flight_time, g.flight_time, 1e-6);
  EXPECT_NEAR(r.step_length, g.step_length, 1e-6);
}

TEST(SlipRunning, PeriodicGaitIsTimeSymmetric) {
  // A periodic SLIP gait with equal touchdown and liftoff lengths is symmetric about mid-stance.
  const SlipModel m = runner();
  const SlipGait g = gait::gaitopt::solve_slip_running(m, {2.0, 0.25});
  EXPECT_NEAR(g.liftoff_angle, -g.touchdown_angle, 1e-7);
  EXPECT_NEAR(g.liftoff_velocity[1], -g.touchdown_velocity[1], 1e-7);
  EXPECT_NEAR(g.min_leg_time, 0.5 * g.stance_time, 2.0 * g.stance_time / 1000);
}

TEST(SlipRunning, VerticalHoppingLimitMatchesSpringMassClosedForm) {
  // At vanishing speed the hop is vertical: the stance is the part of a spring-mass oscillation
  // about z_eq = r₀ − m g/k spent below r₀: T_s = 2 (π − atan2(v₀/ω, g/ω²))/ω with v₀ = g T_f/2.
  const SlipModel m = runner();
  const SlipGait g = gait::gaitopt::solve_slip_running(m, {1e-3, 0.4});
  const double omega = std::sqrt(m.stiffness / m.mass);
  const double v0 = m.gravity * g.flight_time / 2.0;
  const double stance = 2.0 * (M_PI - std::atan2(v0 / omega, m.gravity / (omega * omega))) / omega;
  EXPECT_NEAR(g.stance_time, stance, 1e-6 * stance);
  EXPECT_LT(std::abs(g.touchdown_angle), 1e-3);
}

TEST(SlipRunning, InterpolationIsContinuousAndLandsOnTheNextToe) {
  const SlipModel m = runner();
  const SlipGait g = gait::gaitopt::solve_slip_running(m, {1.34, 0.31});
  const auto before = g.at(g.stance_time * (1 - 1e-9));
  const auto after = g.at(g.stance_time * (1 + 1e-9));
  EXPECT_NEAR(before.z, after.z, 1e-6);
  EXPECT_NEAR(before.vz, after.vz, 1e-5);
  // Halfway between two samples the Hermite interpolant agrees with the independent integrator.
  const double t_mid = 0.5 * (g.stance[100].t + g.stance[101].t);
  const double theta = g.touchdown_angle, vx = g.touchdown_velocity[0], vz = g.touchdown_velocity[1];
  Polar s{m.rest_length, theta, -vx * std::sin(theta) + vz * std::cos(theta),
          -(vx * std::cos(theta) + vz * std::sin(theta)) / m.rest_length};
  const int steps = 4000;
  for (int i = 0; i < steps; ++i) s = polar_step(m, s, t_mid / steps);
  const auto mid = g.at(t_mid);
  EXPECT_NEAR(mid.x, -s.r * std::sin(s.phi), 1e-9);
  EXPECT_NEAR(mid.z, s.r * std::cos(s.phi), 1e-9);
  EXPECT_NEAR(mid.vz, s.dr * std::cos(s.phi) - s.r * s.dphi * std::sin(s.phi), 1e-7);
  const auto end = g.at(g.step_time);
  EXPECT_NEAR(end.x, g.step_length - m.rest_length * std::sin(g.touchdown_angle), 1e-9);
  EXPECT_NEAR(end.z, g.touchdown_height, 1e-9);
  EXPECT_THROW(g.at(-1.0), std::out_of_range);
}

TEST(SlipRunning, RejectsNonPhysicalInput) {
  SlipModel m = runner();
  m.stiffness = -1.0;
  EXPECT_THROW(gait::gaitopt::solve_slip_running(m, {1.0, 0.3}), gait::DataError);
  EXPECT_THROW(gait::gaitopt::solve_slip_running(runner(), {1.0, 1.2}), gait::DataError);
}

TEST(SlipRunning, ReportsWhenNoGaitExists) {
  // A leg so soft that the mass sinks to the ground before the leg can re-extend.
  SlipModel m = runner();
  m.stiffness = 50.0;
  EXPECT_THROW(gait::gaitopt::solve_slip_running(m, {1.34, 0.3}), gait::ConfigError);
}

}  // namespace
