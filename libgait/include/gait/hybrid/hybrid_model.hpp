#pragma once
/// The hybrid model of a legged robot, read from the [hybrid] table of its robot file
/// (docs/hybrid-model.md): continuous domains, each a set of holonomic constraints on the
/// generalised coordinates with its inputs and guards, and resets between them.
///
/// State: the full (q, q̇) (n each) in every domain. In a domain with constraint rows
/// φ(q) = 0 (k of them) and inputs u (m), the constrained dynamics solve
///
///     [ D  −Jᵀ ] [ q̈ ]   [ B_d u − H                       ]
///     [ J   0  ] [ λ  ] = [ −J̇ q̇ − 2α J q̇ − β² φ(q)        ]
///
/// with D, H, B from gait::robot (D q̈ + H = B u + Jᵀ λ), J = ∂φ/∂q, and Baumgarte gains α, β
/// ([hybrid] baumgarte, default 0: exact acceleration-level constraints; φ terms only for rows
/// that have a reference value). λ_i is the force (N) or torque (N·m) the constraint exerts along
/// its row: for a point held in z, λ > 0 means the ground pushes up. The solution is affine in u:
/// q̈ = ddq_drift + ddq_input u, λ = lambda_drift + lambda_input u.
///
/// A reset maps (q⁻, q̇⁻) in three steps, each optional:
///   1. position map "hold linkage": chosen coordinates are set to values and chosen others absorb
///      the change so that the linkage joints T q + c stay put (MABEL's spring hard stop);
///   2. plastic impact with an impulsive constraint set J_I: solve
///      [ D  −J_Iᵀ ] [ q̇⁺ ]   [ D q̇⁻ ]
///      [ J_I  0   ] [ Λ  ] = [ 0    ],  so D (q̇⁺ − q̇⁻) = J_Iᵀ Λ and J_I q̇⁺ = 0;
///   3. relabelling by a signed permutation P: (q, q̇) ↦ (P q, P q̇).
///
/// HybridModel is immutable; HybridData<S> is the workspace. Algorithms are templates on the
/// scalar (double instantiated in libgait; Eigen::AutoDiffScalar through detail/hybrid.hxx).
#include <Eigen/Dense>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gait/robot/robot.hpp"

namespace gait::hybrid {

template <class S> using VectorX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S> using MatrixX = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

/// One scalar holonomic constraint row: a robot point held along a world axis, or a generalised
/// coordinate held at a value.
struct Constraint {
  enum class Kind { point, coordinate };
  Kind kind = Kind::point;
  std::string name;      ///< "toe_st.z", "q_Bsp_sw"
  int point = -1;        ///< robot point index (Kind::point)
  int axis = 2;          ///< world axis 0 = x, 1 = y, 2 = z (Kind::point)
  int coordinate = -1;   ///< generalised coordinate index (Kind::coordinate)
  /// Position the row holds (point: optional, e.g. the ground height z = 0; coordinate: its
  /// value). Used only by Baumgarte stabilisation; absent means "wherever it was at entry".
  std::optional<double> value;
};

enum class GuardKind {
  point_position,    ///< g = p_axis(q) − threshold
  constraint_force,  ///< g = λ_row − threshold (affine in u)
  coordinate_value,  ///< g = q_i − threshold
};

/// A guard of a domain: the event happens when g crosses zero in `direction`.
struct Guard {
  std::string name;
  GuardKind kind = GuardKind::point_position;
  int point = -1, axis = 2;  ///< point_position
  int constraint = -1;       ///< constraint_force: row index into the domain's constraints
  int coordinate = -1;       ///< coordinate_value
  double threshold = 0.0;
  int direction = -1;        ///< −1 falling (from g > 0 to g < 0), +1 rising, 0 either
  int next_domain = -1;
  int reset = -1;            ///< index into HybridModel::resets(), −1 for none (identity)
};

struct Domain {
  std::string name;
  std::vector<int> inputs;              ///< actuator indices, in the order of u
  std::vector<Constraint> constraints;  ///< in the order of λ
  std::vector<Guard> guards;
  Eigen::MatrixXd input_matrix;         ///< B_d (n × m): the columns of B for `inputs`
  int num_inputs() const { return static_cast<int>(inputs.size()); }
  int num_constraints() const { return static_cast<int>(constraints.size()); }
};

/// A signed permutation of the coordinates, with the matching renaming of points:
/// q_new[i] = sign_i q_old[source_i], i.e. q_new = P q_old.
struct Relabelling {
  std::string name;
  Eigen::MatrixXd matrix;          ///< P (n × n), one ±1 per row and per column
  std::vector<int> point_source;   ///< point p after relabelling is point point_source[p] before
};

struct Reset {
  std::string name;
  /// Position map q ↦ position_matrix q + position_offset (identity when absent).
  bool has_position_map = false;
  Eigen::MatrixXd position_matrix;
  Eigen::VectorXd position_offset;
  std::vector<int> set_coordinates;     ///< the coordinates the map sets…
  std::vector<double> set_values;       ///< …to these values…
  std::vector<int> adjust_coordinates;  ///< …with these absorbing the change (linkage fixed)
  std::vector<Constraint> impact;       ///< impulsive constraint rows (velocity level)
  int relabelling = -1;                 ///< index into relabellings(), −1 for none
};

class HybridModel {
 public:
  /// Resolves a parsed hybrid description against the robot. Use load_hybrid_model().
  HybridModel(std::shared_ptr<const robot::Robot> robot, std::vector<Domain> domains, std::vector<Reset> resets,
              std::vector<Relabelling> relabellings, int initial_domain, double baumgarte_alpha,
              double baumgarte_beta);

