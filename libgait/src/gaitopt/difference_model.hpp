#pragma once
// Internal: the closed loop with its flow, guard and reset Jacobians replaced by central
// differences of its flow, guards and reset (ModelJacobians::central_difference). Every other
// method is the closed loop's. Only the columns that can be non-zero are differenced: for the
// flow, q, q̇ (and the correction memory when correction polynomials are on) and the domain's
// active parameters; guards and resets get every column (they run once per event).
#include <Eigen/Dense>

#include <vector>

#include "gait/hzd/closed_loop.hpp"
#include "gait/sim/hybrid_system.hpp"

namespace gait::gaitopt::detail {

class DifferenceModel final : public sim::HybridSystem {
 public:
  DifferenceModel(const hzd::ClosedLoop& closed_loop, double relative_step);

  int state_dim() const override { return cl_.state_dim(); }
  int param_dim() const override { return cl_.param_dim(); }
  int num_domains() const override { return cl_.num_domains(); }
  std::string domain_name(int d) const override { return cl_.domain_name(d); }
  void flow(int d, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p, Eigen::VectorXd& xdot) const override {
    cl_.flow(d, t, x, p, xdot);
  }
  void flow_jacobians(int d, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p, Eigen::MatrixXd& dfdx,
                      Eigen::MatrixXd& dfdp) const override;
  int num_guards(int d) const override { return cl_.num_guards(d); }
  std::string guard_name(int d, int g) const override { return cl_.guard_name(d, g); }
  void guards(int d, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p, Eigen::VectorXd& g) const override {
    cl_.guards(d, t, x, p, g);
  }
  void guard_gradients(int d, int g, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                       Eigen::RowVectorXd& dgdx, Eigen::RowVectorXd& dgdp) const override;
  int guard_direction(int d, int g) const override { return cl_.guard_direction(d, g); }
  sim::Transition transition(int d, int g) const override { return cl_.transition(d, g); }
  void reset(int d, int g, const Eigen::VectorXd& x, const Eigen::VectorXd& p, Eigen::VectorXd& x_plus) const override {
    cl_.reset(d, g, x, p, x_plus);
  }
  void reset_jacobians(int d, int g, const Eigen::VectorXd& x, const Eigen::VectorXd& p, Eigen::MatrixXd& dx_plus_dx,
                       Eigen::MatrixXd& dx_plus_dp) const override;
  std::vector<std::string> output_names(int d) const override { return cl_.output_names(d); }
  void outputs(int d, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p, Eigen::VectorXd& y) const override {
    cl_.outputs(d, t, x, p, y);
  }

 private:
  double step(double value) const { return step_ * std::max(1.0, std::abs(value)); }

  const hzd::ClosedLoop& cl_;
  double step_;
  std::vector<int> flow_state_columns_;
};

}  // namespace gait::gaitopt::detail
