#pragma once
/// The open-loop hybrid model as the HZD closed loop sees it: the robot in generalised
/// coordinates q (n), domains with holonomic constraints, inputs and guards, resets, and the
/// constrained dynamics affine in the domain's inputs u (m):
///   q̈ = a(q, q̇) + A(q, q̇) u,   λ = l(q, q̇) + L(q, q̇) u        (λ: one entry per constraint)
/// Every evaluation exists for double and for ADScalar so that the closed loop's Jacobians are
/// exact. make_plant() (gait/hzd/problem.hpp) adapts gait::hybrid::HybridModel to it; tests may
/// implement it directly.
#include <Eigen/Dense>

#include <string>
#include <vector>

#include "gait/hzd/autodiff.hpp"
#include "gait/hzd/virtual_constraints.hpp"
#include "gait/robot/description.hpp"

namespace gait::hzd {

/// Constrained dynamics of one domain at (q, q̇), affine in its inputs.
template <class S>
struct AffineDynamics {
  Vector<S> ddq_drift;     ///< a, n
  Matrix<S> ddq_input;     ///< A, n × m
  Vector<S> lambda_drift;  ///< l, c
  Matrix<S> lambda_input;  ///< L, c × m
};

/// One holonomic constraint of a domain, in the order of λ: a point held in x or z, or a
/// generalised coordinate held at a value.
struct PlantConstraint {
  enum class Kind { point, coordinate };
  Kind kind = Kind::point;
  std::string point;   ///< Kind::point
  int axis = 1;        ///< 0 = x, 1 = z (Kind::point)
  int coordinate = -1; ///< Kind::coordinate
  double value = 0.0;  ///< Kind::coordinate
};

/// A guard of the open-loop model: fires when its value crosses zero in `direction`
/// (gait::sim::GuardDirection), leading to `next_domain` through reset `reset`.
///   point_position:   (position of `point` along `axis`) − threshold
///   constraint_force: λ[lambda_index] − threshold
///   coordinate_value: q[coordinate] − threshold
struct PlantGuard {
  enum class Kind { point_position, constraint_force, coordinate_value };
  std::string name;
  Kind kind = Kind::point_position;
  std::string point;
  int axis = 1;
  int lambda_index = -1;
  int coordinate = -1;
  double threshold = 0.0;
  int direction = -1;
  int next_domain = -1;
};

struct PlantDomain {
  std::string name;
  std::vector<int> inputs;                  ///< actuator indices, in the order of u
  std::vector<PlantConstraint> constraints; ///< in the order of λ
  std::vector<PlantGuard> guards;
};

/// Abstract open-loop hybrid model. Immutable; all methods are thread-compatible.
class HybridPlant {
 public:
  virtual ~HybridPlant() = default;

  /// The robot file behind it (coordinate, point, actuator names, limits, defined coordinates).
  virtual const robot::RobotDescription& description() const = 0;
  virtual const std::vector<PlantDomain>& domains() const = 0;

  /// Constrained dynamics of `domain` at (q, q̇) (n each).
  virtual void dynamics(int domain, const Vector<double>& q, const Vector<double>& dq,
                        AffineDynamics<double>& out) const = 0;
  virtual void dynamics(int domain, const Vector<ADScalar>& q, const Vector<ADScalar>& dq,
                        AffineDynamics<ADScalar>& out) const = 0;
  /// The same with the stack-allocated derivative scalar (at most kMaxPlantDirections).
  virtual void dynamics(int domain, const Vector<ADPlantScalar>& q, const Vector<ADPlantScalar>& dq,
                        AffineDynamics<ADPlantScalar>& out) const = 0;
  /// The same in two directions at once (differentiated_dynamics() runs its passes).
  virtual void dynamics(int domain, const Vector<ADPairScalar>& q, const Vector<ADPairScalar>& dq,
                        AffineDynamics<ADPairScalar>& out) const = 0;

  /// dynamics() at (q, q̇) and at (q, 0) together, as the zero-dynamics transcription reads both
  /// at each node: the robot model shares the mass matrix, constraint Jacobian and factorisation.
  /// This default calls dynamics() twice.
  virtual void dynamics_and_rest(int domain, const Vector<double>& q, const Vector<double>& dq,
                                 AffineDynamics<double>& out, AffineDynamics<double>& at_rest) const;

