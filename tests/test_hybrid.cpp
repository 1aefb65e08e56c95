// The hybrid models of MABEL (running) and RABBIT (walking) against physics: energy in passive
// flows, the constrained dynamics against the unconstrained equation plus constraint forces,
// impacts (zero constraint velocities, no energy gain, impulse balance), the spring hard stop,
// relabelling, and the sign of every guard on both sides of its event.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>

#include "gait/hybrid/hybrid_model.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "paths.hpp"

namespace {

using gait::hybrid::HybridData;
using gait::hybrid::HybridModel;
using Eigen::MatrixXd;
using Eigen::VectorXd;

const HybridModel& mabel() {
  static const HybridModel model = gait::hybrid::load_hybrid_model(gait::test::source_path("data/robots/mabel.toml"));
  return model;
}
const HybridModel& rabbit() {
  static const HybridModel model = gait::hybrid::load_hybrid_model(gait::test::source_path("data/robots/rabbit.toml"));
  return model;
}

int index(const HybridModel& m, const std::string& name) { return m.robot().coordinate_index(name); }

/// MABEL mid-stance: legs near vertical, knees bent, stance spring compressed, swing spring at
/// its stop; toe wherever the configuration puts it (the constraints hold it there).
VectorXd mabel_stance_configuration() {
  VectorXd q(9);
  //   q_LA_st  q_mLS_st  q_Bsp_st  q_LA_sw  q_mLS_sw  q_Bsp_sw  q_Tor  p_h  p_v
  q << std::numbers::pi + 0.08, 6.0, 0.5, std::numbers::pi - 0.25, 9.0, 0.0, 0.04, 0.1, 0.93;
  return q;
}

/// A flight configuration: both springs at their stops.
VectorXd mabel_flight_configuration() {
  VectorXd q = mabel_stance_configuration();
  q[index(mabel(), "q_Bsp_st")] = 0.0;
  return q;
}

VectorXd rabbit_configuration() {
  VectorXd q(7);
  //   hip_st knee_st hip_sw knee_sw  q_Tor  p_h  p_v
  q << -0.25, 0.1, 0.3, 0.35, 0.08, 0.0, 0.76;
  return q;
}

/// The velocity closest to v with J v = 0.
VectorXd project_onto_constraints(const MatrixXd& J, const VectorXd& v) {
  if (J.rows() == 0) return v;
  return v - J.transpose() * (J * J.transpose()).ldlt().solve(J * v);
}

/// A random velocity of the right size satisfying the constraints of `domain` at q.
VectorXd admissible_velocity(const HybridModel& model, int domain, const VectorXd& q, unsigned seed, double scale) {
  std::srand(seed);
  HybridData<double> data(model);
  const VectorXd v = scale * VectorXd::Random(model.num_coordinates());
  gait::hybrid::constraint_kinematics<double>(model, model.domain(domain).constraints, data, q, v);
  return project_onto_constraints(data.constraint_jacobian, v);
}

double total_energy(const HybridModel& model, HybridData<double>& data, const VectorXd& q, const VectorXd& dq) {
  const auto& robot = model.robot();
  return gait::robot::kinetic_energy<double>(robot, data.robot, q, dq) +
         gait::robot::gravitational_energy<double>(robot, data.robot, q) + gait::robot::spring_energy<double>(robot, q);
}

/// Fixed-step RK4 of the passive constrained flow (u = 0) of one domain.
void integrate_passive(const HybridModel& model, int domain, HybridData<double>& data, VectorXd& q, VectorXd& dq,
                       double step, int steps) {
  auto acceleration = [&](const VectorXd& x, const VectorXd& v) {
    gait::hybrid::constrained_dynamics<double>(model, domain, data, x, v);
    return VectorXd(data.ddq_drift);
  };
  for (int i = 0; i < steps; ++i) {
    const VectorXd a1 = acceleration(q, dq);
    const VectorXd q2 = q + 0.5 * step * dq, v2 = dq + 0.5 * step * a1;
    const VectorXd a2 = acceleration(q2, v2);
    const VectorXd q3 = q + 0.5 * step * v2, v3 = dq + 0.5 * step * a2;
    const VectorXd a3 = acceleration(q3, v3);
    const VectorXd q4 = q + step * v3, v4 = dq + step * a3;
    const VectorXd a4 = acceleration(q4, v4);
    q += step / 6.0 * (dq + 2 * v2 + 2 * v3 + v4);
    dq += step / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4);
  }
}

