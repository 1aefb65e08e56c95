#include "gait/gaitopt/zero_dynamics_nlp.hpp"

#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "cached_sets.hpp"
#include "gait/control/bezier.hpp"
#include "gait/errors.hpp"
#include "gait/hzd/autodiff.hpp"
#include "gait/numerics/chebyshev.hpp"
#include "gait/numerics/small_linear_solve.hpp"

namespace gait::gaitopt {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Derivatives of a node in its own few inputs (θ, h_d, h_d'/span, h_d''/span²): stack vectors.
using LocalScalar = hzd::ADPlantScalar;
// Derivatives in the decision variables (RABBIT: 27), on the stack: the smaller buffer up to 32 of
// them (half the memory an evaluation moves), the larger up to 64; the constructor refuses designs
// with more than hzd::kMaxLoopDirections.
using SmallGlobalScalar = hzd::ADPlantScalar;
using GlobalScalar = hzd::ADLoopScalar;

template <class S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <class S>
using Matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

using control::detail::value_of;

// Products written out so that every intermediate of an AD scalar is materialised (constants with
// empty derivative vectors then combine with full ones; see gait/control/bezier.hpp).
template <class S>
Matrix<S> product(const Matrix<S>& A, const Matrix<S>& B) {
  Matrix<S> C(A.rows(), B.cols());
  for (Eigen::Index i = 0; i < A.rows(); ++i)
    for (Eigen::Index j = 0; j < B.cols(); ++j) {
      S sum = S(A(i, 0) * B(0, j));
      for (Eigen::Index k = 1; k < A.cols(); ++k) {
        const S term = S(A(i, k) * B(k, j));
        sum = S(sum + term);
      }
      C(i, j) = sum;
    }
  return C;
}
template <class S>
Vector<S> product(const Matrix<S>& A, const Vector<S>& b) {
  const Matrix<S> B = b;
  return product(A, B).col(0);
}
using hzd::detail::dot;

// What the dynamics give at one node: θ̈ = κ₁ θ̇² + κ₂, u = u₀ + θ̇² u₂, λ = λ₀ + θ̇² λ₂.
template <class S>
struct NodeDynamics {
  S kappa1, kappa2;
  Vector<S> u0, u2, lambda0, lambda2;
};

// One node of the step in scalar S: the configuration, the velocity per unit phase rate, the
// dynamics, and the point and limit quantities the constraints read.
template <class S>
struct Node {
  Vector<S> q, dq;  // dq: q̇ at θ̇ = 1
  NodeDynamics<S> dynamics;
  S clearance_height = S(0.0);  // height of the clearance point (when the design has one)
};

// The motion the dynamics give at a node, at rest and at unit phase rate: q̈, u and λ.
template <class S>
struct NodeMotion {
  struct State {
    Vector<S> ddq, u, lambda;
  };
  State at_rest, at_unit_rate;
};

// A node on the surface at one w: its configuration, its velocity per unit phase rate and, once
// solved, its dynamics.
struct SurfaceNode {
  Eigen::VectorXd q, dq;
  bool solved = false;
  NodeMotion<double> motion;
  NodeDynamics<double> values;
};
struct SurfacePoints {
  std::vector<SurfaceNode> nodes;
};

// The node's derivatives are taken two input directions per pass (hzd::ADPairScalar): x seeded
// with columns j and j + 1 of its local derivatives (the second left zero past `count`).
using Pair = hzd::ADPairScalar;
void seed_pair(const Eigen::VectorXd& x, const Eigen::MatrixXd& local, int j, int count, Vector<Pair>& seeded) {
  seeded.resize(x.size());
  for (Eigen::Index k = 0; k < x.size(); ++k) {
    Pair::DerType d = Pair::DerType::Zero();
    for (int e = 0; e < 2 && j + e < count; ++e) d[e] = local(k, j + e);
    seeded[k] = Pair(x[k], d);
  }
}

}  // namespace

struct ZeroDynamicsNlp::Impl {
  std::shared_ptr<const hzd::ClosedLoop> cl;
  std::unique_ptr<GaitNlp> nlp;
  // The design (description, target speed, scales, cost weight) is the judge's: nlp->description().
  int intervals = 24;
  int domain = 0, hybrid = 0, guard = 0;
  int n = 0, p = 0, m = 0, M = 0, num_alpha = 0, num_variables = 0, num_local = 0;
  hzd::VirtualConstraintStructure structure;
  int alpha_offset = 0, theta_offset = 0;  // in the closed loop's parameter vector
  Eigen::VectorXd base_p;
  double s_end = 0.98;
  Eigen::VectorXd nodes;           // s_j
  Eigen::MatrixXd integration;     // Q
  Eigen::MatrixXd basis, basis1, basis2;  // (M + 1) × nodes: Bernstein basis and its s-derivatives
  // Constraints of the domain, in the order of λ.
  std::vector<hzd::PlantConstraint> constraints;
  std::vector<int> constraint_points;
  int normal_row = -1, tangential_row = -1;  // into λ
  int guard_point = -1, guard_axis = 1, guard_direction = -1;
  double guard_threshold = 0.0;
  int clearance_point = -1;
  double clearance_height = 0.0;
  std::vector<int> limited_inputs;     // positions in the domain's inputs
  Eigen::VectorXd input_limit, inverse_limit2;  // per domain input
  Scales scales;

  struct Group {
    std::string name;
    int offset = 0, size = 0;
  };
  std::vector<Group> groups;
  Eigen::VectorXd row_lower, row_upper, row_scaling;
  int num_rows = 0;

  struct Cache {
    Eigen::VectorXd w;
    SurfacePoints surface;
    bool has_values = false, has_jacobians = false, ok = false;
    std::string failure;
    Eigen::VectorXd rows;
    double cost = kNaN;
    Eigen::MatrixXd rows_jacobian;
    Eigen::RowVectorXd cost_gradient;
  };
  mutable Cache cache;

  opt::Problem problem;

  Eigen::VectorXd parameters_of(const Eigen::VectorXd& w) const {
    Eigen::VectorXd params = base_p;
    params.segment(alpha_offset, num_alpha) = w.head(num_alpha);
    params.segment(theta_offset, 2) = w.segment(num_alpha, 2);
    return params;
  }

  // q and q̇ (per unit θ̇) on the surface at node j, by the closed loop's own Newton solve.
  void configuration(const Eigen::VectorXd& params, double theta, Eigen::VectorXd& guess, Eigen::VectorXd& q,
                     Eigen::VectorXd& dq) const {
    const Eigen::VectorXd x = cl->state_on_zero_dynamics(domain, params, theta, 1.0, {}, {}, guess);
    q = x.head(n);
    dq = x.segment(n, n);
    guess = q;
  }

  // K = [H; cᵀ; constraint rows]: the Jacobian of the surface equations in q.
  Eigen::MatrixXd surface_jacobian(const Eigen::VectorXd& q) const {
    Eigen::MatrixXd K(n, n);
    K.topRows(p) = structure.output_matrix;
    K.row(p) = structure.phase_gradient.transpose();
    K.bottomRows(n - p - 1) = cl->plant().constraint_jacobian(hybrid, q);
    return K;
  }

