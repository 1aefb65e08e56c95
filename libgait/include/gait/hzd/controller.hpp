#pragma once
/// Feedback controllers for the virtual-constraint outputs (seed 001 eq. 81; SPEC §3, §8).
///
/// With the robot's constrained dynamics affine in the input, q̈ = a(x) + A(x) u, and the
/// virtual-compliance inputs u_vc fixed by the state, the outputs obey
///   ÿ = L_f² h + L_g L_f h · u_out,
///   L_f² h  = J_y (a + A_vc u_vc) + v      (drift, p)
///   L_g L_f h = J_y A_out                  (decoupling matrix, p × p)
/// (gait/hzd/virtual_constraints.hpp for J_y and v). A Controller maps this to the p inputs that
/// the outputs drive. Every controller is available for double and for ADScalar, so that the
/// closed loop's flow Jacobians are exact.
#include <Eigen/Dense>

#include <memory>
#include <string>
#include <vector>

#include "gait/hzd/autodiff.hpp"
#include "gait/hzd/virtual_constraints.hpp"

namespace gait::hzd {

template <class S>
struct OutputDynamics {
  Vector<S> y;            ///< p
  Vector<S> y_dot;        ///< p
  Vector<S> drift;        ///< L_f² h, p
  Matrix<S> decoupling;   ///< L_g L_f h, p × p
};

/// Feedback gains shared by the controllers: ε > 0 (s), K_P ≥ 0, K_D ≥ 0 (zero gains are allowed:
/// they switch the feedback off, e.g. to show that the open-loop orbit falls).
struct ControllerGains {
  double epsilon = 0.1;
  double kp = 1.0;
  double kd = 2.0;
};

/// One feedback law u_out = κ(y, ẏ, L_f² h, L_g L_f h). Implementations are immutable.
class Controller {
 public:
  virtual ~Controller() = default;
  /// The name under which controller_kinds() lists it.
  virtual std::string name() const = 0;
  /// u_out (p). Never throws: a singular decoupling matrix yields non-finite inputs, which the
  /// simulator reports as an integrator failure.
  virtual void output_inputs(const OutputDynamics<double>& dynamics, Vector<double>& u_out) const = 0;
  virtual void output_inputs(const OutputDynamics<ADScalar>& dynamics, Vector<ADScalar>& u_out) const = 0;
  virtual void output_inputs(const OutputDynamics<ADLoopScalar>& dynamics, Vector<ADLoopScalar>& u_out) const = 0;
  /// Whether the closed-loop outputs satisfy ÿ + K_D ẏ/ε + K_P y/ε² = 0 exactly (input–output
  /// linearisation) rather than up to the uncancelled drift.
  virtual bool cancels_drift() const = 0;
};

/// Names of every controller make_controller() builds: "io_linearization", "pd".
///  - io_linearization (eq. 81): u_out = −(L_g L_f h)⁻¹ (L_f² h + K_P y/ε² + K_D ẏ/ε), which is
///    u*(x) − (L_g L_f h)⁻¹ (K_P y/ε² + K_D ẏ/ε) with u* the zero-dynamics input (eq. 57, 70).
///  - pd: u_out = −(L_g L_f h)⁻¹ (K_P y/ε² + K_D ẏ/ε): a PD law on the outputs, mapped to the
///    inputs by the decoupling matrix but without the drift cancellation u*; the outputs then
///    obey ÿ + K_D ẏ/ε + K_P y/ε² = L_f² h and settle at an offset of order ε² L_f² h / K_P.
std::vector<std::string> controller_kinds();

/// Builds a controller by name. Throws gait::ConfigError for an unknown name (listing the known
/// ones), ε ≤ 0, negative or non-finite gains.
std::unique_ptr<Controller> make_controller(const std::string& kind, const ControllerGains& gains);

}  // namespace gait::hzd