struct FlowCase {
  const HybridModel* model;
  std::string domain;
  VectorXd q;
  double duration = 0.1;  ///< s
};

std::vector<FlowCase> flow_cases() {
  // With u = 0 MABEL's leg-shape motor is free and its rotor light, so the compressed stance
  // spring unloads into it within about 15 ms; past the stop the spring force has a kink that a
  // fixed-step integrator does not resolve. 10 ms keep the spring engaged while it hands most of
  // its energy to the motion.
  return {{&mabel(), "stance", mabel_stance_configuration(), 0.01},
          {&mabel(), "flight", mabel_flight_configuration(), 0.1},
          {&rabbit(), "single_support", rabbit_configuration(), 0.1}};
}

TEST(HybridFlow, PassiveFlowConservesEnergyInEveryDomain) {
  for (const FlowCase& c : flow_cases()) {
    const HybridModel& model = *c.model;
    const int domain = model.domain_index(c.domain);
    ASSERT_GE(domain, 0) << c.domain;
    for (const auto& friction : model.robot().description().friction)
      ASSERT_EQ(friction.viscous + friction.coulomb, 0.0) << "friction must be off for this test";
    HybridData<double> data(model);
    VectorXd q = c.q, dq = admissible_velocity(model, domain, c.q, 11, 0.5);
    const auto& robot = model.robot();
    const double E0 = total_energy(model, data, q, dq);
    // Relative to the largest kinetic or spring energy along the run: the energy that moves, not
    // the gravitational energy, whose zero is arbitrary.
    double scale = std::max(gait::robot::kinetic_energy<double>(robot, data.robot, q, dq),
                            gait::robot::spring_energy<double>(robot, q));
    const double step = 1e-5;
    const int steps_per_chunk = static_cast<int>(std::lround(c.duration / step / 10));
    double worst = 0.0;
    for (int chunk = 0; chunk < 10; ++chunk) {
      integrate_passive(model, domain, data, q, dq, step, steps_per_chunk);
      scale = std::max(scale, gait::robot::kinetic_energy<double>(robot, data.robot, q, dq));
      worst = std::max(worst, std::abs(total_energy(model, data, q, dq) - E0));
      for (const auto& spring : robot.description().springs)
        if (spring.deflection.value(c.q) > 0.0) {
          ASSERT_GT(spring.deflection.value(q), 0.0) << "spring left its engaged range";
        }
    }
    worst /= scale;
    // The flow really moved and exchanged energy between its forms.
    EXPECT_GT((q - c.q).norm(), 1e-3) << c.domain;
    EXPECT_LT(worst, 1e-8) << model.robot().name() << " " << c.domain << ": relative energy drift " << worst;
    std::printf("  %s %s: %.3f s passive flow, RK4 step %.0e s, max |E - E0| / %.3g J = %.2e\n",
                model.robot().name().c_str(), c.domain.c_str(), c.duration, step, scale, worst);
    // The constraints still hold at the velocity level.
    gait::hybrid::constraint_kinematics<double>(model, model.domain(domain).constraints, data, q, dq);
    EXPECT_LT((data.constraint_jacobian * dq).cwiseAbs().maxCoeff(), 1e-9) << c.domain;
  }
}