  // The constrained dynamics at rest (q̇ = 0) and at unit phase rate.
  void plant_dynamics(const Eigen::VectorXd& q, const Eigen::VectorXd& dq, hzd::AffineDynamics<double>& at_rest,
                      hzd::AffineDynamics<double>& at_unit_rate) const {
    cl->plant().dynamics_and_rest(hybrid, q, dq, at_unit_rate, at_rest);
  }

  template <class T>
  NodeDynamics<T> dynamics_at(const hzd::AffineDynamics<T>& at_rest, const hzd::AffineDynamics<T>& at_unit_rate,
                              const Vector<T>& h1, const Vector<T>& h2, NodeMotion<T>* motion = nullptr) const {
    // ÿ = J_y q̈ + v with J_y = H − h_d' cᵀ/span and v = −h_d'' ṡ² (= −h2 at θ̇ = 1).
    Matrix<T> Jy(p, n);
    for (int i = 0; i < p; ++i)
      for (int k = 0; k < n; ++k) {
        const T slope = T(h1[i] * structure.phase_gradient[k]);
        Jy(i, k) = T(structure.output_matrix(i, k) - slope);
      }
    NodeDynamics<T> out;
    const Vector<T> drift_rest = product(Jy, at_rest.ddq_drift);
    const Vector<T> drift_unit = product(Jy, at_unit_rate.ddq_drift);
    Vector<T> rhs_rest(p), rhs_unit(p);
    for (int i = 0; i < p; ++i) {
      rhs_rest[i] = T(-drift_rest[i]);
      rhs_unit[i] = T(h2[i] - drift_unit[i]);
    }
    const Vector<T> u_rest = numerics::solve_small_system<T>(product(Jy, at_rest.ddq_input), rhs_rest);
    const Vector<T> u_unit = numerics::solve_small_system<T>(product(Jy, at_unit_rate.ddq_input), rhs_unit);
    const Vector<T> input_rest = product(at_rest.ddq_input, u_rest);
    const Vector<T> input_unit = product(at_unit_rate.ddq_input, u_unit);
    Vector<T> ddq_rest(n), ddq_unit(n);
    for (int k = 0; k < n; ++k) {
      ddq_rest[k] = T(at_rest.ddq_drift[k] + input_rest[k]);
      ddq_unit[k] = T(at_unit_rate.ddq_drift[k] + input_unit[k]);
    }
    out.kappa2 = dot(structure.phase_gradient, ddq_rest);
    const T kappa_unit = dot(structure.phase_gradient, ddq_unit);
    out.kappa1 = T(kappa_unit - out.kappa2);
    out.u0 = u_rest;
    out.u2.resize(m);
    for (int i = 0; i < m; ++i) out.u2[i] = T(u_unit[i] - u_rest[i]);
    const Vector<T> force_rest = product(at_rest.lambda_input, u_rest);
    const Vector<T> force_unit = product(at_unit_rate.lambda_input, u_unit);
    const Eigen::Index nc = at_rest.lambda_drift.size();
    out.lambda0.resize(nc);
    out.lambda2.resize(nc);
    for (Eigen::Index r = 0; r < nc; ++r) {
      out.lambda0[r] = T(at_rest.lambda_drift[r] + force_rest[r]);
      const T unit = T(at_unit_rate.lambda_drift[r] + force_unit[r]);
      out.lambda2[r] = T(unit - out.lambda0[r]);
    }
    if (motion) {
      motion->at_rest = {ddq_rest, u_rest, out.lambda0};
      motion->at_unit_rate = {ddq_unit, u_unit, Vector<T>(out.lambda0 + out.lambda2)};
    }
    return out;
  }

  // The node's dynamics with derivatives in its L local inputs, by the implicit function theorem:
  // at rest and at unit phase rate, Z = (q̈, u, λ) solves F(Z) = 0 with
  //   F = [D q̈ + H − B u − Jᵀ λ;  J q̈ + J̇ q̇ (+ stabilisation);  J_y q̈ − h2 θ̇²],
  // so dZ = −(∂F/∂Z)⁻¹ ∂F/∂(inputs) at Z held. ∂F/∂Z = [D −B −Jᵀ; J 0 0; J_y 0 0] is the same at
  // rest and at unit rate (one factorisation); ∂F/∂(inputs) differentiates residuals, one
  // inverse-dynamics pass each, instead of the mass matrix and its factorisation. q and q̇ along
  // the inputs: q_local (n × L) and dq_local (n × L).
  NodeDynamics<LocalScalar> dynamics_derivatives(const SurfaceNode& at, const Eigen::MatrixXd& q_local,
                                                 const Eigen::MatrixXd& dq_local, const Eigen::VectorXd& h1) const {
    const int L = num_local, Lq = 1 + p, Lqd = 1 + 2 * p;
    const auto& plant = cl->plant();
    const Eigen::VectorXd& q = at.q;
    const Eigen::VectorXd& dq = at.dq;
    const NodeMotion<double>& motion = at.motion;
    const NodeDynamics<double>& values = at.values;
    const Eigen::Index c = values.lambda0.size(), N = n + m + c;

    Eigen::MatrixXd mass, input;
    plant.dynamics_matrices(hybrid, q, mass, input);
    const Eigen::MatrixXd Jc = plant.constraint_jacobian(hybrid, q);
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(N, N);
    A.topLeftCorner(n, n) = mass;
    A.block(0, n, n, m) = -input;
    A.block(0, n + m, n, c) = -Jc.transpose();
    A.block(n, 0, c, n) = Jc;
    for (int i = 0; i < p; ++i)
      A.row(n + c + i).head(n) = structure.output_matrix.row(i) - h1[i] * structure.phase_gradient.transpose();

    // ∂F/∂(inputs) at Z held: rest in the first N × L block, unit rate in the second. The rest
    // state moves along q's Lq directions only, the moving one also along q̇'s: the first passes
    // give both from one kinematics pass, the rest the moving state alone.
    Eigen::MatrixXd R = Eigen::MatrixXd::Zero(N, 2 * L);
    const auto& rest = motion.at_rest;
    const auto& moving = motion.at_unit_rate;
    Vector<Pair> q2(n), dq2(n), ddq_moving(n), ddq_rest(n), force, constraint, force_rest, constraint_rest;
    for (int k = 0; k < n; ++k) {
      ddq_moving[k] = Pair(moving.ddq[k]);
      ddq_rest[k] = Pair(rest.ddq[k]);
    }
    auto store = [&](const Vector<Pair>& f, const Vector<Pair>& g, int j, Eigen::Index column, int directions) {
      for (int e = 0; e < 2 && j + e < directions; ++e) {
        for (int k = 0; k < n; ++k) R(k, column + j + e) = f[k].derivatives()[e];
        for (Eigen::Index r = 0; r < c; ++r) R(n + r, column + j + e) = g[r].derivatives()[e];
      }
    };
    for (int j = 0; j < Lqd; j += 2) {
      seed_pair(q, q_local, j, Lqd, q2);
      seed_pair(dq, dq_local, j, Lqd, dq2);
      if (j < Lq) {
        plant.dynamics_residuals_with_rest(hybrid, q2, dq2, ddq_moving, moving.u, moving.lambda, ddq_rest, rest.u,
                                           rest.lambda, force, constraint, force_rest, constraint_rest);
        store(force_rest, constraint_rest, j, 0, Lq);
      } else {
        plant.dynamics_residual(hybrid, q2, dq2, ddq_moving, moving.u, moving.lambda, force, constraint);
      }
      store(force, constraint, j, L, Lqd);
    }
    // J_y q̈ − h2 θ̇²: J_y reads h' (= h1), the rest h'' (= h2).
    const double rest_phase_acceleration = structure.phase_gradient.dot(rest.ddq);
    const double moving_phase_acceleration = structure.phase_gradient.dot(moving.ddq);
    for (int i = 0; i < p; ++i) {
      R(n + c + i, 1 + p + i) = -rest_phase_acceleration;
      R(n + c + i, L + 1 + p + i) = -moving_phase_acceleration;
      R(n + c + i, L + 1 + 2 * p + i) = -1.0;
    }
    const Eigen::MatrixXd dZ = -Eigen::PartialPivLU<Eigen::MatrixXd>(A).solve(R);

    auto scalar = [&](double value, const Eigen::RowVectorXd& derivatives) {
      return LocalScalar(value, derivatives.transpose());
    };
    const Eigen::MatrixXd d_rest = dZ.leftCols(L), unit = dZ.rightCols(L);
    NodeDynamics<LocalScalar> out;
    const Eigen::RowVectorXd dkappa2 = structure.phase_gradient.transpose() * d_rest.topRows(n);
    const Eigen::RowVectorXd dkappa_unit = structure.phase_gradient.transpose() * unit.topRows(n);
    out.kappa2 = scalar(values.kappa2, dkappa2);
    out.kappa1 = scalar(values.kappa1, dkappa_unit - dkappa2);
    out.u0.resize(m);
    out.u2.resize(m);
    for (int i = 0; i < m; ++i) {
      out.u0[i] = scalar(values.u0[i], d_rest.row(n + i));
      out.u2[i] = scalar(values.u2[i], unit.row(n + i) - d_rest.row(n + i));
    }
    out.lambda0.resize(c);
    out.lambda2.resize(c);
    for (Eigen::Index r = 0; r < c; ++r) {
      out.lambda0[r] = scalar(values.lambda0[r], d_rest.row(n + m + r));
      out.lambda2[r] = scalar(values.lambda2[r], unit.row(n + m + r) - d_rest.row(n + m + r));
    }
    return out;
  }

