#include "gait/hzd/controller.hpp"

#include <cmath>

#include "gait/errors.hpp"
#include "gait/numerics/small_linear_solve.hpp"

namespace gait::hzd {
namespace {

/// The output-space acceleration command w = −(K_P y/ε² + K_D ẏ/ε) (+ −L_f² h when cancelling).
template <class S>
Vector<S> acceleration_command(const OutputDynamics<S>& d, const ControllerGains& g, bool cancel_drift) {
  const double kp = g.kp / (g.epsilon * g.epsilon);
  const double kd = g.kd / g.epsilon;
  Vector<S> w(d.y.size());
  for (Eigen::Index i = 0; i < d.y.size(); ++i) {
    const S a = S(kp * d.y[i]);
    const S b = S(kd * d.y_dot[i]);
    S sum = S(a + b);
    if (cancel_drift) sum = S(sum + d.drift[i]);
    w[i] = S(-sum);
  }
  return w;
}

class DecoupledController final : public Controller {
 public:
  DecoupledController(std::string name, const ControllerGains& gains, bool cancel_drift)
      : name_(std::move(name)), gains_(gains), cancel_drift_(cancel_drift) {}

  std::string name() const override { return name_; }
  bool cancels_drift() const override { return cancel_drift_; }
  void output_inputs(const OutputDynamics<double>& d, Vector<double>& u) const override { compute(d, u); }
  void output_inputs(const OutputDynamics<ADScalar>& d, Vector<ADScalar>& u) const override { compute(d, u); }
  void output_inputs(const OutputDynamics<ADLoopScalar>& d, Vector<ADLoopScalar>& u) const override { compute(d, u); }

 private:
  template <class S>
  void compute(const OutputDynamics<S>& d, Vector<S>& u) const {
    u = numerics::solve_small_system<S>(d.decoupling, acceleration_command(d, gains_, cancel_drift_));
  }

  std::string name_;
  ControllerGains gains_;
  bool cancel_drift_;
};

}  // namespace

std::vector<std::string> controller_kinds() { return {"io_linearization", "pd"}; }

std::unique_ptr<Controller> make_controller(const std::string& kind, const ControllerGains& gains) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(gains.epsilon) || !non_negative(gains.kp) || !non_negative(gains.kd))
    throw ConfigError("controller gains must be finite with epsilon > 0, kp >= 0, kd >= 0: epsilon = " + std::to_string(gains.epsilon) +
                      ", kp = " + std::to_string(gains.kp) + ", kd = " + std::to_string(gains.kd));
  if (kind == "io_linearization") return std::make_unique<DecoupledController>(kind, gains, true);
  if (kind == "pd") return std::make_unique<DecoupledController>(kind, gains, false);
  std::string known;
  for (const auto& k : controller_kinds()) known += (known.empty() ? "" : ", ") + k;
  throw ConfigError("unknown controller '" + kind + "' (known: " + known + ")");
}

}  // namespace gait::hzd
