#pragma once
// Implementation of the templated hybrid-model algorithms (included by hybrid_model.hpp).
#include <cmath>
#include <stdexcept>
#include <string>

namespace gait::hybrid {

namespace detail {

inline void require_domain(const HybridModel& model, const char* function, int domain) {
  if (domain < 0 || domain >= static_cast<int>(model.domains().size()))
    throw std::invalid_argument(std::string(function) + ": domain index " + std::to_string(domain) + " out of range");
}

inline void require_state(const HybridModel& model, const char* function, Eigen::Index q_size, Eigen::Index dq_size) {
  if (q_size != model.num_coordinates() || dq_size != model.num_coordinates())
    throw std::invalid_argument(std::string(function) + ": q and dq must have " + std::to_string(model.num_coordinates()) +
                                " entries, got " + std::to_string(q_size) + " and " + std::to_string(dq_size));
}

/// LU of a KKT matrix; throws when a pivot vanishes (dependent constraint rows).
template <class S>
Eigen::PartialPivLU<MatrixX<S>> factor_kkt(const MatrixX<S>& kkt, const char* function) {
  using std::abs;
  Eigen::PartialPivLU<MatrixX<S>> lu(kkt);
  const MatrixX<S>& factors = lu.matrixLU();
  S largest = S(0), smallest = abs(factors(0, 0));
  for (Eigen::Index i = 0; i < factors.rows(); ++i) {
    const S pivot = abs(factors(i, i));
    if (pivot > largest) largest = pivot;
    if (pivot < smallest) smallest = pivot;
  }
  if (!(smallest > S(1e-13) * largest))
    throw std::runtime_error(std::string(function) +
                             ": the constraint rows are dependent at this state (singular KKT matrix)");
  return lu;
}

/// [D −Jᵀ; J 0] from data.robot.mass_matrix and data.constraint_jacobian.
template <class S>
void assemble_kkt(HybridData<S>& data) {
  const Eigen::Index n = data.robot.mass_matrix.rows(), k = data.constraint_jacobian.rows();
  data.kkt.setZero(n + k, n + k);
  data.kkt.topLeftCorner(n, n) = data.robot.mass_matrix;
  data.kkt.topRightCorner(n, k) = -data.constraint_jacobian.transpose();
  data.kkt.bottomLeftCorner(k, n) = data.constraint_jacobian;
}

}  // namespace detail

template <class S>
HybridData<S>::HybridData(const HybridModel& model) : robot(model.robot()) {}

namespace detail {

// constraint_kinematics; with kinematics_current, from the robot kinematics at (q, q̇) that
// robot::compute_dynamics left in data.robot.
template <class S>
void constraint_rows(const HybridModel& model, const std::vector<Constraint>& rows, HybridData<S>& data,
                     const VectorX<S>& q, const VectorX<S>& dq, bool kinematics_current) {
  const robot::Robot& robot = model.robot();
  const int n = robot.num_coordinates();
  const auto k = static_cast<Eigen::Index>(rows.size());
  data.constraint_jacobian.setZero(k, n);
  data.constraint_bias.setZero(k);
  data.constraint_error.setZero(k);
  robot::Matrix3X<S> J(3, n);
  robot::Vector3<S> jdot_dq, position;
  int cached_point = -1;
  for (Eigen::Index r = 0; r < k; ++r) {
    const Constraint& row = rows[static_cast<size_t>(r)];
    if (row.kind == Constraint::Kind::coordinate) {
      data.constraint_jacobian(r, row.coordinate) = S(1);
      if (row.value) data.constraint_error[r] = q[row.coordinate] - S(*row.value);
      continue;
    }
    if (row.point != cached_point) {
      if (kinematics_current)
        robot::detail::point_kinematics_from_kinematics<S>(robot, data.robot, row.point, position, J, jdot_dq);
      else
        robot::point_kinematics<S>(robot, data.robot, q, dq, row.point, position, J, jdot_dq);
      cached_point = row.point;
    }
    data.constraint_jacobian.row(r) = J.row(row.axis);
    data.constraint_bias[r] = jdot_dq[row.axis];
    if (row.value) data.constraint_error[r] = position[row.axis] - S(*row.value);
  }
}

}  // namespace detail

template <class S>
void constraint_kinematics(const HybridModel& model, const std::vector<Constraint>& rows, HybridData<S>& data,
                           const VectorX<S>& q, const VectorX<S>& dq) {
  detail::constraint_rows<S>(model, rows, data, q, dq, false);
}

namespace detail {

template <class S>
void solve_constrained_dynamics(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                                const VectorX<S>& dq, bool also_at_rest) {
  require_domain(model, "constrained_dynamics", domain);
  require_state(model, "constrained_dynamics", q.size(), dq.size());
  const Domain& d = model.domain(domain);
  const robot::Robot& robot = model.robot();
  const Eigen::Index n = robot.num_coordinates(), k = d.num_constraints(), m = d.num_inputs();
  robot::compute_dynamics<S>(robot, data.robot, q, dq);
  constraint_rows<S>(model, d.constraints, data, q, dq, true);
  assemble_kkt<S>(data);
  const auto lu = factor_kkt<S>(data.kkt, "constrained_dynamics");

  VectorX<S> rhs(n + k);
  rhs.head(n) = -data.robot.bias;
  rhs.tail(k) = -data.constraint_bias;
  if (model.baumgarte_alpha() != 0.0)
    rhs.tail(k).noalias() -= S(2.0 * model.baumgarte_alpha()) * (data.constraint_jacobian * dq);
  if (model.baumgarte_beta() != 0.0)
    rhs.tail(k) -= S(model.baumgarte_beta() * model.baumgarte_beta()) * data.constraint_error;
  const VectorX<S> drift = lu.solve(rhs);
  data.ddq_drift = drift.head(n);
  data.lambda_drift = drift.tail(k);

  MatrixX<S> rhs_input = MatrixX<S>::Zero(n + k, m);
  rhs_input.topRows(n) = d.input_matrix.template cast<S>();
  const MatrixX<S> input = lu.solve(rhs_input);
  data.ddq_input = input.topRows(n);
  data.lambda_input = input.bottomRows(k);

  if (!also_at_rest) return;
  // At q̇ = 0 the velocity products, damping, friction, J̇ q̇ and the Baumgarte velocity term
  // vanish: H is gravity minus the springs' position forces.
  const VectorX<S> at_rest = VectorX<S>::Constant(n, S(0.0));
  rhs.head(n) = robot::spring_forces<S>(robot, q, at_rest) - data.robot.gravity;
  rhs.tail(k).setConstant(S(0.0));
  if (model.baumgarte_beta() != 0.0)
    rhs.tail(k) -= S(model.baumgarte_beta() * model.baumgarte_beta()) * data.constraint_error;
  const VectorX<S> rest_drift = lu.solve(rhs);
  data.ddq_drift_at_rest = rest_drift.head(n);
  data.lambda_drift_at_rest = rest_drift.tail(k);
}

}  // namespace detail

template <class S>
void constrained_dynamics(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                          const VectorX<S>& dq) {
  detail::solve_constrained_dynamics<S>(model, domain, data, q, dq, false);
}

template <class S>
void constrained_dynamics_and_rest(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                                   const VectorX<S>& dq) {
  detail::solve_constrained_dynamics<S>(model, domain, data, q, dq, true);
}

namespace detail {

inline const Domain& residual_domain(const HybridModel& model, int domain, Eigen::Index n, Eigen::Index dq_size,
                                     Eigen::Index ddq_size, Eigen::Index u_size, Eigen::Index lambda_size) {
  require_domain(model, "dynamics_residual", domain);
  require_state(model, "dynamics_residual", n, dq_size);
  const Domain& d = model.domain(domain);
  if (u_size != d.num_inputs() || lambda_size != d.num_constraints() || ddq_size != n)
    throw std::invalid_argument("dynamics_residual: domain '" + d.name + "' needs " + std::to_string(n) +
                                " accelerations, " + std::to_string(d.num_inputs()) + " inputs and " +
                                std::to_string(d.num_constraints()) + " constraint forces");
  return d;
}

// force = τ − B u − Jᵀ λ and constraint = J q̈ (+ J̇ q̇ and the velocity term when moving) + the
// position term, from the constraint rows already in data.
template <class S>
void assemble_residual(const HybridModel& model, const Domain& d, const HybridData<S>& data, const VectorX<S>& dq,
                       const VectorX<S>& ddq, const Eigen::VectorXd& u, const Eigen::VectorXd& lambda, bool moving,
                       VectorX<S>& force, VectorX<S>& constraint) {
  const Eigen::VectorXd input_force = d.input_matrix * u;
  for (Eigen::Index i = 0; i < force.size(); ++i) force[i] -= S(input_force[i]);
  for (Eigen::Index r = 0; r < lambda.size(); ++r)
    for (Eigen::Index i = 0; i < force.size(); ++i) force[i] -= data.constraint_jacobian(r, i) * S(lambda[r]);
  constraint = data.constraint_jacobian * ddq;
  if (moving) {
    constraint += data.constraint_bias;
    if (model.baumgarte_alpha() != 0.0)
      constraint.noalias() += S(2.0 * model.baumgarte_alpha()) * (data.constraint_jacobian * dq);
  }
  if (model.baumgarte_beta() != 0.0)
    constraint += S(model.baumgarte_beta() * model.baumgarte_beta()) * data.constraint_error;
}

}  // namespace detail

template <class S>
void dynamics_residual(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                       const VectorX<S>& dq, const VectorX<S>& ddq, const Eigen::VectorXd& u,
                       const Eigen::VectorXd& lambda, VectorX<S>& force, VectorX<S>& constraint) {
  const Domain& d = detail::residual_domain(model, domain, q.size(), dq.size(), ddq.size(), u.size(), lambda.size());
  force = robot::inverse_dynamics<S>(model.robot(), data.robot, q, dq, ddq);
  // inverse_dynamics left the kinematics at (q, q̇) for the constraint rows.
  detail::constraint_rows<S>(model, d.constraints, data, q, dq, true);
  detail::assemble_residual<S>(model, d, data, dq, ddq, u, lambda, true, force, constraint);
}

template <class S>
void dynamics_residuals_with_rest(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                                  const VectorX<S>& dq, const VectorX<S>& ddq, const Eigen::VectorXd& u,
                                  const Eigen::VectorXd& lambda, const VectorX<S>& ddq_rest,
                                  const Eigen::VectorXd& u_rest, const Eigen::VectorXd& lambda_rest,
                                  VectorX<S>& force, VectorX<S>& constraint, VectorX<S>& force_rest,
                                  VectorX<S>& constraint_rest) {
  const Domain& d = detail::residual_domain(model, domain, q.size(), dq.size(), ddq.size(), u.size(), lambda.size());
  detail::residual_domain(model, domain, q.size(), dq.size(), ddq_rest.size(), u_rest.size(), lambda_rest.size());
  force = robot::inverse_dynamics<S>(model.robot(), data.robot, q, dq, ddq);
  force_rest = robot::detail::inverse_dynamics_from_kinematics<S>(model.robot(), data.robot, q, dq, ddq_rest, false);
  detail::constraint_rows<S>(model, d.constraints, data, q, dq, true);
  detail::assemble_residual<S>(model, d, data, dq, ddq, u, lambda, true, force, constraint);
  detail::assemble_residual<S>(model, d, data, dq, ddq_rest, u_rest, lambda_rest, false, force_rest, constraint_rest);
}

template <class S>
void constrained_dynamics(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                          const VectorX<S>& dq, const VectorX<S>& u) {
  constrained_dynamics<S>(model, domain, data, q, dq);
  const Domain& d = model.domain(domain);
  if (u.size() != d.num_inputs())
    throw std::invalid_argument("constrained_dynamics: domain '" + d.name + "' has " + std::to_string(d.num_inputs()) +
                                " inputs, u has " + std::to_string(u.size()));
  const Eigen::Index n = model.num_coordinates(), k = d.num_constraints();
  // Solved again with B u in the right-hand side, independently of the affine split.
  VectorX<S> rhs(n + k);
  rhs.head(n) = d.input_matrix.template cast<S>() * u - data.robot.bias;
  rhs.tail(k) = -data.constraint_bias;
  if (model.baumgarte_alpha() != 0.0)
    rhs.tail(k).noalias() -= S(2.0 * model.baumgarte_alpha()) * (data.constraint_jacobian * dq);
  if (model.baumgarte_beta() != 0.0)
    rhs.tail(k) -= S(model.baumgarte_beta() * model.baumgarte_beta()) * data.constraint_error;
  const VectorX<S> solution = detail::factor_kkt<S>(data.kkt, "constrained_dynamics").solve(rhs);
  data.ddq = solution.head(n);
  data.lambda = solution.tail(k);
}

template <class S>
void guard_values(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                  const VectorX<S>& dq) {
  detail::require_domain(model, "guard_values", domain);
  detail::require_state(model, "guard_values", q.size(), dq.size());
  const Domain& d = model.domain(domain);
  const auto count = static_cast<Eigen::Index>(d.guards.size());
  bool needs_forces = false;
  for (const Guard& guard : d.guards) needs_forces = needs_forces || guard.kind == GuardKind::constraint_force;
  if (needs_forces) constrained_dynamics<S>(model, domain, data, q, dq);
  data.guard_drift.setZero(count);
  data.guard_input.setZero(count, d.num_inputs());
  for (Eigen::Index g = 0; g < count; ++g) {
    const Guard& guard = d.guards[static_cast<size_t>(g)];
    switch (guard.kind) {
      case GuardKind::point_position:
        data.guard_drift[g] = robot::point_position<S>(model.robot(), data.robot, q, guard.point)[guard.axis] - S(guard.threshold);
        break;
      case GuardKind::coordinate_value:
        data.guard_drift[g] = q[guard.coordinate] - S(guard.threshold);
        break;
      case GuardKind::constraint_force:
        data.guard_drift[g] = data.lambda_drift[guard.constraint] - S(guard.threshold);
        data.guard_input.row(g) = data.lambda_input.row(guard.constraint);
        break;
    }
  }
}

template <class S>
VectorX<S> guard_values(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                        const VectorX<S>& dq, const VectorX<S>& u) {
  guard_values<S>(model, domain, data, q, dq);
  if (u.size() != model.domain(domain).num_inputs())
    throw std::invalid_argument("guard_values: u has " + std::to_string(u.size()) + " entries, domain '" +
                                model.domain(domain).name + "' has " + std::to_string(model.domain(domain).num_inputs()) +
                                " inputs");
  return data.guard_drift + data.guard_input * u;
}

template <class S>
void relabel(const HybridModel& model, int relabelling, const VectorX<S>& q, const VectorX<S>& dq, VectorX<S>& q_out,
             VectorX<S>& dq_out) {
  if (relabelling < 0 || relabelling >= static_cast<int>(model.relabellings().size()))
    throw std::invalid_argument("relabel: relabelling index " + std::to_string(relabelling) + " out of range");
  detail::require_state(model, "relabel", q.size(), dq.size());
  const MatrixX<S> P = model.relabellings()[static_cast<size_t>(relabelling)].matrix.template cast<S>();
  q_out = P * q;
  dq_out = P * dq;
}

template <class S>
void apply_reset(const HybridModel& model, int reset, HybridData<S>& data, const VectorX<S>& q_minus,
                 const VectorX<S>& dq_minus, VectorX<S>& q_plus, VectorX<S>& dq_plus) {
  if (reset < 0 || reset >= static_cast<int>(model.resets().size()))
    throw std::invalid_argument("apply_reset: reset index " + std::to_string(reset) + " out of range");
  detail::require_state(model, "apply_reset", q_minus.size(), dq_minus.size());
  const Reset& r = model.reset(reset);
  const Eigen::Index n = model.num_coordinates();
  VectorX<S> q = q_minus, dq = dq_minus;
  if (r.has_position_map) {
    q = r.position_matrix.template cast<S>() * q_minus;
    q += r.position_offset.template cast<S>();
  }
  data.q_after_map = q;
  data.impulse.resize(static_cast<Eigen::Index>(r.impact.size()));
  if (!r.impact.empty()) {
    const Eigen::Index k = static_cast<Eigen::Index>(r.impact.size());
    robot::mass_matrix<S>(model.robot(), data.robot, q);
    constraint_kinematics<S>(model, r.impact, data, q, dq_minus);
    detail::assemble_kkt<S>(data);
    VectorX<S> rhs = VectorX<S>::Zero(n + k);
    rhs.head(n) = data.robot.mass_matrix * dq_minus;
    const VectorX<S> solution = detail::factor_kkt<S>(data.kkt, "apply_reset").solve(rhs);
    dq = solution.head(n);
    data.impulse = solution.tail(k);
  }
  if (r.relabelling >= 0) {
    relabel<S>(model, r.relabelling, q, dq, q_plus, dq_plus);
  } else {
    q_plus = q;
    dq_plus = dq;
  }
}

extern template struct HybridData<double>;
extern template void constraint_kinematics<double>(const HybridModel&, const std::vector<Constraint>&,
                                                   HybridData<double>&, const VectorX<double>&, const VectorX<double>&);
extern template void constrained_dynamics<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                                  const VectorX<double>&);
extern template void constrained_dynamics<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                                  const VectorX<double>&, const VectorX<double>&);
extern template void constrained_dynamics_and_rest<double>(const HybridModel&, int, HybridData<double>&,
                                                          const VectorX<double>&, const VectorX<double>&);
