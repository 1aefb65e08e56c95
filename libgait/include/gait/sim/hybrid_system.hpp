#pragma once
/// The model of a hybrid dynamical system, as the simulator sees it: a fixed state dimension n,
/// a parameter vector p of dimension np, a finite set of domains, each with a flow
///   xdot = f_d(t, x, p)
/// and guards g_{d,i}(t, x, p) whose zero crossing (in the guard's direction) triggers the
/// transition (d, i) -> either a next domain with the reset x+ = Delta_{d,i}(x-, p), or a terminal
/// outcome (for example a fall) that ends the simulation.
///
/// The interface knows nothing about robots: a closed-loop walking or running model implements it
/// (one domain per phase or subphase; a subphase switch is a guard with the identity reset).
///
/// Output arguments are passed pre-sized by the simulator (xdot: n, dfdx: n x n, dfdp: n x np,
/// g: num_guards(domain), dgdx: 1 x n, dgdp: 1 x np, x_plus: n, dx_plus_dx: n x n,
/// dx_plus_dp: n x np, y: output_names(domain).size()); implementations fill every entry and do
/// not resize them. Implementations may throw; the simulator rethrows after CVODES returns.
#include <Eigen/Dense>

#include <string>
#include <utility>
#include <vector>

namespace gait::sim {

/// What happens when a guard fires: go on in another (or the same) domain after the reset map, or
/// stop with a terminal outcome such as a fall. A terminal outcome is a simulation result, never an
/// exception.
struct Transition {
  enum class Kind { next_domain, terminal };

  Kind kind = Kind::next_domain;
  int next_domain = -1;  ///< valid when kind == next_domain
  std::string reason;    ///< why the simulation ends, when kind == terminal (e.g. "fall: hip below 0.3 m")

  static Transition to(int domain) { return {Kind::next_domain, domain, {}}; }
  static Transition terminal(std::string why) { return {Kind::terminal, -1, std::move(why)}; }
  bool is_terminal() const { return kind == Kind::terminal; }
};

/// Direction in which a guard must cross zero to fire.
enum GuardDirection : int { falling = -1, either = 0, rising = 1 };

/// Abstract hybrid system. All methods are const: the model is immutable; the simulator keeps
/// every workspace.
class HybridSystem {
 public:
  virtual ~HybridSystem() = default;

  /// n >= 1, the same in every domain.
  virtual int state_dim() const = 0;
  /// np >= 0.
  virtual int param_dim() const = 0;
  /// Domains are numbered 0 .. num_domains() - 1.
  virtual int num_domains() const = 0;
  virtual std::string domain_name(int domain) const { return "domain " + std::to_string(domain); }

  /// xdot = f_domain(t, x, p), xdot of size n.
  virtual void flow(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                    Eigen::VectorXd& xdot) const = 0;
  /// dfdx = df/dx (n x n) and dfdp = df/dp (n x np) at (t, x, p). Exact sensitivities and the
  /// implicit (BDF/Adams Newton) solver rely on these being correct; check them with
  /// finite_difference_flow_jacobians().
  virtual void flow_jacobians(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                              Eigen::MatrixXd& dfdx, Eigen::MatrixXd& dfdp) const = 0;

  /// Number of guards active in the domain (may be 0: the domain then ends only by time).
  virtual int num_guards(int domain) const = 0;
  virtual std::string guard_name(int domain, int guard) const {
    return "guard " + std::to_string(guard) + " of " + domain_name(domain);
  }
  /// g_i(t, x, p) for every guard of the domain, g of size num_guards(domain).
  virtual void guards(int domain, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                      Eigen::VectorXd& g) const = 0;
  /// Gradient of one guard: dgdx = dg/dx (1 x n), dgdp = dg/dp (1 x np).
  virtual void guard_gradients(int domain, int guard, double t, const Eigen::VectorXd& x,
                               const Eigen::VectorXd& p, Eigen::RowVectorXd& dgdx,
                               Eigen::RowVectorXd& dgdp) const = 0;
  /// Explicit time dependence dg/dt of a guard (0 for the usual autonomous guards). It enters the
  /// event-time derivative dtau/dz = -(dg/dx S + dg/dz) / (dg/dx f + dg/dt).
  virtual double guard_time_partial(int /*domain*/, int /*guard*/, double /*t*/, const Eigen::VectorXd& /*x*/,
                                    const Eigen::VectorXd& /*p*/) const {
    return 0.0;
  }
  /// GuardDirection::falling (fires when g goes from + to -), rising, or either.
  virtual int guard_direction(int domain, int guard) const = 0;

  /// Where guard (domain, guard) leads.
  virtual Transition transition(int domain, int guard) const = 0;
  /// x_plus = Delta_{domain,guard}(x_minus, p), size n. Not called for terminal transitions.
  virtual void reset(int domain, int guard, const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                     Eigen::VectorXd& x_plus) const = 0;
  /// dx_plus_dx = dDelta/dx- (n x n), dx_plus_dp = dDelta/dp (n x np).
  virtual void reset_jacobians(int domain, int guard, const Eigen::VectorXd& x_minus,
                               const Eigen::VectorXd& p, Eigen::MatrixXd& dx_plus_dx,
                               Eigen::MatrixXd& dx_plus_dp) const = 0;

  /// Names of the scalar output channels recorded along trajectories of this domain (inputs u,
  /// ground force, virtual-constraint outputs y, ...). Default: none.
  virtual std::vector<std::string> output_names(int /*domain*/) const { return {}; }
  /// Values of those channels at (t, x, p), y of size output_names(domain).size().
  virtual void outputs(int /*domain*/, double /*t*/, const Eigen::VectorXd& /*x*/, const Eigen::VectorXd& /*p*/,
                       Eigen::VectorXd& /*y*/) const {}
};

/// Central-difference twins of the model derivatives, for checking an implementation
/// (gait::numerics::central_difference_jacobian; step relative_step * max(1, |x_k|)).
struct FlowJacobians {
  Eigen::MatrixXd dfdx;  ///< n x n
  Eigen::MatrixXd dfdp;  ///< n x np
};
FlowJacobians finite_difference_flow_jacobians(const HybridSystem& system, int domain, double t,
                                               const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                               double relative_step = 1e-6);

struct GuardGradients {
  Eigen::RowVectorXd dgdx;  ///< 1 x n
  Eigen::RowVectorXd dgdp;  ///< 1 x np
  double dgdt = 0.0;
};
GuardGradients finite_difference_guard_gradients(const HybridSystem& system, int domain, int guard, double t,
                                                 const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                                 double relative_step = 1e-6);

struct ResetJacobians {
  Eigen::MatrixXd dx_plus_dx;  ///< n x n
  Eigen::MatrixXd dx_plus_dp;  ///< n x np
};
ResetJacobians finite_difference_reset_jacobians(const HybridSystem& system, int domain, int guard,
                                                 const Eigen::VectorXd& x_minus, const Eigen::VectorXd& p,
                                                 double relative_step = 1e-6);

}  // namespace gait::sim
