#pragma once
// Implementation of the templated robot algorithms (included by gait/robot/robot.hpp).
#include <cmath>
#include <stdexcept>
#include <string>

#include "gait/numerics/constant_product.hpp"

namespace gait::robot {

namespace detail {

template <class S>
void require_size(const char* function, const char* what, Eigen::Index actual, Eigen::Index expected) {
  if (actual != expected)
    throw std::invalid_argument(std::string(function) + ": " + what + " has size " + std::to_string(actual) +
                                ", expected " + std::to_string(expected));
}

template <class S>
void require_point(const Robot& robot, const char* function, int point) {
  if (point < 0 || point >= robot.num_points())
    throw std::invalid_argument(std::string(function) + ": point index " + std::to_string(point) + " out of range [0, " +
                                std::to_string(robot.num_points()) + ")");
}

template <class S>
void set_linkage_configuration(const Robot& robot, RobotData<S>& data, const VectorX<S>& q) {
  require_size<S>("robot", "q", q.size(), robot.num_coordinates());
  numerics::constant_times(robot.transmission(), q, data.q_link);
  data.q_link += data.transmission_offset;
}

template <class S>
void set_linkage_state(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq) {
  set_linkage_configuration<S>(robot, data, q);
  require_size<S>("robot", "dq", dq.size(), robot.num_coordinates());
  numerics::constant_times(robot.transmission(), dq, data.dq_link);
}

/// Is the spring engaged at deflection s? Bilateral springs always are.
template <class S>
bool engaged(const SpringDescription& spring, const S& s) {
  if (!spring.unilateral) return true;
  return S(static_cast<double>(spring.compression_sign)) * (s - S(spring.rest)) > S(0);
}

}  // namespace detail

template <class S>
RobotData<S>::RobotData(const Robot& robot)
    : linkage(robot.linkage()),
      transmission_offset(robot.transmission_offset().template cast<S>()),
      q_link(VectorX<S>::Zero(robot.num_linkage_coordinates())),
      dq_link(VectorX<S>::Zero(robot.num_linkage_coordinates())),
      link_jacobian(Matrix3X<S>::Zero(3, robot.num_linkage_coordinates())),
      mass_matrix(MatrixX<S>::Zero(robot.num_coordinates(), robot.num_coordinates())),
      bias(VectorX<S>::Zero(robot.num_coordinates())),
      coriolis(VectorX<S>::Zero(robot.num_coordinates())),
      gravity(VectorX<S>::Zero(robot.num_coordinates())),
      spring(VectorX<S>::Zero(robot.num_coordinates())),
      friction(VectorX<S>::Zero(robot.num_coordinates())) {}

template <class S>
void point_jacobian(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, int point, Matrix3X<S>& J) {
  detail::require_point<S>(robot, "point_jacobian", point);
  detail::set_linkage_configuration<S>(robot, data, q);
  dynamics::point_jacobian<S>(robot.linkage(), data.linkage, data.q_link, point, data.link_jacobian);
  numerics::times_constant(data.link_jacobian, robot.transmission(), J);
}

template <class S>
void planar_point_jacobian(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, int point, Matrix2X<S>& J) {
  detail::require_point<S>(robot, "planar_point_jacobian", point);
  detail::set_linkage_configuration<S>(robot, data, q);
  dynamics::point_jacobian<S>(robot.linkage(), data.linkage, data.q_link, point, data.link_jacobian);
  Matrix3X<S> full;
  numerics::times_constant(data.link_jacobian, robot.transmission(), full);
  J.resize(2, robot.num_coordinates());
  J.row(0) = full.row(0);
  J.row(1) = full.row(2);
}

template <class S>
Vector3<S> point_position(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, int point) {
  detail::require_point<S>(robot, "point_position", point);
  detail::set_linkage_configuration<S>(robot, data, q);
  dynamics::forward_kinematics<S>(robot.linkage(), data.linkage, data.q_link);
  return dynamics::point_position<S>(robot.linkage(), data.linkage, point);
}

template <class S>
Vector3<S> point_velocity(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq,
                          int point) {
  detail::require_point<S>(robot, "point_velocity", point);
  detail::set_linkage_state<S>(robot, data, q, dq);
  dynamics::forward_kinematics<S>(robot.linkage(), data.linkage, data.q_link, data.dq_link);
  return dynamics::point_velocity<S>(robot.linkage(), data.linkage, point);
}

template <class S>
Vector3<S> point_jdot_dq(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq,
                         int point) {
  detail::require_point<S>(robot, "point_jdot_dq", point);
  detail::set_linkage_state<S>(robot, data, q, dq);
  // T is constant, so d/dt (J_link T) q̇ = J̇_link v with v = T q̇.
  return dynamics::point_jdot_v<S>(robot.linkage(), data.linkage, data.q_link, data.dq_link, point);
}

namespace detail {

// A point's Jacobian in the generalised coordinates (J_link T) from the linkage placements
// already in data.linkage.
template <class S>
void point_jacobian_from_placements(const Robot& robot, RobotData<S>& data, int point, Matrix3X<S>& J) {
  dynamics::detail::point_jacobian_from_placements<S>(robot.linkage(), data.linkage, point, data.link_jacobian);
  numerics::times_constant(data.link_jacobian, robot.transmission(), J);
}

// point_kinematics from the linkage kinematics at (q, q̇) already in data.linkage.
template <class S>
void point_kinematics_from_kinematics(const Robot& robot, RobotData<S>& data, int point, Vector3<S>& position,
                                      Matrix3X<S>& J, Vector3<S>& jdot_dq) {
  require_point<S>(robot, "point_kinematics", point);
  const dynamics::Model& model = robot.linkage();
  position = dynamics::point_position<S>(model, data.linkage, point);
  point_jacobian_from_placements<S>(robot, data, point, J);
  jdot_dq = dynamics::detail::point_jdot_v_from_velocities<S>(model, data.linkage, point);  // T is constant
}

}  // namespace detail

template <class S>
void point_kinematics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq, int point,
                      Vector3<S>& position, Matrix3X<S>& J, Vector3<S>& jdot_dq) {
  detail::require_point<S>(robot, "point_kinematics", point);
  detail::set_linkage_state<S>(robot, data, q, dq);
  dynamics::forward_kinematics<S>(robot.linkage(), data.linkage, data.q_link, data.dq_link);
  detail::point_kinematics_from_kinematics<S>(robot, data, point, position, J, jdot_dq);
}