  const robot::Robot& robot() const { return *robot_; }
  std::shared_ptr<const robot::Robot> robot_pointer() const { return robot_; }
  const std::vector<Domain>& domains() const { return domains_; }
  const Domain& domain(int index) const;
  const std::vector<Reset>& resets() const { return resets_; }
  const Reset& reset(int index) const;
  const std::vector<Relabelling>& relabellings() const { return relabellings_; }
  int initial_domain() const { return initial_domain_; }
  double baumgarte_alpha() const { return baumgarte_alpha_; }
  double baumgarte_beta() const { return baumgarte_beta_; }
  int num_coordinates() const { return robot_->num_coordinates(); }

  /// Index by name, −1 if unknown.
  int domain_index(const std::string& name) const;
  int reset_index(const std::string& name) const;

 private:
  std::shared_ptr<const robot::Robot> robot_;
  std::vector<Domain> domains_;
  std::vector<Reset> resets_;
  std::vector<Relabelling> relabellings_;
  int initial_domain_ = 0;
  double baumgarte_alpha_ = 0.0, baumgarte_beta_ = 0.0;
};

/// Reads a robot file with its [hybrid] table and validates it: unknown domain, reset,
/// relabelling, point, coordinate or actuator names; duplicate constraint rows; a force guard on a
/// row the domain does not have; a hold-linkage map that cannot keep T q + c fixed (the adjusted
/// coordinates' columns of T must span the set coordinates' columns); a relabelling that is not
/// a signed permutation or whose point renaming disagrees with the coordinate permutation (the
/// renamed point must be where the old point was). Throws gait::NoInputError for a missing file,
/// gait::DataError ("<file>:<line>: <key path>: <reason>") otherwise, also when the file has no
/// [hybrid] table.
HybridModel load_hybrid_model(const std::string& path);

/// Workspace for one hybrid model; matrices are resized to the domain in use.
template <class S>
struct HybridData {
  explicit HybridData(const HybridModel& model);

  robot::RobotData<S> robot;
  MatrixX<S> constraint_jacobian;  ///< J (k × n) of the last domain or impact set
  VectorX<S> constraint_bias;      ///< J̇ q̇ (k)
  VectorX<S> constraint_error;     ///< φ(q) (k), zero for rows without a reference value
  MatrixX<S> kkt;                  ///< [D −Jᵀ; J 0] ((n + k)²)

  VectorX<S> ddq_drift;     ///< n
  MatrixX<S> ddq_input;     ///< n × m
  VectorX<S> lambda_drift;  ///< k
  MatrixX<S> lambda_input;  ///< k × m
  VectorX<S> ddq_drift_at_rest;     ///< n, a at q̇ = 0 (constrained_dynamics_and_rest)
  VectorX<S> lambda_drift_at_rest;  ///< k, l at q̇ = 0 (constrained_dynamics_and_rest)
  VectorX<S> ddq;           ///< n, from the overload taking u
  VectorX<S> lambda;        ///< k, from the overload taking u