  // h_d, h_d'/span, h_d''/span² at node j.
  void node_curve(const Eigen::VectorXd& w, int j, Eigen::VectorXd& h, Eigen::VectorXd& h1, Eigen::VectorXd& h2) const {
    const Eigen::Map<const Eigen::MatrixXd> alpha(w.data(), p, M + 1);
    const double span = w[num_alpha + 1] - w[num_alpha];
    h = alpha * basis.col(j);
    h1 = alpha * basis1.col(j) / span;
    h2 = alpha * basis2.col(j) / (span * span);
  }

  // The node's dynamics at its configuration, once per w.
  void solve_node(SurfaceNode& at, const Eigen::VectorXd& h1, const Eigen::VectorXd& h2) const {
    if (at.solved) return;
    hzd::AffineDynamics<double> at_rest, at_unit_rate;
    plant_dynamics(at.q, at.dq, at_rest, at_unit_rate);
    at.values = dynamics_at<double>(at_rest, at_unit_rate, h1, h2, &at.motion);
    at.solved = true;
  }

  Node<double> node_values(const Eigen::VectorXd& w, int j, SurfaceNode& at) const {
    Eigen::VectorXd h, h1, h2;
    node_curve(w, j, h, h1, h2);
    Node<double> node;
    node.q = at.q;
    node.dq = at.dq;
    solve_node(at, h1, h2);
    node.dynamics = at.values;
    if (clearance_point >= 0) node.clearance_height = cl->plant().point_position(clearance_point, at.q)[1];
    return node;
  }

  // The node with derivatives in the decision variables: in the node's own inputs (implicit
  // function theorem, dynamics_derivatives), then the chain rule through ∂(inputs)/∂w.
  template <class G>
  Node<G> node_derivatives(const Eigen::VectorXd& w, int j, SurfaceNode& at) const {
    const Eigen::VectorXd& q = at.q;
    const Eigen::VectorXd& dq = at.dq;
    Eigen::VectorXd h, h1, h2;
    node_curve(w, j, h, h1, h2);
    solve_node(at, h1, h2);
    const double span = w[num_alpha + 1] - w[num_alpha];
    const int L = num_local;
    // q reads θ and h (the first Lq inputs), q̇ also h'.
    const int Lq = 1 + p;

    // Local inputs: θ (0), h (1..p), h1 (1+p..2p), h2 (1+2p..3p). Their derivatives in w:
    Eigen::MatrixXd local_to_global = Eigen::MatrixXd::Zero(L, num_variables);
    local_to_global(0, num_alpha) = 1.0 - nodes[j];
    local_to_global(0, num_alpha + 1) = nodes[j];
    for (int i = 0; i < p; ++i) {
      for (int k = 0; k <= M; ++k) {
        const int column = i + p * k;
        local_to_global(1 + i, column) = basis(k, j);
        local_to_global(1 + p + i, column) = basis1(k, j) / span;
        local_to_global(1 + 2 * p + i, column) = basis2(k, j) / (span * span);
      }
      // ∂(1/span)/∂θ⁺ = 1/span², ∂(1/span)/∂θ⁻ = −1/span².
      local_to_global(1 + p + i, num_alpha) = h1[i] / span;
      local_to_global(1 + p + i, num_alpha + 1) = -h1[i] / span;
      local_to_global(1 + 2 * p + i, num_alpha) = 2.0 * h2[i] / span;
      local_to_global(1 + 2 * p + i, num_alpha + 1) = -2.0 * h2[i] / span;
    }

    // q(inputs): K dq = [dh; dθ; 0]. q̇(inputs): K q̇ = [h1; 1; 0], so K dq̇ = [dh1; 0; −∂(J q̇)/∂q dq].
    const Eigen::PartialPivLU<Eigen::MatrixXd> K(surface_jacobian(q));
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, L);
    for (int i = 0; i < p; ++i) rhs(i, 1 + i) = 1.0;
    rhs(p, 0) = 1.0;
    const Eigen::MatrixXd q_local = K.solve(rhs);
    rhs.setZero();
    for (int i = 0; i < p; ++i) rhs(i, 1 + p + i) = 1.0;
    // q reads θ and h only: its columns for h' and h'' are zero.
    Vector<LocalScalar> q_l(n);
    for (int k = 0; k < n; ++k) q_l[k] = LocalScalar(q[k], q_local.row(k).transpose());
    // Point kinematics along q's Lq input directions, two per pass (as for the dynamics): q along
    // directions j and j + 1.
    Vector<Pair> q2(n);
    auto store_pair = [&](const Pair& x, int j, auto&& row) {
      row[j] = x.derivatives()[0];
      if (j + 1 < Lq) row[j + 1] = x.derivatives()[1];
    };
    {
      // ∂(J(q) q̇)/∂q along the inputs, q̇ held.
      Vector<Pair> dq_held(n);
      for (int k = 0; k < n; ++k) dq_held[k] = Pair(dq[k]);
      int last_point = -1;
      Eigen::Matrix<double, 2, Eigen::Dynamic> dv(2, Lq);
      for (size_t r = 0; r < constraints.size(); ++r) {
        if (constraints[r].kind != hzd::PlantConstraint::Kind::point) continue;
        if (constraint_points[r] != last_point) {
          for (int j = 0; j < Lq; j += 2) {
            seed_pair(q, q_local, j, Lq, q2);
            const auto v = cl->plant().point_velocity(constraint_points[r], q2, dq_held);
            for (int axis = 0; axis < 2; ++axis) store_pair(v[axis], j, dv.row(axis));
          }
        }
        last_point = constraint_points[r];
        rhs.row(p + 1 + static_cast<Eigen::Index>(r)).head(Lq) = -dv.row(constraints[r].axis);
      }
    }
    const Eigen::MatrixXd dq_local = K.solve(rhs);