extern template void dynamics_residuals_with_rest<double>(
    const HybridModel&, int, HybridData<double>&, const VectorX<double>&, const VectorX<double>&, const VectorX<double>&,
    const Eigen::VectorXd&, const Eigen::VectorXd&, const VectorX<double>&, const Eigen::VectorXd&, const Eigen::VectorXd&,
    VectorX<double>&, VectorX<double>&, VectorX<double>&, VectorX<double>&);
extern template void dynamics_residual<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                               const VectorX<double>&, const VectorX<double>&, const Eigen::VectorXd&,
                                               const Eigen::VectorXd&, VectorX<double>&, VectorX<double>&);
extern template void guard_values<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                          const VectorX<double>&);
extern template VectorX<double> guard_values<double>(const HybridModel&, int, HybridData<double>&,
                                                     const VectorX<double>&, const VectorX<double>&,
                                                     const VectorX<double>&);
extern template void apply_reset<double>(const HybridModel&, int, HybridData<double>&, const VectorX<double>&,
                                         const VectorX<double>&, VectorX<double>&, VectorX<double>&);
extern template void relabel<double>(const HybridModel&, int, const VectorX<double>&, const VectorX<double>&,
                                     VectorX<double>&, VectorX<double>&);

}  // namespace gait::hybrid