TEST(HybridFlow, ConstrainedDynamicsIsTheUnconstrainedEquationPlusConstraintForces) {
  for (const FlowCase& c : flow_cases()) {
    const HybridModel& model = *c.model;
    const auto& robot = model.robot();
    const int domain = model.domain_index(c.domain);
    const auto& d = model.domain(domain);
    HybridData<double> data(model);
    const VectorXd q = c.q, dq = admissible_velocity(model, domain, q, 5, 1.0);
    std::srand(17);
    const VectorXd u = 5.0 * VectorXd::Random(d.num_inputs());
    gait::hybrid::constrained_dynamics<double>(model, domain, data, q, dq, u);
    const VectorXd ddq = data.ddq, lambda = data.lambda;
    // Affine split equals the direct solve.
    EXPECT_LT((data.ddq_drift + data.ddq_input * u - ddq).cwiseAbs().maxCoeff(), 1e-9 * (1 + ddq.norm()));
    EXPECT_LT((data.lambda_drift + data.lambda_input * u - lambda).cwiseAbs().maxCoeff(), 1e-9 * (1 + lambda.norm()));
    // D q̈ + H − B u − Jᵀ λ = 0 with D, H, B, J evaluated afresh from the robot.
    HybridData<double> fresh(model);
    gait::robot::compute_dynamics<double>(robot, fresh.robot, q, dq);
    gait::hybrid::constraint_kinematics<double>(model, d.constraints, fresh, q, dq);
    MatrixXd B = MatrixXd::Zero(robot.num_coordinates(), d.num_inputs());
    for (int k = 0; k < d.num_inputs(); ++k) B.col(k) = robot.input_matrix().col(d.inputs[static_cast<size_t>(k)]);
    const VectorXd residual =
        fresh.robot.mass_matrix * ddq + fresh.robot.bias - B * u - fresh.constraint_jacobian.transpose() * lambda;
    EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-9 * (1 + fresh.robot.bias.cwiseAbs().maxCoeff())) << c.domain;
    // J q̈ + J̇ q̇ = 0, with J̇ q̇ by finite differences of J along q̇ (independent of the engine's J̇).
    const double h = 1e-6;
    gait::hybrid::constraint_kinematics<double>(model, d.constraints, fresh, VectorXd(q + h * dq), dq);
    const MatrixXd J_plus = fresh.constraint_jacobian;
    gait::hybrid::constraint_kinematics<double>(model, d.constraints, fresh, VectorXd(q - h * dq), dq);
    const MatrixXd J_minus = fresh.constraint_jacobian;
    gait::hybrid::constraint_kinematics<double>(model, d.constraints, fresh, q, dq);
    const VectorXd jdot_dq = (J_plus - J_minus) * dq / (2 * h);
    EXPECT_LT((fresh.constraint_jacobian * ddq + jdot_dq).cwiseAbs().maxCoeff(), 1e-6 * (1 + ddq.norm())) << c.domain;
  }
}

TEST(HybridFlow, StanceGroundForceObeysNewtonsLawForTheWholeRobot) {
  // Starting from rest in stance, the ground force on the toe is the only external force besides
  // gravity: m_link p̈_com + m_boom p̈_hip = λ_toe + (m_link + m_weight) g, in x and z. The COM
  // acceleration comes from finite differences of the engine's centre of mass along q̈ (at q̇ = 0
  // the velocity product vanishes).
  const HybridModel& model = mabel();
  const auto& robot = model.robot();
  const int stance = model.domain_index("stance");
  ASSERT_EQ(model.domain(stance).constraints[0].name, "toe_st.x");
  ASSERT_EQ(model.domain(stance).constraints[1].name, "toe_st.z");
  HybridData<double> data(model);
  const VectorXd q = mabel_stance_configuration(), dq = VectorXd::Zero(9);
  gait::hybrid::constrained_dynamics<double>(model, stance, data, q, dq);
  const VectorXd ddq = data.ddq_drift;
  gait::robot::RobotData<double> scratch(robot);
  auto com = [&](const VectorXd& x) -> Eigen::Vector3d {
    const VectorXd q_link = robot.transmission() * x + robot.transmission_offset();
    return gait::dynamics::center_of_mass<double>(robot.linkage(), scratch.linkage, q_link);
  };
  const double h = 1e-6;
  const Eigen::Vector3d com_acceleration = (com(q + h * ddq) - com(q - h * ddq)) / (2 * h);
  const auto& boom = *robot.description().boom;
  const Eigen::Vector3d hip_acceleration(ddq[index(model, "p_h")], 0.0, ddq[index(model, "p_v")]);
  const Eigen::Vector3d momentum_rate = robot.linkage_mass() * com_acceleration + boom.translational_mass * hip_acceleration;
  const Eigen::Vector3d gravity(0.0, 0.0, -9.81);
  const Eigen::Vector3d external = Eigen::Vector3d(data.lambda_drift[0], 0.0, data.lambda_drift[1]) +
                                   (robot.linkage_mass() + boom.weight_mass) * gravity;
  const double weight = (robot.linkage_mass() + boom.weight_mass) * 9.81;
  EXPECT_LT((momentum_rate - external).cwiseAbs().maxCoeff(), 1e-6 * weight);
  EXPECT_GT(data.lambda_drift[1], 0.0);  // the ground pushes up
}