    Vector<LocalScalar> dq_l(n);
    for (int k = 0; k < n; ++k) dq_l[k] = LocalScalar(dq[k], dq_local.row(k).transpose());
    // The clearance point's height in the node's few inputs (q reads Lq of them), not in all of w:
    // a kinematics pass in 27 directions costs more, one in AD vectors of five more than in pairs.
    LocalScalar clearance(0.0);
    if (clearance_point >= 0) {
      Eigen::RowVectorXd height = Eigen::RowVectorXd::Zero(L);
      double value = 0.0;
      for (int j = 0; j < Lq; j += 2) {
        seed_pair(q, q_local, j, Lq, q2);
        const Pair z = cl->plant().point_position(clearance_point, q2)[1];
        value = z.value();
        store_pair(z, j, height);
      }
      clearance = LocalScalar(value, height.transpose());
    }
    const NodeDynamics<LocalScalar> local = dynamics_derivatives(at, q_local, dq_local, h1);

    const Eigen::MatrixXd global_from_local = local_to_global.transpose();
    auto lift = [&](const LocalScalar& x) {
      return G(x.value(), typename G::DerType(global_from_local * hzd::ad_gradient(x, L)));
    };
    auto lift_vector = [&](const Vector<LocalScalar>& x) {
      Vector<G> out(x.size());
      for (Eigen::Index i = 0; i < x.size(); ++i) out[i] = lift(x[i]);
      return out;
    };
    Node<G> node;
    node.q = lift_vector(q_l);
    node.dq = lift_vector(dq_l);
    node.dynamics.kappa1 = lift(local.kappa1);
    node.dynamics.kappa2 = lift(local.kappa2);
    node.dynamics.u0 = lift_vector(local.u0);
    node.dynamics.u2 = lift_vector(local.u2);
    node.dynamics.lambda0 = lift_vector(local.lambda0);
    node.dynamics.lambda2 = lift_vector(local.lambda2);
    if (clearance_point >= 0) node.clearance_height = lift(clearance);
    return node;
  }

  // The post-impact closed-loop state of x⁻ (re-origin included), with derivatives for the AD scalars.
  Vector<double> reset_of(const Vector<double>& x_minus, const Eigen::VectorXd& params) const {
    Eigen::VectorXd x_plus;
    cl->reset(domain, guard, x_minus, params, x_plus);
    return x_plus;
  }
  template <class G>
  Vector<G> reset_of(const Vector<G>& x_minus, const Eigen::VectorXd& params) const {
    // The parameters in w are α and θ± (the reset's correction memory may read them).
    Vector<GlobalScalar> p(params.size()), x(x_minus.size()), x_plus;
    for (Eigen::Index k = 0; k < params.size(); ++k) p[k] = GlobalScalar(params[k], GlobalScalar::DerType::Zero(num_variables));
    for (int k = 0; k < num_alpha; ++k) p[alpha_offset + k].derivatives()[k] = 1.0;
    for (int k = 0; k < 2; ++k) p[theta_offset + k].derivatives()[num_alpha + k] = 1.0;
    for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = GlobalScalar(x_minus[i].value(), x_minus[i].derivatives());
    cl->reset(domain, guard, x, p, x_plus);
    if constexpr (std::is_same_v<G, GlobalScalar>) {
      return x_plus;
    } else {
      Vector<G> out(x_plus.size());
      for (Eigen::Index i = 0; i < x_plus.size(); ++i) out[i] = G(x_plus[i].value(), x_plus[i].derivatives());
      return out;
    }
  }

  template <class S>
  S constant(double value) const {
    if constexpr (std::is_same_v<S, double>)
      return value;
    else
      return S(value, S::DerType::Zero(num_variables));
  }