  VectorX<S> guard_drift;  ///< one per guard of the domain
  MatrixX<S> guard_input;  ///< guards × m (nonzero rows only for constraint-force guards)

  VectorX<S> impulse;       ///< Λ of the last reset's impact (size of its impact set)
  VectorX<S> q_after_map;   ///< q after the position map of the last reset (before relabelling)
};

/// J (k × n), J̇ q̇ and φ(q) of a list of constraint rows, into data.constraint_*.
template <class S>
void constraint_kinematics(const HybridModel& model, const std::vector<Constraint>& rows, HybridData<S>& data,
                           const VectorX<S>& q, const VectorX<S>& dq);

/// Constrained dynamics of `domain` at (q, q̇), affine in its inputs: fills data.ddq_drift,
/// ddq_input, lambda_drift, lambda_input (and data.robot's D and H, data.constraint_*).
/// Throws std::invalid_argument for a wrong size or domain, std::runtime_error if the KKT matrix
/// is singular (dependent constraint rows).
template <class S>
void constrained_dynamics(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                          const VectorX<S>& dq);
/// The same, and from the same factorisation the drift at (q, 0) into data.ddq_drift_at_rest and
/// data.lambda_drift_at_rest (the input parts do not depend on q̇): the zero-dynamics
/// transcription needs both at every node, for the price of one solve more.
template <class S>
void constrained_dynamics_and_rest(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                                   const VectorX<S>& dq);
/// The residual of the constrained equations of motion of `domain` at (q, q̇, q̈) with inputs u and
/// constraint forces λ held: force = D q̈ + H − B u − Jᵀ λ (n) and constraint = J q̈ + J̇ q̇ plus the
/// Baumgarte terms (k), both zero where constrained_dynamics gives q̈ and λ for u. One inverse
/// dynamics pass and the constraint rows; no mass matrix and no factorisation, so that its
/// derivatives give those of the dynamics (implicit function theorem) at a fraction of the cost.
template <class S>
void dynamics_residual(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                       const VectorX<S>& dq, const VectorX<S>& ddq, const Eigen::VectorXd& u,
                       const Eigen::VectorXd& lambda, VectorX<S>& force, VectorX<S>& constraint);
/// dynamics_residual at (q, q̇, q̈, u, λ) and at (q, 0, q̈_rest, u_rest, λ_rest) from one kinematics
/// pass: the zero-dynamics transcription differentiates both at each node.
template <class S>
void dynamics_residuals_with_rest(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                                  const VectorX<S>& dq, const VectorX<S>& ddq, const Eigen::VectorXd& u,
                                  const Eigen::VectorXd& lambda, const VectorX<S>& ddq_rest,
                                  const Eigen::VectorXd& u_rest, const Eigen::VectorXd& lambda_rest,
                                  VectorX<S>& force, VectorX<S>& constraint, VectorX<S>& force_rest,
                                  VectorX<S>& constraint_rest);
/// The same at a given input u (m): also solves for data.ddq and data.lambda directly.
template <class S>
void constrained_dynamics(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                          const VectorX<S>& dq, const VectorX<S>& u);

/// Guard values of `domain`, affine in u: g = data.guard_drift + data.guard_input u (runs
/// constrained_dynamics when the domain has a constraint-force guard).
template <class S>
void guard_values(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                  const VectorX<S>& dq);
/// Guard values at a given input u.
template <class S>
VectorX<S> guard_values(const HybridModel& model, int domain, HybridData<S>& data, const VectorX<S>& q,
                        const VectorX<S>& dq, const VectorX<S>& u);

/// Applies reset `reset` to (q⁻, q̇⁻): position map, impact, relabelling; writes (q⁺, q̇⁺), the
/// impulse into data.impulse. Throws std::runtime_error if the impact system is singular.
template <class S>
void apply_reset(const HybridModel& model, int reset, HybridData<S>& data, const VectorX<S>& q_minus,
                 const VectorX<S>& dq_minus, VectorX<S>& q_plus, VectorX<S>& dq_plus);

/// (P q, P q̇) for relabelling `relabelling`.
template <class S>
void relabel(const HybridModel& model, int relabelling, const VectorX<S>& q, const VectorX<S>& dq, VectorX<S>& q_out,
             VectorX<S>& dq_out);

}  // namespace gait::hybrid

#include "gait/hybrid/detail/hybrid.hxx"