TEST(HybridReset, TouchdownImpactIsPlasticAndRelabels) {
  const HybridModel& model = mabel();
  const int flight = model.domain_index("flight"), stance = model.domain_index("stance");
  const int touchdown = model.reset_index("touchdown_impact");
  ASSERT_GE(touchdown, 0);
  HybridData<double> data(model);
  const auto& robot = model.robot();
  // Pre-impact: flight state with the swing toe on the ground, moving down and forward.
  VectorXd q = mabel_flight_configuration();
  const int toe_sw = robot.point_index("toe_sw"), toe_st = robot.point_index("toe_st");
  q[index(model, "p_v")] -= gait::robot::point_position<double>(robot, data.robot, q, toe_sw).z();
  VectorXd dq = admissible_velocity(model, flight, q, 3, 0.3);
  dq[index(model, "p_h")] = 1.3;
  dq[index(model, "p_v")] = -0.6;
  ASSERT_LT(gait::robot::point_velocity<double>(robot, data.robot, q, dq, toe_sw).z(), 0.0);
  const double K_minus = gait::robot::kinetic_energy<double>(robot, data.robot, q, dq);

  VectorXd q_plus, dq_plus;
  gait::hybrid::apply_reset<double>(model, touchdown, data, q, dq, q_plus, dq_plus);
  const double K_plus = gait::robot::kinetic_energy<double>(robot, data.robot, q_plus, dq_plus);
  EXPECT_LE(K_plus, K_minus);
  EXPECT_GT(K_minus - K_plus, 1e-3 * K_minus) << "a plastic impact at 0.6 m/s must dissipate";
  // Positions only renamed: the new stance toe is where the old swing toe was.
  EXPECT_LT((gait::robot::point_position<double>(robot, data.robot, q_plus, toe_st) -
             gait::robot::point_position<double>(robot, data.robot, q, toe_sw)).norm(), 1e-12);
  // After relabelling, the state satisfies the stance constraints: new stance toe still, new
  // swing spring still.
  gait::hybrid::constraint_kinematics<double>(model, model.domain(stance).constraints, data, q_plus, dq_plus);
  EXPECT_LT((data.constraint_jacobian * dq_plus).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(gait::robot::point_velocity<double>(robot, data.robot, q_plus, dq_plus, toe_st).norm(), 1e-12);
  EXPECT_LT(std::abs(dq_plus[index(model, "q_Bsp_sw")]), 1e-12);
  // Impulse balance before relabelling: D (q̇⁺ − q̇⁻) = J_Iᵀ Λ.
  const auto& P = model.relabellings()[static_cast<size_t>(model.reset(touchdown).relabelling)].matrix;
  const VectorXd dq_impact = P.transpose() * dq_plus;  // P is a signed permutation: P⁻¹ = Pᵀ
  gait::hybrid::constraint_kinematics<double>(model, model.reset(touchdown).impact, data, q, dq);
  const MatrixXd D = gait::robot::mass_matrix<double>(robot, data.robot, q);
  gait::hybrid::apply_reset<double>(model, touchdown, data, q, dq, q_plus, dq_plus);
  EXPECT_LT((D * (dq_impact - dq) - data.constraint_jacobian.transpose() * data.impulse).cwiseAbs().maxCoeff(),
            1e-10 * (1 + (D * dq).norm()));
  // The ground pushes the toe up during the impact.
  EXPECT_GT(data.impulse[1], 0.0);
}

TEST(HybridReset, RabbitImpactIsPlasticAndRelabels) {
  const HybridModel& model = rabbit();
  const auto& robot = model.robot();
  const int support = model.domain_index("single_support"), impact = model.reset_index("impact");
  HybridData<double> data(model);
  const VectorXd q = rabbit_configuration();  // the impact map does not need the toe on the ground
  const int toe_sw = robot.point_index("toe_sw"), toe_st = robot.point_index("toe_st");
  VectorXd dq = admissible_velocity(model, support, q, 9, 1.0);
  const double K_minus = gait::robot::kinetic_energy<double>(robot, data.robot, q, dq);
  VectorXd q_plus, dq_plus;
  gait::hybrid::apply_reset<double>(model, impact, data, q, dq, q_plus, dq_plus);
  EXPECT_LE(gait::robot::kinetic_energy<double>(robot, data.robot, q_plus, dq_plus), K_minus * (1 + 1e-14));
  EXPECT_LT(gait::robot::point_velocity<double>(robot, data.robot, q_plus, dq_plus, toe_st).norm(), 1e-12);
  EXPECT_LT((gait::robot::point_position<double>(robot, data.robot, q_plus, toe_st) -
             gait::robot::point_position<double>(robot, data.robot, q, toe_sw)).norm(), 1e-12);
}

TEST(HybridReset, SpringHardStopKeepsTheLinkageAndStopsThePulley) {
  const HybridModel& model = mabel();
  const auto& robot = model.robot();
  const int stance = model.domain_index("stance"), flight = model.domain_index("flight");
  const int stop = model.reset_index("spring_stop");
  HybridData<double> data(model);
  const VectorXd q = mabel_stance_configuration();
  const VectorXd dq = admissible_velocity(model, stance, q, 21, 1.0);
  VectorXd q_plus, dq_plus;
  gait::hybrid::apply_reset<double>(model, stop, data, q, dq, q_plus, dq_plus);
  auto leg_shape = [&](const VectorXd& x, const std::string& leg) {
    return 0.0318 * x[index(model, "q_mLS_" + leg)] + 0.193 * x[index(model, "q_Bsp_" + leg)];  // eq. 1
  };
  for (const std::string leg : {"st", "sw"}) {
    EXPECT_NEAR(q_plus[index(model, "q_LA_" + leg)], q[index(model, "q_LA_" + leg)], 1e-14);
    EXPECT_NEAR(leg_shape(q_plus, leg), leg_shape(q, leg), 1e-14);
  }
  EXPECT_NEAR(q_plus[index(model, "q_Tor")], q[index(model, "q_Tor")], 1e-15);
  EXPECT_EQ(q_plus[index(model, "q_Bsp_st")], 0.0);
  EXPECT_LT(std::abs(dq_plus[index(model, "q_Bsp_st")]), 1e-12);
  EXPECT_LT(std::abs(dq_plus[index(model, "q_Bsp_sw")]), 1e-12);
  // The motor absorbed the spring: q_mLS⁺ = q_mLS + (0.193 / 0.0318) q_Bsp.
  EXPECT_NEAR(q_plus[index(model, "q_mLS_st")], q[index(model, "q_mLS_st")] + 0.193 / 0.0318 * q[index(model, "q_Bsp_st")],
              1e-12);
  // Every point is where it was, and the impact did not add kinetic energy.
  for (int p = 0; p < robot.num_points(); ++p)
    EXPECT_LT((gait::robot::point_position<double>(robot, data.robot, q_plus, p) -
               gait::robot::point_position<double>(robot, data.robot, q, p)).norm(), 1e-12);
  EXPECT_LE(gait::robot::kinetic_energy<double>(robot, data.robot, q_plus, dq_plus),
            gait::robot::kinetic_energy<double>(robot, data.robot, q, dq) * (1 + 1e-14));
  // The post-reset state satisfies the flight constraints.
  gait::hybrid::constraint_kinematics<double>(model, model.domain(flight).constraints, data, q_plus, dq_plus);
  EXPECT_LT((data.constraint_jacobian * dq_plus).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(data.constraint_error.cwiseAbs().maxCoeff(), 1e-15);
}

TEST(HybridReset, RelabellingTwiceIsTheIdentityAndASymmetry) {
  for (const HybridModel* model : {&mabel(), &rabbit()}) {
    ASSERT_FALSE(model->relabellings().empty());
    const auto& robot = model->robot();
    const int n = model->num_coordinates();
    HybridData<double> data(*model);
    for (int r = 0; r < static_cast<int>(model->relabellings().size()); ++r) {
      const VectorXd q = model == &mabel() ? mabel_stance_configuration() : rabbit_configuration();
      std::srand(4);
      const VectorXd dq = VectorXd::Random(n);
      VectorXd q1, dq1, q2, dq2;
      gait::hybrid::relabel<double>(*model, r, q, dq, q1, dq1);
      gait::hybrid::relabel<double>(*model, r, q1, dq1, q2, dq2);
      EXPECT_EQ((q2 - q).cwiseAbs().maxCoeff(), 0.0);
      EXPECT_EQ((dq2 - dq).cwiseAbs().maxCoeff(), 0.0);
      EXPECT_GT((q1 - q).cwiseAbs().maxCoeff(), 0.0);  // it does something
      // The legs are alike: D(P q) = P D(q) Pᵀ, and energy is unchanged.
      const MatrixXd& P = model->relabellings()[static_cast<size_t>(r)].matrix;
      const MatrixXd D = gait::robot::mass_matrix<double>(robot, data.robot, q);
      const MatrixXd D1 = gait::robot::mass_matrix<double>(robot, data.robot, q1);
      EXPECT_LT((D1 - P * D * P.transpose()).cwiseAbs().maxCoeff(), 1e-12 * D.cwiseAbs().maxCoeff());
      EXPECT_NEAR(total_energy(*model, data, q1, dq1), total_energy(*model, data, q, dq), 1e-10);
    }
  }
}

TEST(HybridGuard, TouchdownGuardChangesSignAtGroundContact) {
  for (const HybridModel* model : {&mabel(), &rabbit()}) {
    const auto& robot = model->robot();
    const std::string domain_name = model == &mabel() ? "flight" : "single_support";
    const int domain = model->domain_index(domain_name);
    const auto& guards = model->domain(domain).guards;
    ASSERT_EQ(guards.size(), 1u);
    EXPECT_EQ(guards[0].direction, -1);
    HybridData<double> data(*model);
    VectorXd q = model == &mabel() ? mabel_flight_configuration() : rabbit_configuration();
    const int toe_sw = robot.point_index("toe_sw"), pv = robot.coordinate_index("p_v");
    const double height = gait::robot::point_position<double>(robot, data.robot, q, toe_sw).z();
    const VectorXd dq = VectorXd::Zero(model->num_coordinates());
    for (const double above : {1e-3, 0.0, -1e-3}) {
      VectorXd x = q;
      x[pv] += above - height;  // swing toe at height `above`
      gait::hybrid::guard_values<double>(*model, domain, data, x, dq);
      if (above > 0) {
        EXPECT_GT(data.guard_drift[0], 0.0);
      } else if (above == 0) {
        EXPECT_NEAR(data.guard_drift[0], 0.0, 1e-12);
      } else {
        EXPECT_LT(data.guard_drift[0], 0.0);
      }
      EXPECT_NEAR(data.guard_drift[0], above, 1e-12);
      EXPECT_EQ(data.guard_input.cwiseAbs().sum(), 0.0);  // a position guard does not depend on u
    }
  }
  // MABEL's swing toe height by the closed form: p_v + cos(q_LS) cos(q_Tor + q_LA).
  const HybridModel& model = mabel();
  HybridData<double> data(model);
  const VectorXd q = mabel_flight_configuration();
  gait::hybrid::guard_values<double>(model, model.domain_index("flight"), data, q, VectorXd::Zero(9));
  const double q_LS = 0.0318 * q[index(model, "q_mLS_sw")] + 0.193 * q[index(model, "q_Bsp_sw")];
  EXPECT_NEAR(data.guard_drift[0], q[8] + std::cos(q_LS) * std::cos(q[6] + q[3]), 1e-12);
}

TEST(HybridGuard, LiftoffGuardIsTheNormalForceAndAffineInTheInput) {
  const HybridModel& model = mabel();
  const int stance = model.domain_index("stance");
  const auto& domain = model.domain(stance);
  ASSERT_EQ(domain.guards.size(), 1u);
  ASSERT_EQ(domain.guards[0].kind, gait::hybrid::GuardKind::constraint_force);
  HybridData<double> data(model);
  const VectorXd q = mabel_stance_configuration(), dq = admissible_velocity(model, stance, q, 2, 0.5);
  gait::hybrid::guard_values<double>(model, stance, data, q, dq);
  const double g0 = data.guard_drift[0];
  const Eigen::RowVectorXd slope = data.guard_input.row(0);
  ASSERT_GT(slope.norm(), 0.0) << "the normal force must depend on the motor torques";
  // Along u = t d with d opposing the slope, the force falls through zero at t* = g0 / |slope·d|.
  const VectorXd d = -slope.transpose() / slope.norm();
  const double t_star = g0 / slope.norm();
  for (const double offset : {-1.0, 0.0, 1.0}) {
    const VectorXd u = (t_star + offset) * d;
    const VectorXd g = gait::hybrid::guard_values<double>(model, stance, data, q, dq, u);
    // Independently: λ_z from the direct solve at this u.
    gait::hybrid::constrained_dynamics<double>(model, stance, data, q, dq, u);
    EXPECT_NEAR(g[0], data.lambda[1], 1e-9 * (1 + std::abs(g0)));
    if (offset < 0) {
      EXPECT_GT(g[0], 0.0);  // the ground still pushes
    } else if (offset == 0) {
      EXPECT_NEAR(g[0], 0.0, 1e-9 * std::abs(g0));  // lift-off
    } else {
      EXPECT_LT(g[0], 0.0);  // the ground would have to pull
    }
  }
}

TEST(HybridAutoDiff, ConstrainedDynamicsDerivativesMatchFiniteDifferences) {
  using AD = Eigen::AutoDiffScalar<VectorXd>;
  const HybridModel& model = mabel();
  const int stance = model.domain_index("stance"), n = 9;
  const VectorXd q = mabel_stance_configuration(), dq = admissible_velocity(model, stance, q, 8, 0.5);
  HybridData<AD> ad(model);
  gait::hybrid::VectorX<AD> q_ad(n), dq_ad(n);
  for (int i = 0; i < n; ++i) {
    q_ad[i] = AD(q[i], 2 * n, i);
    dq_ad[i] = AD(dq[i], 2 * n, n + i);
  }
  gait::hybrid::constrained_dynamics<AD>(model, stance, ad, q_ad, dq_ad);
  MatrixXd jacobian(n, 2 * n);
  for (int i = 0; i < n; ++i) jacobian.row(i) = ad.ddq_drift[i].derivatives().transpose();
  HybridData<double> data(model);
  VectorXd x(2 * n);
  x << q, dq;
  const MatrixXd fd = gait::numerics::central_difference_jacobian(
      [&](const VectorXd& state, VectorXd& out) {
        gait::hybrid::constrained_dynamics<double>(model, stance, data, VectorXd(state.head(n)), VectorXd(state.tail(n)));
        out = data.ddq_drift;
      },
      x, n);
  EXPECT_LT((jacobian - fd).cwiseAbs().maxCoeff() / (1 + fd.cwiseAbs().maxCoeff()), 1e-6);
  // Reset maps are templated too: the hard-stop reset through AutoDiff equals the double one.
  gait::hybrid::VectorX<AD> q_plus, dq_plus;
  gait::hybrid::apply_reset<AD>(model, model.reset_index("spring_stop"), ad, q_ad, dq_ad, q_plus, dq_plus);
  VectorXd qd_plus, dqd_plus;
  gait::hybrid::apply_reset<double>(model, model.reset_index("spring_stop"), data, q, dq, qd_plus, dqd_plus);
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(q_plus[i].value(), qd_plus[i], 1e-12);
    EXPECT_NEAR(dq_plus[i].value(), dqd_plus[i], 1e-12);
  }
}

}  // namespace