  // The whole step in scalar S (double: values; GlobalScalar: values and derivatives in w).
  // surface: the nodes on the surface at w (configurations and dynamics), used if it holds them
  // (an earlier evaluation at the same w), else filled.
  template <class S>
  void compute(const Eigen::VectorXd& w, Vector<S>& rows, S& cost, ZeroDynamicsStep* report,
               SurfacePoints* surface = nullptr) const {
    using std::exp;
    using std::sqrt;
    const Eigen::VectorXd params = parameters_of(w);
    const int J = intervals + 1;
    std::vector<Node<S>> node(static_cast<size_t>(J));
    SurfacePoints own;
    if (!surface) surface = &own;
    const bool known = static_cast<int>(surface->nodes.size()) == J;
    if (!known) surface->nodes.assign(static_cast<size_t>(J), SurfaceNode{});
    // The first node starts from the initial gait's configuration; each next from the last.
    Eigen::VectorXd guess = base_q_guess;
    const double theta_start = w[num_alpha], span_value = w[num_alpha + 1] - theta_start;
    for (int j = 0; j < J; ++j) {
      const auto k = static_cast<size_t>(j);
      SurfaceNode& at = surface->nodes[k];
      if (!known) configuration(params, theta_start + nodes[j] * span_value, guess, at.q, at.dq);
      if constexpr (std::is_same_v<S, double>)
        node[k] = node_values(w, j, at);
      else
        node[k] = node_derivatives<S>(w, j, at);
    }
    Vector<S> wv(num_variables);
    for (int k = 0; k < num_variables; ++k) {
      if constexpr (std::is_same_v<S, double>)
        wv[k] = w[k];
      else
        wv[k] = S(w[k], num_variables, k);
    }
    const S theta_plus = wv[num_alpha], theta_minus = wv[num_alpha + 1], zeta_plus = wv[num_alpha + 2];
    const S span = S(theta_minus - theta_plus);
    const double direction = value_of(span) < 0.0 ? -1.0 : 1.0;

    // ζ(s) = e^{Ψ} (ζ⁺ + ∫ span κ₂ e^{−Ψ} ds), Ψ = ∫ 2 span κ₁ ds.
    auto integrate = [&](const Vector<S>& f) {
      Vector<S> out(J);
      for (int j = 0; j < J; ++j) {
        S sum = constant<S>(0.0);
        for (int l = 0; l < J; ++l)
          if (integration(j, l) != 0.0) {
            const S term = S(integration(j, l) * f[l]);
            sum = S(sum + term);
          }
        out[j] = sum;
      }
      return out;
    };
    Vector<S> f(J);
    for (int j = 0; j < J; ++j) f[j] = S(2.0 * S(span * node[static_cast<size_t>(j)].dynamics.kappa1));
    const Vector<S> psi = integrate(f);
    for (int j = 0; j < J; ++j) {
      const S decay = S(exp(S(-psi[j])));
      f[j] = S(S(span * node[static_cast<size_t>(j)].dynamics.kappa2) * decay);
    }
    const Vector<S> accumulated = integrate(f);
    const double min_rate = cl->description().path.min_phase_rate;
    // Where ζ ≤ 0 the step would stop and reverse: the phase-rate rows say so, and the time and cost
    // integrands use a floor so that they stay finite at such iterates.
    const double zeta_floor = std::max(1e-8, 0.125 * std::pow(min_rate * value_of(span), 2));
    Vector<S> zeta(J), rate(J), dtds(J);
    for (int j = 0; j < J; ++j) {
      zeta[j] = S(exp(psi[j]) * S(zeta_plus + accumulated[j]));
      const S floored = value_of(zeta[j]) > zeta_floor ? zeta[j] : constant<S>(zeta_floor);
      rate[j] = S(direction * sqrt(S(2.0 * floored)));
      dtds[j] = S(span / rate[j]);
    }
    const Eigen::RowVectorXd weights = integration.row(J - 1);
    S step_time = constant<S>(0.0), effort = constant<S>(0.0), weighted_effort = constant<S>(0.0);
    std::vector<Vector<S>> u(static_cast<size_t>(J)), lambda(static_cast<size_t>(J));
    for (int j = 0; j < J; ++j) {
      const auto& d = node[static_cast<size_t>(j)].dynamics;
      const S rate2 = S(2.0 * zeta[j]);
      u[static_cast<size_t>(j)].resize(m);
      S u2sum = constant<S>(0.0), weighted = constant<S>(0.0);
      for (int i = 0; i < m; ++i) {
        const S ui = S(d.u0[i] + S(rate2 * d.u2[i]));
        u[static_cast<size_t>(j)][i] = ui;
        const S ui2 = S(ui * ui);
        u2sum = S(u2sum + ui2);
        weighted = S(weighted + S(inverse_limit2[i] * ui2));
      }
      lambda[static_cast<size_t>(j)].resize(d.lambda0.size());
      for (Eigen::Index r = 0; r < d.lambda0.size(); ++r)
        lambda[static_cast<size_t>(j)][r] = S(d.lambda0[r] + S(rate2 * d.lambda2[r]));
      step_time = S(step_time + S(weights[j] * dtds[j]));
      effort = S(effort + S(weights[j] * S(u2sum * dtds[j])));
      weighted_effort = S(weighted_effort + S(weights[j] * S(weighted * dtds[j])));
    }

    // The impact at s_e: x⁻ = (q, θ̇ q'(θ)) → x⁺ (relabelled and re-origined).
    const auto& last = node[static_cast<size_t>(J - 1)];
    const auto& layout = cl->state_layout();
    Vector<S> x_minus(cl->state_dim());
    for (int i = 0; i < cl->state_dim(); ++i) x_minus[i] = constant<S>(0.0);
    for (int k = 0; k < n; ++k) {
      x_minus[k] = last.q[k];
      x_minus[n + k] = S(rate[J - 1] * last.dq[k]);
    }
    const Vector<S> x_plus = reset_of(x_minus, params);
    const Vector<S> q_plus = x_plus.head(n), dq_plus = x_plus.segment(n, n);
    const S rate_plus = dot(structure.phase_gradient, dq_plus);
    const S step_length = x_plus[layout.memory_step_length];

    const OptimisationDescription& design = nlp->description();
    S distance = step_length;
    // As GaitNlp: with the speed constrained, v T replaces ℓ (equal on the feasible set, finite where ℓ → 0).
    if (design.constraints.speed) distance = S(nlp->target_speed() * step_time);
    switch (design.cost.kind) {
      case CostKind::energy_per_distance: cost = S(effort / distance); break;
      case CostKind::torque_squared: cost = weighted_effort; break;
      case CostKind::cost_of_transport:
        cost = S((design.cost.loss_coefficient / scales.weight) * S(effort / distance));
        break;
    }

    rows.resize(num_rows);
    auto group = [&](const std::string& name) -> int {
      for (const auto& g : groups)
        if (g.name == name) return g.offset;
      return -1;
    };
    const auto& plant = cl->plant();
    if (const int o = group("invariance"); o >= 0) {
      const S factor = S(span / S(static_cast<double>(M) * rate_plus));
      for (int i = 0; i < p; ++i) {
        S y = constant<S>(structure.output_offset[i]), ydot = constant<S>(0.0);
        for (int k = 0; k < n; ++k)
          if (structure.output_matrix(i, k) != 0.0) {
            y = S(y + S(structure.output_matrix(i, k) * q_plus[k]));
            ydot = S(ydot + S(structure.output_matrix(i, k) * dq_plus[k]));
          }
        rows[o + i] = S(wv[i] - y);
        rows[o + p + i] = S(S(wv[p + i] - wv[i]) - S(ydot * factor));
      }
      const S theta_at_plus = S(dot(structure.phase_gradient, q_plus) + structure.phase_offset);
      rows[o + 2 * p] = S(theta_plus - theta_at_plus);
    }
    if (const int o = group("impact"); o >= 0) {
      const auto position = plant.point_position(guard_point, last.q);
      rows[o] = S(position[guard_axis] - guard_threshold);
      Vector<S> dq_minus = x_minus.segment(n, n);
      const auto velocity = plant.point_velocity(guard_point, last.q, dq_minus);
      rows[o + 1] = S(static_cast<double>(guard_direction) * velocity[guard_axis]);
    }
    if (const int o = group("periodicity"); o >= 0) rows[o] = S(zeta_plus - S(0.5 * S(rate_plus * rate_plus)));
    if (const int o = group("speed"); o >= 0) rows[o] = S(step_length / step_time);
    if (const int o = group("normal_force"); o >= 0)
      for (int j = 0; j < J; ++j) rows[o + j] = lambda[static_cast<size_t>(j)][normal_row];
    if (const int o = group("friction"); o >= 0) {
      const double mu = cl->description().path.friction_coefficient;
      for (int j = 0; j < J; ++j) {
        const S normal = S(mu * lambda[static_cast<size_t>(j)][normal_row]);
        const S tangential = lambda[static_cast<size_t>(j)][tangential_row];
        rows[o + 2 * j] = S(tangential - normal);
        rows[o + 2 * j + 1] = S(S(-tangential) - normal);
      }
    }
    if (const int o = group("clearance"); o >= 0)
      for (int j = 1; j < J - 1; ++j) {
        const double s = nodes[j];
        const double target = 16.0 * clearance_height * s * s * (1.0 - s) * (1.0 - s);
        rows[o + j - 1] = S(node[static_cast<size_t>(j)].clearance_height - target);
      }
    if (const int o = group("phase_rate"); o >= 0) {
      const S scaled_span = S(min_rate * span);
      const S floor = S(0.5 * S(scaled_span * scaled_span));
      for (int j = 0; j < J; ++j) rows[o + j] = S(zeta[j] - floor);
    }
    if (const int o = group("torque_limits"); o >= 0)
      for (size_t a = 0; a < limited_inputs.size(); ++a)
        for (int j = 0; j < J; ++j)
          rows[o + static_cast<int>(a) * J + j] = u[static_cast<size_t>(j)][limited_inputs[a]];
    if (const int o = group("workspace"); o >= 0) {
      const auto& limits = plant.description().limits;
      for (size_t l = 0; l < limits.size(); ++l)
        for (int j = 0; j < J; ++j) {
          const S value = S(dot(limits[l].coordinate.coefficients, node[static_cast<size_t>(j)].q) + limits[l].coordinate.offset);
          rows[o + static_cast<int>(l) * J + j] = value;
        }
    }
    if (const int o = group("contact_start_force"); o >= 0) rows[o] = lambda[0][normal_row];

    if (report) {
      report->s = nodes;
      report->theta.resize(J);
      report->zeta.resize(J);
      report->kappa1.resize(J);
      report->kappa2.resize(J);
      report->q.resize(n, J);
      report->dq.resize(n, J);
      report->u.resize(m, J);
      report->lambda.resize(lambda[0].size(), J);
      for (int j = 0; j < J; ++j) {
        const auto& nd = node[static_cast<size_t>(j)];
        report->theta[j] = value_of(theta_plus) + nodes[j] * value_of(span);
        report->zeta[j] = value_of(zeta[j]);
        report->kappa1[j] = value_of(nd.dynamics.kappa1);
        report->kappa2[j] = value_of(nd.dynamics.kappa2);
        for (int k = 0; k < n; ++k) {
          report->q(k, j) = value_of(nd.q[k]);
          report->dq(k, j) = value_of(rate[j]) * value_of(nd.dq[k]);
        }
        for (int i = 0; i < m; ++i) report->u(i, j) = value_of(u[static_cast<size_t>(j)][i]);
        for (Eigen::Index r = 0; r < lambda[0].size(); ++r) report->lambda(r, j) = value_of(lambda[static_cast<size_t>(j)][r]);
      }
      Vector<S> dt(J);
      for (int j = 0; j < J; ++j) dt[j] = dtds[j];
      const Vector<S> t = integrate(dt);
      report->time.resize(J);
      for (int j = 0; j < J; ++j) report->time[j] = value_of(t[j]);
      report->step_time = value_of(step_time);
      report->step_length = value_of(step_length);
      report->effort = value_of(effort);
      report->cost = value_of(cost);
      report->x_plus.resize(x_plus.size());
      for (Eigen::Index i = 0; i < x_plus.size(); ++i) report->x_plus[i] = value_of(x_plus[i]);
    }
  }

