#pragma once
/// The forward-mode automatic-differentiation scalar of the closed loop and small helpers.
/// Derivative vectors are dynamic: the closed loop seeds only the directions a quantity can depend
/// on (the physical state for the robot dynamics, then the physical state, the correction memory
/// and the active parameter blocks of a domain), so sizes stay small, and the flow Jacobians keep
/// them on the stack (ADPlantScalar, ADLoopScalar) when they fit.
#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include "gait/numerics/dual.hpp"

namespace gait::hzd {

using ADScalar = Eigen::AutoDiffScalar<Eigen::VectorXd>;
using ADVector = Eigen::Matrix<ADScalar, Eigen::Dynamic, 1>;
using ADMatrix = Eigen::Matrix<ADScalar, Eigen::Dynamic, Eigen::Dynamic>;

/// Directions of the robot-dynamics layer (the physical state, 2n) up to which the closed loop
/// uses ADPlantScalar: its derivative vector lives on the stack, which makes the robot's
/// constrained dynamics about three times cheaper to differentiate than with heap vectors.
inline constexpr int kMaxPlantDirections = 32;
using ADPlantScalar =
    Eigen::AutoDiffScalar<Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxPlantDirections, 1>>;

/// Directions of the controller layer of the flow Jacobians (the physical state, the correction
/// memory and a domain's active parameters: 51–59 for RABBIT and MABEL) up to which it uses
/// ADLoopScalar: a heap derivative vector per scalar made malloc and free ~17 % of the flow
/// Jacobians. Larger problems fall back to ADScalar.
inline constexpr int kMaxLoopDirections = 64;
using ADLoopScalar =
    Eigen::AutoDiffScalar<Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxLoopDirections, 1>>;

/// Two derivative directions in registers: the robot dynamics in D directions cost least as
/// ⌈D/2⌉ passes of this scalar (hzd::differentiated_dynamics; numerics/dual.hpp has the figures).
using ADPairScalar = numerics::Dual<2>;

/// A variable: value v with derivative e_index among num_directions directions.
inline ADScalar ad_variable(double value, int num_directions, int index) {
  return ADScalar(value, num_directions, index);
}
/// A constant with an explicit all-zero derivative vector of num_directions entries.
inline ADScalar ad_constant(double value, int num_directions) {
  return ADScalar(value, Eigen::VectorXd::Zero(num_directions));
}
/// Derivative vector of x (any of the AD scalars above) with num_directions entries (an empty
/// derivative is zero).
template <class S>
Eigen::VectorXd ad_gradient(const S& x, Eigen::Index num_directions) {
  if (x.derivatives().size() == 0) return Eigen::VectorXd::Zero(num_directions);
  return x.derivatives();
}

}  // namespace gait::hzd