namespace detail {

// D from the linkage placements already in data.linkage (a kinematics pass at q done).
template <class S>
void mass_matrix_from_placements(const Robot& robot, RobotData<S>& data) {
  const MatrixX<S>& M = dynamics::detail::crba_from_placements<S>(robot.linkage(), data.linkage);
  MatrixX<S> MT;
  numerics::times_constant(M, robot.transmission(), MT);
  numerics::constant_transpose_times(robot.transmission(), MT, data.mass_matrix);
  numerics::add_constant(data.mass_matrix, robot.rotor_inertia());
  if (robot.description().boom && robot.description().boom->translational_mass > 0.0) {
    const BoomDescription& boom = *robot.description().boom;
    Matrix3X<S> J;
    point_jacobian_from_placements<S>(robot, data, boom.point_index, J);
    data.mass_matrix.noalias() += S(boom.translational_mass) * J.transpose() * J;
  }
}

}  // namespace detail

template <class S>
const MatrixX<S>& mass_matrix(const Robot& robot, RobotData<S>& data, const VectorX<S>& q) {
  detail::set_linkage_configuration<S>(robot, data, q);
  dynamics::detail::kinematics_pass<S>(robot.linkage(), data.linkage, data.q_link, nullptr, true);
  detail::mass_matrix_from_placements<S>(robot, data);
  return data.mass_matrix;
}

template <class S>
VectorX<S> spring_forces(const Robot& robot, const VectorX<S>& q, const VectorX<S>& dq) {
  detail::require_size<S>("spring_forces", "q", q.size(), robot.num_coordinates());
  detail::require_size<S>("spring_forces", "dq", dq.size(), robot.num_coordinates());
  VectorX<S> tau = VectorX<S>::Zero(robot.num_coordinates());
  for (const SpringDescription& spring : robot.description().springs) {
    const VectorX<S> c = spring.deflection.coefficients.template cast<S>();
    const S s = c.dot(q) + S(spring.deflection.offset);
    if (!detail::engaged<S>(spring, s)) continue;
    const S rate = c.dot(dq);
    const S force = -(S(spring.stiffness) * (s - S(spring.rest)) + S(spring.damping) * rate);
    tau += c * force;
  }
  return tau;
}

template <class S>
VectorX<S> friction_forces(const Robot& robot, const VectorX<S>& dq) {
  detail::require_size<S>("friction_forces", "dq", dq.size(), robot.num_coordinates());
  using std::tanh;
  VectorX<S> tau = VectorX<S>::Zero(robot.num_coordinates());
  for (const FrictionDescription& friction : robot.description().friction) {
    if (friction.viscous == 0.0 && friction.coulomb == 0.0) continue;
    const VectorX<S> c = friction.coordinate.coefficients.template cast<S>();
    const S rate = c.dot(dq);
    const S force = -(S(friction.viscous) * rate + S(friction.coulomb) * tanh(rate / S(friction.smoothing_velocity)));
    tau += c * force;
  }
  return tau;
}