  Eigen::VectorXd base_q_guess;

  void derivatives(const Eigen::VectorXd& w, Cache& c) const {
    if (num_variables <= hzd::kMaxPlantDirections)
      derivatives_in<SmallGlobalScalar>(w, c);
    else
      derivatives_in<GlobalScalar>(w, c);
  }
  template <class G>
  void derivatives_in(const Eigen::VectorXd& w, Cache& c) const {
    Vector<G> rows;
    G cost;
    compute(w, rows, cost, nullptr, &c.surface);
    c.rows.resize(num_rows);
    c.rows_jacobian.resize(num_rows, num_variables);
    for (int r = 0; r < num_rows; ++r) {
      c.rows[r] = rows[r].value();
      c.rows_jacobian.row(r) = hzd::ad_gradient(rows[r], num_variables).transpose();
    }
    c.cost = cost.value();
    c.cost_gradient = hzd::ad_gradient(cost, num_variables).transpose();
  }

  const Cache& evaluate(const Eigen::VectorXd& w, bool jacobians) const {
    if (cache.has_values && cache.w.size() == w.size() && cache.w == w && (!jacobians || cache.has_jacobians))
      return cache;
    Cache& c = cache;
    // The values at w found the surface's nodes by Newton's method: the derivatives reuse them.
    SurfacePoints surface;
    if (c.has_values && c.ok && c.w.size() == w.size() && c.w == w) surface = std::move(c.surface);
    c = Cache{};
    c.surface = std::move(surface);
    c.w = w;
    c.has_values = true;
    c.has_jacobians = jacobians;
    try {
      if (jacobians) {
        derivatives(w, c);
      } else {
        Vector<double> rows;
        double cost = 0.0;
        compute(w, rows, cost, nullptr, &c.surface);
        c.rows = rows;
        c.cost = cost;
      }
      c.ok = c.rows.allFinite() && std::isfinite(c.cost) &&
             (!jacobians || (c.rows_jacobian.allFinite() && c.cost_gradient.allFinite()));
      if (!c.ok) c.failure = "the step on the zero dynamics is not finite";
    } catch (const Error& error) {
      // A node without a configuration on the surface (Newton failed) or a singular decoupling
      // matrix: no step at this point, which the solvers see as an evaluation failure.
      c.ok = false;
      c.failure = error.what();
    }
    return c;
  }

};

