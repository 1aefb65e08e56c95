#pragma once
// Checks shared by the stability-pipeline tests (test_analysis_*.cpp). Each one is an independent
// formula written here, not a call into the code under test: central differences of the map's
// value, the textbook DARE, the Riccati difference equation, eigenvalues by Eigen.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <string>

#include "gait/analysis/poincare_map.hpp"

namespace gait::analysis::testing {

inline std::string problem(const std::string& name) { return std::string(GAIT_SOURCE_DIR) + "/problems/" + name; }

/// max |S − F| / max |F|.
inline double relative_difference_of(const Eigen::MatrixXd& S, const Eigen::MatrixXd& F) {
  return (S - F).cwiseAbs().maxCoeff() / F.cwiseAbs().maxCoeff();
}

/// ∂P/∂z by central differences of P's value (the map only, no sensitivities), step h_k =
/// relative·max(1, |z_k|): the map's value carries integration noise of about rel_tol, so the step
/// is far above √ε.
inline Eigen::MatrixXd central_differences(PoincareMap& map, const Eigen::VectorXd& z, double relative) {
  const Eigen::Index N = z.size();
  Eigen::MatrixXd F(N, N);
  for (Eigen::Index k = 0; k < N; ++k) {
    const double h = relative * std::max(1.0, std::abs(z[k]));
    Eigen::VectorXd plus = z, minus = z;
    plus[k] += h;
    minus[k] -= h;
    const PoincareStep p = map.step(plus), m = map.step(minus);
    EXPECT_TRUE(p.returned && m.returned) << "perturbed step " << k << " did not return";
    F.col(k) = (p.z_next - m.z_next) / (2.0 * h);
  }
  return F;
}

/// The DARE's right-hand side minus P, for u = K x with K = −(R + BᵀPB)⁻¹BᵀPA.
inline Eigen::MatrixXd dare_defect(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                                   const Eigen::MatrixXd& R, const Eigen::MatrixXd& P) {
  const Eigen::MatrixXd S = R + B.transpose() * P * B;
  return A.transpose() * P * A - A.transpose() * P * B * S.ldlt().solve(B.transpose() * P * A) + Q - P;
}

/// P from P₀ = 0 by P_{k+1} = AᵀP_kA − AᵀP_kB(R + BᵀP_kB)⁻¹BᵀP_kA + Q until the change stops.
inline Eigen::MatrixXd riccati_by_iteration(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                            const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                                            int max_steps = 100000) {
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(A.rows(), A.cols());
  for (int k = 0; k < max_steps; ++k) {
    const Eigen::MatrixXd next = dare_defect(A, B, Q, R, P) + P;
    const double change = (next - P).cwiseAbs().maxCoeff();
    P = 0.5 * (next + next.transpose());
    if (change <= 1e-15 * std::max(1.0, P.cwiseAbs().maxCoeff())) break;
  }
  return P;
}

inline Eigen::MatrixXd lqr_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& R,
                                const Eigen::MatrixXd& P) {
  return -(R + B.transpose() * P * B).ldlt().solve(B.transpose() * P * A);
}

inline double spectral_radius(const Eigen::MatrixXd& M) {
  return M.eigenvalues().cwiseAbs().maxCoeff();
}

}  // namespace gait::analysis::testing