namespace detail {

// H and its parts from the linkage kinematics at (q, q̇) already in data.linkage (placements and
// velocities): the gravity and the velocity products from the same pass.
template <class S>
void bias_forces_from_kinematics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq) {
  const dynamics::Model& model = robot.linkage();
  VectorX<S>& link_forces = data.linkage.nle;  // G, then C v + G, as nonlinear_effects writes them
  dynamics::detail::rnea_sweeps<S>(model, data.linkage, nullptr, false, link_forces);
  numerics::constant_transpose_times(robot.transmission(), link_forces, data.gravity);
  dynamics::detail::rnea_sweeps<S>(model, data.linkage, nullptr, true, link_forces);
  numerics::constant_transpose_times(robot.transmission(), link_forces, data.coriolis);
  data.coriolis -= data.gravity;
  if (robot.description().boom) {
    // The boom point's Jacobian and J̇ v from the same placements and velocities.
    const BoomDescription& boom = *robot.description().boom;
    Matrix3X<S> J;
    point_jacobian_from_placements<S>(robot, data, boom.point_index, J);
    const Eigen::Vector3d weight = boom.weight_mass * model.gravity();
    Eigen::Matrix<S, 1, Eigen::Dynamic> weight_torque;  // (Jᵀ m g)ᵀ
    numerics::constant_transpose_times(weight, J, weight_torque);
    data.gravity -= weight_torque.transpose();
    if (boom.translational_mass > 0.0) {
      const Vector3<S> jdot_v = dynamics::detail::point_jdot_v_from_velocities<S>(model, data.linkage, boom.point_index);
      data.coriolis.noalias() += S(boom.translational_mass) * (J.transpose() * jdot_v);
    }
  }
  data.spring = spring_forces<S>(robot, q, dq);
  data.friction = friction_forces<S>(robot, dq);
  data.bias = data.coriolis + data.gravity - data.spring - data.friction;
}

}  // namespace detail

template <class S>
const VectorX<S>& bias_forces(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq) {
  detail::set_linkage_state<S>(robot, data, q, dq);
  dynamics::detail::kinematics_pass<S>(robot.linkage(), data.linkage, data.q_link, &data.dq_link, true);
  detail::bias_forces_from_kinematics<S>(robot, data, q, dq);
  return data.bias;
}

namespace detail {

// D q̈ + H from the linkage kinematics at (q, q̇) already in data.linkage; with moving false, at
// q̇ = 0 instead, from the same placements (velocity products, dampers, friction and the boom's
// J̇ q̇ dropped), so that one kinematics pass serves both.
template <class S>
VectorX<S> inverse_dynamics_from_kinematics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q,
                                            const VectorX<S>& dq, const VectorX<S>& ddq, bool moving) {
  const dynamics::Model& model = robot.linkage();
  VectorX<S> ddq_link;
  numerics::constant_times(robot.transmission(), ddq, ddq_link);
  dynamics::detail::rnea_sweeps<S>(model, data.linkage, &ddq_link, moving, data.linkage.tau);
  VectorX<S> tau;
  numerics::constant_transpose_times(robot.transmission(), data.linkage.tau, tau);
  VectorX<S> rotor;
  numerics::constant_times(robot.rotor_inertia(), ddq, rotor);
  tau += rotor;
  if (robot.description().boom) {
    // Jᵀ (m_t p̈ − m_w g): the boom's translational inertia at its point and its weight.
    const BoomDescription& boom = *robot.description().boom;
    Matrix3X<S> J;
    point_jacobian_from_placements<S>(robot, data, boom.point_index, J);
    Vector3<S> force = -(boom.weight_mass * model.gravity()).template cast<S>();
    if (boom.translational_mass > 0.0) {
      Vector3<S> acceleration = J * ddq;
      if (moving) acceleration += dynamics::detail::point_jdot_v_from_velocities<S>(model, data.linkage, boom.point_index);
      force += S(boom.translational_mass) * acceleration;
    }
    tau.noalias() += J.transpose() * force;
  }
  if (moving)
    tau -= spring_forces<S>(robot, q, dq) + friction_forces<S>(robot, dq);
  else
    tau -= spring_forces<S>(robot, q, VectorX<S>::Constant(q.size(), S(0.0)));
  return tau;
}

}  // namespace detail