ZeroDynamicsNlp::ZeroDynamicsNlp(std::shared_ptr<const hzd::ClosedLoop> closed_loop, OptimisationDescription description,
                                 double target_speed, const GaitPoint& initial, int intervals)
    : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.cl = closed_loop;
  I.nlp = std::make_unique<GaitNlp>(closed_loop, std::move(description), target_speed, initial);
  const OptimisationDescription& design = I.nlp->description();
  if (intervals < 2) throw ConfigError("zero dynamics: at least 2 Chebyshev intervals are needed");
  I.intervals = intervals;
  const auto& cl = *I.cl;
  const auto& plant = cl.plant();
  const auto& robot = plant.description();
  const std::string what = "the zero-dynamics formulation";

  const auto& phases = I.nlp->phases();
  if (phases.size() != 1)
    throw ConfigError(what + " needs a step of one closed-loop domain; this one has " + std::to_string(phases.size()) +
                      " phases (use the multiple-shooting formulation)");
  const Phase& phase = phases.front();
  I.domain = phase.domain;
  I.hybrid = phase.hybrid_domain;
  I.guard = phase.end_guard;
  const auto& dc = cl.domain_controller(I.domain);
  if (cl.description().kind != "io_linearization")
    throw ConfigError(what + " needs the io_linearization controller (it zeroes y on the surface), not '" +
                      cl.description().kind + "'");
  if (dc.num_subphases() != 1 || !dc.virtual_compliance.empty())
    throw ConfigError(what + ": domain '" + dc.domain + "' has subphases or virtual-compliance inputs");
  if (!robot.springs.empty() || !robot.friction.empty())
    throw ConfigError(what + ": the robot has springs or joint friction, so the inputs are not quadratic in the phase rate");
  const auto& pd = plant.domains()[static_cast<size_t>(I.hybrid)];
  I.n = cl.state_layout().num_coordinates;
  I.structure = cl.constraint_structure(I.hybrid);
  I.p = I.structure.num_outputs();
  I.M = I.structure.degree;
  I.m = static_cast<int>(pd.inputs.size());
  if (I.p != I.m) throw ConfigError(what + ": domain '" + dc.domain + "' has " + std::to_string(I.m) + " inputs for " + std::to_string(I.p) + " outputs");
  if (I.p + 1 + static_cast<int>(pd.constraints.size()) != I.n)
    throw ConfigError(what + " needs one degree of underactuation: outputs + phase + constraints = coordinates");
  I.num_local = 1 + 3 * I.p;
  if (I.num_local > hzd::kMaxPlantDirections) throw ConfigError(what + ": too many outputs");
  if (!design.constraints.domain_fractions.empty() || !design.constraints.end_bounds.empty())
    throw ConfigError(what + " has no domain fractions or end bounds (one domain)");
  I.s_end = design.constraints.phase_end;

  I.constraints = pd.constraints;
  for (size_t r = 0; r < pd.constraints.size(); ++r) {
    const auto& c = pd.constraints[r];
    I.constraint_points.push_back(c.kind == hzd::PlantConstraint::Kind::point ? robot.point_index(c.point) : -1);
    if (c.kind == hzd::PlantConstraint::Kind::point && c.axis == 1 && I.normal_row < 0) I.normal_row = static_cast<int>(r);
    if (c.kind == hzd::PlantConstraint::Kind::point && c.axis == 0 && I.tangential_row < 0) I.tangential_row = static_cast<int>(r);
  }
  const std::string guard_name = phase.end_guard_name;
  const hzd::PlantGuard* plant_guard = nullptr;
  for (const auto& g : pd.guards)
    if (g.name == guard_name) plant_guard = &g;
  if (plant_guard == nullptr || plant_guard->kind != hzd::PlantGuard::Kind::point_position)
    throw ConfigError(what + ": the step must end at a point-position guard ('" + guard_name + "' is not one)");
  I.guard_point = robot.point_index(plant_guard->point);
  I.guard_axis = plant_guard->axis;
  I.guard_direction = plant_guard->direction;
  I.guard_threshold = plant_guard->threshold;

  const auto& layout = cl.parameter_layout();
  I.alpha_offset = layout.block("alpha." + dc.domain).offset;
  I.theta_offset = layout.block("theta." + dc.domain).offset;
  I.num_alpha = I.p * (I.M + 1);
  I.num_variables = I.num_alpha + 3;
  if (I.num_variables > hzd::kMaxLoopDirections)
    throw ConfigError(what + " differentiates on stack vectors of at most " + std::to_string(hzd::kMaxLoopDirections) +
                      " decision variables; this design has " + std::to_string(I.num_variables) + " (" +
                      std::to_string(I.p) + " outputs × Bézier degree " + std::to_string(I.M) +
                      " + 1, and θ⁺, θ⁻, ζ⁺): lower the degree or use the multiple-shooting formulation");
  I.base_p = initial.parameters;
  I.base_q_guess = initial.starts.front().head(I.n);
  I.scales = I.nlp->scales();

  I.nodes = numerics::chebyshev_lobatto_nodes(intervals, I.s_end);
  I.integration = numerics::chebyshev_cumulative_integration(intervals, I.s_end);
  const int J = intervals + 1;
  I.basis.resize(I.M + 1, J);
  I.basis1.resize(I.M + 1, J);
  I.basis2.resize(I.M + 1, J);
  for (int j = 0; j < J; ++j) {
    I.basis.col(j) = control::bernstein_basis(I.M, I.nodes[j]);
    I.basis1.col(j) = control::bernstein_basis_derivative(I.M, I.nodes[j], 1);
    I.basis2.col(j) = control::bernstein_basis_derivative(I.M, I.nodes[j], 2);
  }

  I.input_limit = Eigen::VectorXd::Constant(I.m, opt::infinity);
  I.inverse_limit2 = Eigen::VectorXd::Ones(I.m);
  for (int i = 0; i < I.m; ++i) {
    const auto& actuator = robot.actuators[static_cast<size_t>(pd.inputs[static_cast<size_t>(i)])];
    if (actuator.torque_limit) {
      I.input_limit[i] = *actuator.torque_limit;
      I.inverse_limit2[i] = 1.0 / (*actuator.torque_limit * *actuator.torque_limit);
      I.limited_inputs.push_back(i);
    }
  }

  // Rows, in groups.
  const auto& cs = design.constraints;
  std::vector<double> lower, upper, scaling;
  auto add_group = [&](const std::string& name, int size, double lo, double up, double scale) {
    I.groups.push_back({name, static_cast<int>(lower.size()), size});
    for (int r = 0; r < size; ++r) {
      lower.push_back(lo);
      upper.push_back(up);
      scaling.push_back(scale);
    }
  };
  const double force = I.scales.force, length = I.scales.length, time = I.scales.time;
  add_group("invariance", 2 * I.p + 1, 0.0, 0.0, 1.0);
  add_group("impact", 1, 0.0, 0.0, length);
  // The guard point moves towards the guard at the impact (else the guard would not fire there).
  lower.push_back(1e-3 * length / time);
  upper.push_back(opt::infinity);
  scaling.push_back(length / time);
  I.groups.back().size = 2;
  add_group("periodicity", 1, 0.0, 0.0, 1.0 / (time * time));
  if (cs.speed) add_group("speed", 1, target_speed - cs.speed_tolerance, target_speed + cs.speed_tolerance, 1.0);
  const bool contact = I.normal_row >= 0;
  if (cs.normal_force && contact) add_group("normal_force", J, cl.description().path.min_normal_force, opt::infinity, force);
  if (cs.friction && contact && I.tangential_row >= 0) add_group("friction", 2 * J, -opt::infinity, 0.0, force);
  if (cs.clearance && dc.clearance) {
    I.clearance_point = robot.point_index(dc.clearance->point);
    I.clearance_height = dc.clearance->height;
    add_group("clearance", J - 2, 0.0, opt::infinity, length);
  }
  if (cs.phase_monotone) add_group("phase_rate", J, 0.0, opt::infinity, 1.0 / (time * time));
  if (cs.torque_limits && !I.limited_inputs.empty()) {
    I.groups.push_back({"torque_limits", static_cast<int>(lower.size()), static_cast<int>(I.limited_inputs.size()) * J});
    for (int a : I.limited_inputs)
      for (int j = 0; j < J; ++j) {
        lower.push_back(-I.input_limit[a]);
        upper.push_back(I.input_limit[a]);
        scaling.push_back(I.scales.torque[pd.inputs[static_cast<size_t>(a)]]);
      }
  }
  if (cs.workspace && !robot.limits.empty()) {
    I.groups.push_back({"workspace", static_cast<int>(lower.size()), static_cast<int>(robot.limits.size()) * J});
    for (const auto& limit : robot.limits)
      for (int j = 0; j < J; ++j) {
        lower.push_back(limit.lower);
        upper.push_back(limit.upper);
        scaling.push_back(1.0);
      }
  }
  if (cs.contact_start_force > 0.0 && contact)
    add_group("contact_start_force", 1, cs.contact_start_force * I.scales.weight, opt::infinity, force);
  I.num_rows = static_cast<int>(lower.size());
  I.row_lower = Eigen::Map<const Eigen::VectorXd>(lower.data(), I.num_rows);
  I.row_upper = Eigen::Map<const Eigen::VectorXd>(upper.data(), I.num_rows);
  I.row_scaling = Eigen::Map<const Eigen::VectorXd>(scaling.data(), I.num_rows);

  // Variables: every α, θ⁺ and θ⁻, ζ⁺; bounds and fixed entries from the problem.
  const Eigen::VectorXd w0 = encode(initial);
  Eigen::VectorXd lo = Eigen::VectorXd::Constant(I.num_variables, -opt::infinity);
  Eigen::VectorXd up = Eigen::VectorXd::Constant(I.num_variables, opt::infinity);
  lo[I.num_alpha + 2] = 0.0;
  auto variable_of_parameter = [&](int index) {
    if (index >= I.alpha_offset && index < I.alpha_offset + I.num_alpha) return index - I.alpha_offset;
    if (index >= I.theta_offset && index < I.theta_offset + 2) return I.num_alpha + index - I.theta_offset;
    return -1;
  };
  for (const auto& b : design.variables.bounds)
    if (const int v = variable_of_parameter(b.index); v >= 0) {
      lo[v] = std::max(lo[v], b.lower);
      up[v] = std::min(up[v], b.upper);
    }
  for (int index : design.variables.fixed_indices)
    if (const int v = variable_of_parameter(index); v >= 0) lo[v] = up[v] = w0[v];
  const std::string alpha_set = "alpha." + dc.domain, theta_set = "theta." + dc.domain;
  I.problem.add_variable_set(opt::VariableSet(alpha_set, w0.head(I.num_alpha), lo.head(I.num_alpha), up.head(I.num_alpha)));
  I.problem.add_variable_set(opt::VariableSet(theta_set, w0.segment(I.num_alpha, 2), lo.segment(I.num_alpha, 2),
                                              up.segment(I.num_alpha, 2)));
  I.problem.add_variable_set(opt::VariableSet("zeta_plus", w0.tail(1), lo.tail(1), up.tail(1),
                                              Eigen::VectorXd::Constant(1, 1.0 / (time * time))));
  const std::vector<std::string> sets = {alpha_set, theta_set, "zeta_plus"};
  const Impl& impl = I;
  auto evaluation = [&impl](const Eigen::VectorXd& w, bool jacobians) -> const Impl::Cache& {
    return impl.evaluate(w, jacobians);
  };
  for (const auto& g : I.groups) {
    auto rows = [offset = g.offset, size = g.size](const Impl::Cache& e, Eigen::Ref<Eigen::VectorXd> out) {
      out = e.rows.segment(offset, size);
    };
    auto jacobian = [&impl, offset = g.offset, size = g.size](const Impl::Cache& e, const std::string& variable_set,
                                                              Eigen::Ref<Eigen::VectorXd> values) {
      const auto& span = impl.problem.layout().variable_set(variable_set);
      opt::dense_block(values, size, span.size) = e.rows_jacobian.block(offset, span.offset, size, span.size);
    };
    I.problem.add_constraint_set(std::make_shared<detail::CachedConstraintSet<Impl::Cache>>(
        g.name, I.row_lower.segment(g.offset, g.size), I.row_upper.segment(g.offset, g.size),
        I.row_scaling.segment(g.offset, g.size), sets, evaluation, std::move(rows), std::move(jacobian)));
  }
  auto cost = [](const Impl::Cache& e) { return e.cost; };
  auto gradient = [&impl](const Impl::Cache& e, const std::string& variable_set, Eigen::Ref<Eigen::VectorXd> out) {
    const auto& span = impl.problem.layout().variable_set(variable_set);
    out = e.cost_gradient.segment(span.offset, span.size).transpose();
  };
  I.problem.add_cost_term(std::make_shared<detail::CachedCostTerm<Impl::Cache>>(
      to_string(design.cost.kind), I.nlp->cost_weight(), sets, evaluation, std::move(cost), std::move(gradient)));
}

