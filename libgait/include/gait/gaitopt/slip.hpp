#pragma once
/// The spring-loaded inverted pendulum (SLIP) as a reduced model of running, used to seed the
/// gait optimisation from a cold start (SPEC §4, "a physically sensible initial guess").
///
/// Model: a point mass m on a massless leg of rest length r₀ and stiffness k. In stance the toe
/// is pinned at the origin and, with the hip at (x, z) (r = √(x² + z²)),
///     m ẍ = F x / r,   m z̈ = F z / r − m g,   F = k (r₀ − r);
/// liftoff when r returns to r₀; in flight the hip is ballistic; touchdown when the hip height
/// is r₀ cos θ_td with the toe a distance r₀ sin θ_td ahead of the hip (θ_td > 0: toe forward).
///
/// A periodic gait with equal touchdown and liftoff leg lengths is symmetric about mid-stance,
/// where the leg is vertical and ż = 0. So the gait at average speed v with flight fraction φ is
/// found by Newton's method on the mid-stance state (z_mid, ẋ_mid): integrate to liftoff, mirror
/// for the first half of the stance, fly ballistically back to the liftoff height; periodicity
/// then holds by construction and the residuals are
///     step length / step time − v = 0,     T_flight / (T_stance + T_flight) − φ = 0.
/// Stance is integrated with classical RK4 and the liftoff located to integration accuracy.
#include <Eigen/Dense>

#include <string>
#include <vector>

namespace gait::gaitopt {

/// Physical parameters of the SLIP. All must be finite and > 0.
struct SlipModel {
  double mass = 0.0;         ///< m (kg): the inertia that moves with the hip
  double gravity = 0.0;      ///< g (m/s²): weight / m, so a boom's extra weight can be folded in
  double rest_length = 0.0;  ///< r₀ (m): leg length at touchdown and liftoff
  double stiffness = 0.0;    ///< k (N/m)
};

/// What the gait must achieve.
struct SlipTarget {
  double speed = 0.0;            ///< v (m/s) > 0: step length / step time
  double flight_fraction = 0.3;  ///< φ in (0, 1): flight time / step time
};

/// Hip state relative to the stance toe (stance) or to the toe of the last stance (flight).
struct SlipSample {
  double t = 0.0;   ///< time since touchdown (s)
  double x = 0.0, z = 0.0;    ///< hip position (m)
  double vx = 0.0, vz = 0.0;  ///< hip velocity (m/s)
  double leg_length = 0.0;    ///< r (m); r₀ in flight
  double leg_angle = 0.0;     ///< angle of the toe from the downward vertical, toe forward > 0 (rad)
  double force = 0.0;         ///< leg force F ≥ 0 (N); 0 in flight
};

struct SlipGait {
  SlipModel model;
  SlipTarget target;
  double touchdown_angle = 0.0;  ///< θ_td (rad), toe ahead of the hip
  double liftoff_angle = 0.0;    ///< leg angle at liftoff (rad), toe behind: ≈ −θ_td
  double stance_time = 0.0, flight_time = 0.0, step_time = 0.0;  ///< s
  double step_length = 0.0;      ///< m, hip travel per step
  Eigen::Vector2d touchdown_velocity = Eigen::Vector2d::Zero();  ///< hip (ẋ, ż) at touchdown
  Eigen::Vector2d liftoff_velocity = Eigen::Vector2d::Zero();    ///< hip (ẋ, ż) at liftoff
  double touchdown_height = 0.0;  ///< hip height at touchdown, r₀ cos θ_td (m)
  double apex_height = 0.0;       ///< highest hip height in flight (m)
  double min_leg_length = 0.0;    ///< smallest r in stance (m)
  double min_leg_time = 0.0;      ///< when it occurs (s after touchdown)
  double peak_force = 0.0;        ///< largest F (N)
  double residual_norm = 0.0;     ///< ‖residuals‖ at the solution (scaled as in the Newton solve)
  int newton_iterations = 0;
  std::vector<SlipSample> stance;  ///< dense stance samples, touchdown to liftoff

  /// Hip state at time t ∈ [0, step_time] after touchdown, relative to the stance toe: cubic
  /// Hermite interpolation of the stance samples, then the exact ballistic arc (the next toe
  /// lands at x = step_length). Throws std::out_of_range outside [0, step_time].
  SlipSample at(double t) const;
};

struct SlipSolveOptions {
  int stance_steps = 2000;      ///< RK4 steps per (estimated) stance time
  int max_iterations = 50;      ///< Newton iterations
  double tolerance = 1e-10;     ///< on the max-norm of the (dimensionless) residuals
};

/// Finds the periodic SLIP running gait (see the file comment). Throws gait::DataError naming the
/// bad field for non-positive or non-finite inputs, and gait::ConfigError ("no periodic SLIP gait
/// ...", with the last residuals) if Newton's method fails: e.g. a leg too stiff or too soft for
/// the requested speed and flight fraction.
SlipGait solve_slip_running(const SlipModel& model, const SlipTarget& target, const SlipSolveOptions& options = {});

/// One stance phase from a touchdown at angle θ_td with hip velocity (ẋ, ż), integrated with RK4
/// steps of `step` seconds until liftoff (r = r₀ while extending). Returns the samples (the last
/// one is the liftoff state); empty if the hip reaches the ground, the leg never extends back to
/// r₀ within `max_time`, or the touchdown velocity does not compress the leg.
std::vector<SlipSample> simulate_slip_stance(const SlipModel& model, double touchdown_angle,
                                             const Eigen::Vector2d& touchdown_velocity, double step,
                                             double max_time);

}  // namespace gait::gaitopt