template <class S>
VectorX<S> inverse_dynamics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq,
                            const VectorX<S>& ddq) {
  detail::require_size<S>("inverse_dynamics", "ddq", ddq.size(), robot.num_coordinates());
  detail::set_linkage_state<S>(robot, data, q, dq);
  dynamics::detail::kinematics_pass<S>(robot.linkage(), data.linkage, data.q_link, &data.dq_link, true);
  return detail::inverse_dynamics_from_kinematics<S>(robot, data, q, dq, ddq, true);
}

template <class S>
void compute_dynamics(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq) {
  // One kinematics pass for D and H: the placements are CRBA's, the velocities the RNEA's.
  detail::set_linkage_state<S>(robot, data, q, dq);
  dynamics::detail::kinematics_pass<S>(robot.linkage(), data.linkage, data.q_link, &data.dq_link, true);
  detail::bias_forces_from_kinematics<S>(robot, data, q, dq);
  detail::mass_matrix_from_placements<S>(robot, data);
}

template <class S>
S kinetic_energy(const Robot& robot, RobotData<S>& data, const VectorX<S>& q, const VectorX<S>& dq) {
  detail::set_linkage_state<S>(robot, data, q, dq);
  S energy = dynamics::kinetic_energy<S>(robot.linkage(), data.linkage, data.q_link, data.dq_link);
  for (const RotorDescription& rotor : robot.description().rotors) {
    const S rate = rotor.angle.coefficients.template cast<S>().dot(dq);
    energy += S(0.5 * rotor.inertia) * rate * rate;
  }
  if (robot.description().boom && robot.description().boom->translational_mass > 0.0) {
    const BoomDescription& boom = *robot.description().boom;
    // kinetic_energy ran forward_kinematics(q, v): the point velocity is available.
    const Vector3<S> velocity = dynamics::point_velocity<S>(robot.linkage(), data.linkage, boom.point_index);
    energy += S(0.5 * boom.translational_mass) * velocity.squaredNorm();
  }
  return energy;
}

template <class S>
S gravitational_energy(const Robot& robot, RobotData<S>& data, const VectorX<S>& q) {
  detail::set_linkage_configuration<S>(robot, data, q);
  S energy = dynamics::potential_energy<S>(robot.linkage(), data.linkage, data.q_link);
  if (robot.description().boom) {
    const BoomDescription& boom = *robot.description().boom;
    const Vector3<S> p = dynamics::point_position<S>(robot.linkage(), data.linkage, boom.point_index);
    energy -= S(boom.weight_mass) * robot.linkage().gravity().template cast<S>().dot(p);
  }
  return energy;
}

template <class S>
S spring_energy(const Robot& robot, const VectorX<S>& q) {
  detail::require_size<S>("spring_energy", "q", q.size(), robot.num_coordinates());
  S energy = S(0);
  for (const SpringDescription& spring : robot.description().springs) {
    const S s = spring.deflection.coefficients.template cast<S>().dot(q) + S(spring.deflection.offset);
    if (!detail::engaged<S>(spring, s)) continue;
    const S stretch = s - S(spring.rest);
    energy += S(0.5 * spring.stiffness) * stretch * stretch;
  }
  return energy;
}

extern template struct RobotData<double>;
extern template const MatrixX<double>& mass_matrix<double>(const Robot&, RobotData<double>&, const VectorX<double>&);
extern template const VectorX<double>& bias_forces<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                           const VectorX<double>&);
extern template VectorX<double> inverse_dynamics<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                         const VectorX<double>&, const VectorX<double>&);
extern template void compute_dynamics<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                              const VectorX<double>&);
extern template VectorX<double> spring_forces<double>(const Robot&, const VectorX<double>&, const VectorX<double>&);
extern template VectorX<double> friction_forces<double>(const Robot&, const VectorX<double>&);
extern template double kinetic_energy<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                              const VectorX<double>&);
extern template double gravitational_energy<double>(const Robot&, RobotData<double>&, const VectorX<double>&);
extern template double spring_energy<double>(const Robot&, const VectorX<double>&);
extern template Vector3<double> point_position<double>(const Robot&, RobotData<double>&, const VectorX<double>&, int);
extern template Vector3<double> point_velocity<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                       const VectorX<double>&, int);
extern template void point_jacobian<double>(const Robot&, RobotData<double>&, const VectorX<double>&, int,
                                            Matrix3X<double>&);
extern template void planar_point_jacobian<double>(const Robot&, RobotData<double>&, const VectorX<double>&, int,
                                                   Matrix2X<double>&);
extern template Vector3<double> point_jdot_dq<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                                      const VectorX<double>&, int);
extern template void point_kinematics<double>(const Robot&, RobotData<double>&, const VectorX<double>&,
                                              const VectorX<double>&, int, Vector3<double>&, Matrix3X<double>&,
                                              Vector3<double>&);

}  // namespace gait::robot