  /// The residual of the constrained equations of motion of `domain` at (q, q̇, q̈) with the inputs
  /// u (m) and constraint forces λ (one per constraint) held: force = D q̈ + H − B u − Jᵀ λ (n),
  /// constraint = the constraints' acceleration J q̈ + J̇ q̇ with the model's stabilisation terms.
  /// Both vanish where dynamics() gives q̈ and λ for u; along the directions q and q̇ carry they
  /// give the dynamics' derivatives by the implicit function theorem, with dynamics_matrices().
  virtual void dynamics_residual(int domain, const Vector<double>& q, const Vector<double>& dq,
                                 const Vector<double>& ddq, const Eigen::VectorXd& u, const Eigen::VectorXd& lambda,
                                 Vector<double>& force, Vector<double>& constraint) const = 0;
  virtual void dynamics_residual(int domain, const Vector<ADPairScalar>& q, const Vector<ADPairScalar>& dq,
                                 const Vector<ADPairScalar>& ddq, const Eigen::VectorXd& u,
                                 const Eigen::VectorXd& lambda, Vector<ADPairScalar>& force,
                                 Vector<ADPairScalar>& constraint) const = 0;
  /// dynamics_residual() at (q, q̇, q̈, u, λ) and at (q, 0, q̈_rest, u_rest, λ_rest) from one
  /// kinematics pass, as the zero-dynamics transcription differentiates both at each node.
  virtual void dynamics_residuals_with_rest(int domain, const Vector<double>& q, const Vector<double>& dq,
                                            const Vector<double>& ddq, const Eigen::VectorXd& u,
                                            const Eigen::VectorXd& lambda, const Vector<double>& ddq_rest,
                                            const Eigen::VectorXd& u_rest, const Eigen::VectorXd& lambda_rest,
                                            Vector<double>& force, Vector<double>& constraint,
                                            Vector<double>& force_rest, Vector<double>& constraint_rest) const = 0;
  virtual void dynamics_residuals_with_rest(int domain, const Vector<ADPairScalar>& q, const Vector<ADPairScalar>& dq,
                                            const Vector<ADPairScalar>& ddq, const Eigen::VectorXd& u,
                                            const Eigen::VectorXd& lambda, const Vector<ADPairScalar>& ddq_rest,
                                            const Eigen::VectorXd& u_rest, const Eigen::VectorXd& lambda_rest,
                                            Vector<ADPairScalar>& force, Vector<ADPairScalar>& constraint,
                                            Vector<ADPairScalar>& force_rest,
                                            Vector<ADPairScalar>& constraint_rest) const = 0;
  /// The mass matrix D(q) (n × n) and the domain's input matrix B (n × m): with
  /// constraint_jacobian(), the residual's Jacobian in (q̈, u, λ).
  virtual void dynamics_matrices(int domain, const Vector<double>& q, Eigen::MatrixXd& mass,
                                 Eigen::MatrixXd& input) const = 0;

  /// Reset map of guard `guard` of `domain`: (q⁻, q̇⁻) ↦ (q⁺, q̇⁺), relabelling included.
  virtual void reset(int domain, int guard, const Vector<double>& q, const Vector<double>& dq,
                     Vector<double>& q_plus, Vector<double>& dq_plus) const = 0;
  virtual void reset(int domain, int guard, const Vector<ADScalar>& q, const Vector<ADScalar>& dq,
                     Vector<ADScalar>& q_plus, Vector<ADScalar>& dq_plus) const = 0;
  /// The same with the stack-allocated derivative scalar (at most kMaxLoopDirections).
  virtual void reset(int domain, int guard, const Vector<ADLoopScalar>& q, const Vector<ADLoopScalar>& dq,
                     Vector<ADLoopScalar>& q_plus, Vector<ADLoopScalar>& dq_plus) const = 0;

  /// World (x, z) position and velocity of a point (index into description().points).
  virtual Eigen::Matrix<double, 2, 1> point_position(int point, const Vector<double>& q) const = 0;
  virtual Eigen::Matrix<ADScalar, 2, 1> point_position(int point, const Vector<ADScalar>& q) const = 0;
  virtual Eigen::Matrix<ADPlantScalar, 2, 1> point_position(int point, const Vector<ADPlantScalar>& q) const = 0;
  virtual Eigen::Matrix<ADLoopScalar, 2, 1> point_position(int point, const Vector<ADLoopScalar>& q) const = 0;
  virtual Eigen::Matrix<ADPairScalar, 2, 1> point_position(int point, const Vector<ADPairScalar>& q) const = 0;
  virtual Eigen::Matrix<double, 2, 1> point_velocity(int point, const Vector<double>& q,
                                                     const Vector<double>& dq) const = 0;
  virtual Eigen::Matrix<ADScalar, 2, 1> point_velocity(int point, const Vector<ADScalar>& q,
                                                       const Vector<ADScalar>& dq) const = 0;
  virtual Eigen::Matrix<ADPlantScalar, 2, 1> point_velocity(int point, const Vector<ADPlantScalar>& q,
                                                            const Vector<ADPlantScalar>& dq) const = 0;
  virtual Eigen::Matrix<ADLoopScalar, 2, 1> point_velocity(int point, const Vector<ADLoopScalar>& q,
                                                           const Vector<ADLoopScalar>& dq) const = 0;
  virtual Eigen::Matrix<ADPairScalar, 2, 1> point_velocity(int point, const Vector<ADPairScalar>& q,
                                                           const Vector<ADPairScalar>& dq) const = 0;
  /// (x, z) Jacobian of a point position with respect to q (2 × n), for initial-state solves.
  virtual Eigen::Matrix<double, 2, Eigen::Dynamic> point_jacobian(int point, const Vector<double>& q) const = 0;

  int num_coordinates() const { return description().num_coordinates(); }
  int num_actuators() const { return static_cast<int>(description().actuators.size()); }
  /// Domain index by name, −1 if unknown.
  int domain_index(const std::string& name) const;
  /// Jacobian of the holonomic constraints of `domain` at q (constraints × n, rows in the order of
  /// λ): a held point's row of point_jacobian, a held coordinate's unit row.
  Eigen::MatrixXd constraint_jacobian(int domain, const Vector<double>& q) const;
};

/// plant.dynamics(domain, q, q̇) with the derivatives that q and q̇ carry (D directions, the largest
/// derivative size among them; an empty derivative is a constant), computed as ⌈D/2⌉ passes in
/// ADPairScalar. Equal to calling plant.dynamics with the ADPlantScalar arguments, to roundoff
/// (~2e-12 of the largest entry on MABEL), at about two thirds of the cost in MABEL's 18
/// directions (the flow Jacobians use it).
void differentiated_dynamics(const HybridPlant& plant, int domain, const Vector<ADPlantScalar>& q,
                             const Vector<ADPlantScalar>& dq, AffineDynamics<ADPlantScalar>& out);

}  // namespace gait::hzd
