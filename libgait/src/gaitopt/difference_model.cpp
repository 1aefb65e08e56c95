#include "difference_model.hpp"

#include <cmath>

namespace gait::gaitopt::detail {

DifferenceModel::DifferenceModel(const hzd::ClosedLoop& closed_loop, double relative_step)
    : cl_(closed_loop), step_(relative_step) {
  const auto& st = cl_.state_layout();
  for (int i = 0; i < st.num_coordinates; ++i) {
    flow_state_columns_.push_back(st.q_offset + i);
    flow_state_columns_.push_back(st.dq_offset + i);
  }
  // The correction memory enters the flow only through the correction polynomials.
  if (cl_.correction_polynomials())
    for (int i = 0; i < st.num_memory; ++i) flow_state_columns_.push_back(st.memory_offset + i);
}

void DifferenceModel::flow_jacobians(int d, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                     Eigen::MatrixXd& dfdx, Eigen::MatrixXd& dfdp) const {
  const int N = cl_.state_dim();
  dfdx.setZero(N, N);
  dfdp.setZero(N, cl_.param_dim());
  Eigen::VectorXd xs = x, ps = p, fp(N), fm(N);
  for (int j : flow_state_columns_) {
    const double h = step(x[j]);
    xs[j] = x[j] + h;
    cl_.flow(d, t, xs, p, fp);
    xs[j] = x[j] - h;
    cl_.flow(d, t, xs, p, fm);
    xs[j] = x[j];
    dfdx.col(j) = (fp - fm) / (2.0 * h);
  }
  for (int j : cl_.active_parameters(d)) {
    const double h = step(p[j]);
    ps[j] = p[j] + h;
    cl_.flow(d, t, x, ps, fp);
    ps[j] = p[j] - h;
    cl_.flow(d, t, x, ps, fm);
    ps[j] = p[j];
    dfdp.col(j) = (fp - fm) / (2.0 * h);
  }
}

void DifferenceModel::guard_gradients(int d, int g, double t, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                      Eigen::RowVectorXd& dgdx, Eigen::RowVectorXd& dgdp) const {
  const int G = cl_.num_guards(d);
  dgdx.setZero(cl_.state_dim());
  dgdp.setZero(cl_.param_dim());
  Eigen::VectorXd xs = x, ps = p, gp(G), gm(G);
  for (Eigen::Index j = 0; j < x.size(); ++j) {
    const double h = step(x[j]);
    xs[j] = x[j] + h;
    cl_.guards(d, t, xs, p, gp);
    xs[j] = x[j] - h;
    cl_.guards(d, t, xs, p, gm);
    xs[j] = x[j];
    dgdx[j] = (gp[g] - gm[g]) / (2.0 * h);
  }
  for (Eigen::Index j = 0; j < p.size(); ++j) {
    const double h = step(p[j]);
    ps[j] = p[j] + h;
    cl_.guards(d, t, x, ps, gp);
    ps[j] = p[j] - h;
    cl_.guards(d, t, x, ps, gm);
    ps[j] = p[j];
    dgdp[j] = (gp[g] - gm[g]) / (2.0 * h);
  }
}

void DifferenceModel::reset_jacobians(int d, int g, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                                      Eigen::MatrixXd& dx_plus_dx, Eigen::MatrixXd& dx_plus_dp) const {
  const int N = cl_.state_dim();
  dx_plus_dx.setZero(N, N);
  dx_plus_dp.setZero(N, cl_.param_dim());
  Eigen::VectorXd xs = x, ps = p, rp(N), rm(N);
  for (int j = 0; j < N; ++j) {
    const double h = step(x[j]);
    xs[j] = x[j] + h;
    cl_.reset(d, g, xs, p, rp);
    xs[j] = x[j] - h;
    cl_.reset(d, g, xs, p, rm);
    xs[j] = x[j];
    dx_plus_dx.col(j) = (rp - rm) / (2.0 * h);
  }
  for (Eigen::Index j = 0; j < p.size(); ++j) {
    const double h = step(p[j]);
    ps[j] = p[j] + h;
    cl_.reset(d, g, x, ps, rp);
    ps[j] = p[j] - h;
    cl_.reset(d, g, x, ps, rm);
    ps[j] = p[j];
    dx_plus_dp.col(j) = (rp - rm) / (2.0 * h);
  }
}

}  // namespace gait::gaitopt::detail