ZeroDynamicsNlp::~ZeroDynamicsNlp() = default;

const opt::Problem& ZeroDynamicsNlp::problem() const { return impl_->problem; }
const GaitNlp& ZeroDynamicsNlp::nlp() const { return *impl_->nlp; }
int ZeroDynamicsNlp::intervals() const { return impl_->intervals; }
double ZeroDynamicsNlp::cost_weight() const { return impl_->nlp->cost_weight(); }

Eigen::VectorXd ZeroDynamicsNlp::encode(const GaitPoint& gait) const {
  const Impl& I = *impl_;
  if (gait.parameters.size() != I.base_p.size() || gait.starts.empty() || gait.starts.front().size() != 2 * I.n)
    throw ConfigError("zero dynamics: the gait has the wrong shape for this closed loop");
  Eigen::VectorXd w(I.num_variables);
  w.head(I.num_alpha) = gait.parameters.segment(I.alpha_offset, I.num_alpha);
  w.segment(I.num_alpha, 2) = gait.parameters.segment(I.theta_offset, 2);
  const double rate = I.structure.phase_gradient.dot(gait.starts.front().tail(I.n));
  w[I.num_alpha + 2] = 0.5 * rate * rate;
  return w;
}

GaitPoint ZeroDynamicsNlp::decode(const Eigen::VectorXd& w) const {
  const Impl& I = *impl_;
  GaitPoint gait;
  gait.parameters = I.parameters_of(w);
  ZeroDynamicsStep s = step(w);
  if (!s.ok) throw DataError("zero dynamics: no step at this point: " + s.failure);
  gait.starts = {s.x_plus.head(2 * I.n)};
  return gait;
}

ZeroDynamicsStep ZeroDynamicsNlp::step(const Eigen::VectorXd& w) const {
  ZeroDynamicsStep out;
  try {
    Vector<double> rows;
    double cost = 0.0;
    impl_->compute(w, rows, cost, &out);
    out.ok = true;
  } catch (const Error& error) {
    out.ok = false;
    out.failure = error.what();
  }
  return out;
}

double ZeroDynamicsNlp::cost(const Eigen::VectorXd& w) const {
  const auto& e = impl_->evaluate(w, false);
  return e.ok ? e.cost : kNaN;
}

}  // namespace gait::gaitopt
