#include "gait/stability/riccati.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "gait/errors.hpp"
#include "gait/stability/eigen_report.hpp"

namespace gait::stability {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;

std::string shape(const MatrixXd& m) { return std::to_string(m.rows()) + " x " + std::to_string(m.cols()); }

void symmetrize(MatrixXd& m) { m = 0.5 * (m + m.transpose()).eval(); }

// A zero-size N means "no cross term".
MatrixXd cross_term_or_zero(const MatrixXd& N, Index n, Index m) {
  return N.size() == 0 ? MatrixXd::Zero(n, m) : N;
}

void check_shapes(const char* who, const MatrixXd& A, const MatrixXd& B, const MatrixXd& Q, const MatrixXd& R,
                  const MatrixXd& N) {
  const Index n = A.rows(), m = B.cols();
  std::string problem;
  if (A.cols() != n || n == 0) problem = "A must be square and non-empty, got " + shape(A);
  else if (B.rows() != n || m == 0) problem = "B must be " + std::to_string(n) + " x m with m >= 1, got " + shape(B);
  else if (Q.rows() != n || Q.cols() != n) problem = "Q must be " + std::to_string(n) + " x " + std::to_string(n) + ", got " + shape(Q);
  else if (R.rows() != m || R.cols() != m) problem = "R must be " + std::to_string(m) + " x " + std::to_string(m) + ", got " + shape(R);
  else if (N.size() != 0 && (N.rows() != n || N.cols() != m))
    problem = "N must be empty or " + std::to_string(n) + " x " + std::to_string(m) + ", got " + shape(N);
  if (!problem.empty()) throw std::invalid_argument(std::string(who) + ": " + problem);
  if (!A.allFinite() || !B.allFinite() || !Q.allFinite() || !R.allFinite() || !N.allFinite())
    throw std::invalid_argument(std::string(who) + ": a matrix has a non-finite entry");
}

std::string format(const std::complex<double>& z) {
  std::ostringstream out;
  out.precision(6);
  out << z.real() << (z.imag() < 0 ? " - " : " + ") << std::abs(z.imag()) << "i (|lambda| = " << std::abs(z) << ")";
  return out.str();
}

// Q = CᵀC with C the symmetric square root (negative round-off eigenvalues clipped).
MatrixXd symmetric_square_root(const MatrixXd& Q) {
  Eigen::SelfAdjointEigenSolver<MatrixXd> es(Q);
  const Eigen::VectorXd root = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return root.asDiagonal() * es.eigenvectors().transpose();
}

// The first eigenvalue λ of A with |λ| ≥ 1 − margin at which the PBH matrix, [A − λI, W] when
// `columns`, else [A − λI; W], loses rank. Both blocks are scaled to unit norm so that the rank
// tolerance is relative.
std::optional<std::complex<double>> first_rank_deficient_mode(const MatrixXd& A, const MatrixXd& W, bool columns,
                                                              double rank_tolerance, double margin) {
  const Index n = A.rows();
  Eigen::EigenSolver<MatrixXd> es(A, false);
  const double w_norm = W.norm();
  for (Index k = 0; k < n; ++k) {
    const std::complex<double> lambda = es.eigenvalues()[k];
    if (std::abs(lambda) < 1.0 - margin) continue;
    if (w_norm == 0.0) return lambda;
    const double a_scale = std::max({A.norm(), std::abs(lambda), std::numeric_limits<double>::min()});
    const Eigen::MatrixXcd shifted =
        (A.cast<std::complex<double>>() - lambda * Eigen::MatrixXcd::Identity(n, n)) / a_scale;
    const Eigen::MatrixXcd w = W.cast<std::complex<double>>() / w_norm;
    Eigen::MatrixXcd pbh = columns ? Eigen::MatrixXcd(n, n + W.cols()) : Eigen::MatrixXcd(n + W.rows(), n);
    pbh << shifted, w;  // the comma initialiser places w beside (columns) or below (rows) shifted
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(pbh);
    if (svd.singularValues()[n - 1] <= rank_tolerance) return lambda;
  }
  return std::nullopt;
}

// Everything both solvers need, validated once.
struct Prepared {
  MatrixXd A, B, Q, R, N;  // N filled with zeros when absent; Q, R symmetrised
  MatrixXd A_bar, G, H;    // A − BR⁻¹Nᵀ, BR⁻¹Bᵀ, Q − NR⁻¹Nᵀ
};

Prepared prepare(const char* who, const MatrixXd& A, const MatrixXd& B, const MatrixXd& Q, const MatrixXd& R,
                 const MatrixXd& N_in) {
  check_shapes(who, A, B, Q, R, N_in);
  Prepared p;
  p.A = A;
  p.B = B;
  p.Q = Q;
  p.R = R;
  p.N = cross_term_or_zero(N_in, A.rows(), B.cols());
  const auto asymmetric = [](const MatrixXd& M) {
    return (M - M.transpose()).norm() > 1e-10 * std::max(M.norm(), std::numeric_limits<double>::min());
  };
  if (asymmetric(p.Q)) throw ConfigError(std::string(who) + ": the state weight Q is not symmetric");
  if (asymmetric(p.R)) throw ConfigError(std::string(who) + ": the input weight R is not symmetric");
  symmetrize(p.Q);
  symmetrize(p.R);
  const Eigen::LLT<MatrixXd> r_llt(p.R);
  if (r_llt.info() != Eigen::Success)
    throw ConfigError(std::string(who) + ": the input weight R is not positive definite");
  const MatrixXd r_inv_nt = r_llt.solve(p.N.transpose());
  p.A_bar = p.A - p.B * r_inv_nt;
  p.H = p.Q - p.N * r_inv_nt;
  symmetrize(p.H);
  p.G = p.B * r_llt.solve(p.B.transpose());
  symmetrize(p.G);

  const double h_min = Eigen::SelfAdjointEigenSolver<MatrixXd>(p.H, Eigen::EigenvaluesOnly).eigenvalues().minCoeff();
  if (h_min < -1e-10 * std::max(p.Q.norm(), (p.N * r_inv_nt).norm())) {
    std::ostringstream msg;
    msg << who << ": the cost [Q N; N' R] is not positive semidefinite (Q - N R^-1 N' has eigenvalue " << h_min << ")";
    throw ConfigError(msg.str());
  }
  return p;
}

// Names the reason a solver failed when it is one of the standing assumptions: an unstable
// mode no input reaches, or one the cost does not see. PBH tests cost an SVD per unstable
// mode, so they run only after a failure (a successful result is verified directly).
void diagnose(const char* who, const Prepared& p, const DareOptions& options) {
  if (auto mode = first_rank_deficient_mode(p.A_bar, p.B, true, options.rank_tolerance, options.unit_circle_margin))
    throw ConfigError(std::string(who) + ": (A, B) is not stabilisable: the mode at lambda = " + format(*mode) +
                      " is not asymptotically stable and no input reaches it");
  if (auto mode = first_rank_deficient_mode(p.A_bar, symmetric_square_root(p.H), false, options.rank_tolerance,
                                            options.unit_circle_margin))
    throw ConfigError(std::string(who) + ": the cost does not detect the mode at lambda = " + format(*mode) +
                      " of A (not asymptotically stable and unweighted by Q - N R^-1 N'), so there is no "
                      "stabilising solution to compute; weight that mode in Q");
}

// Runs a solver; on failure, a violated assumption is reported as such (ConfigError), any other
// failure is passed on.
template <typename Solve>
DareSolution run_diagnosed(const char* who, const Prepared& p, const DareOptions& options, Solve&& solve) {
  try {
    return solve();
  } catch (const Error& e) {
    if (e.code() != ExitCode::failure) throw;
    diagnose(who, p, options);
    throw;
  }
}

DareSolution finish(const char* who, const Prepared& p, MatrixXd P, int iterations) {
  if (!P.allFinite()) throw Error(ExitCode::failure, std::string(who) + ": the iteration produced a non-finite P");
  symmetrize(P);
  DareSolution s;
  s.P = std::move(P);
  s.K = lqr_gain(p.A, p.B, p.R, p.N, s.P);
  s.closed_loop_eigenvalues = sorted_eigenvalues(p.A + p.B * s.K);
  s.closed_loop_spectral_radius = std::abs(s.closed_loop_eigenvalues.front());
  s.relative_residual = dare_relative_residual(p.A, p.B, p.Q, p.R, p.N, s.P);
  s.iterations = iterations;
  if (!(s.closed_loop_spectral_radius < 1.0)) {
    std::ostringstream msg;
    msg << who << ": the computed P does not stabilise (spectral radius of A + BK = " << s.closed_loop_spectral_radius
        << "); the pencil probably has eigenvalues on the unit circle";
    throw Error(ExitCode::failure, msg.str());
  }
  return s;
}

double relative_change(const MatrixXd& next, const MatrixXd& previous) {
  return (next - previous).norm() / std::max(next.norm(), std::numeric_limits<double>::min());
}

// The DARE defect D(P) = AᵀPA − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q − P.
MatrixXd dare_defect(const Prepared& p, const MatrixXd& P) {
  const MatrixXd S = p.R + p.B.transpose() * P * p.B;
  const MatrixXd M = p.B.transpose() * P * p.A + p.N.transpose();
  MatrixXd defect = p.A.transpose() * P * p.A - M.transpose() * S.ldlt().solve(M) + p.Q - P;
  symmetrize(defect);
  return defect;
}

// X = A_clᵀ X A_cl + W by Smith's doubling, X = Σ_j (A_clᵀ)^j W A_cl^j, for ρ(A_cl) < 1.
MatrixXd solve_stein(const MatrixXd& closed_loop, const MatrixXd& W) {
  MatrixXd X = W, power = closed_loop;
  for (int j = 0; j < 64; ++j) {
    MatrixXd next = X + power.transpose() * X * power;
    power = (power * power).eval();
    const double change = (next - X).norm();
    X = std::move(next);
    if (change <= 1e-17 * X.norm() || power.norm() == 0.0) break;
  }
  symmetrize(X);
  return X;
}

// Newton's method on the DARE in defect-correction form: the linearisation at P is the Stein
// equation ΔP = A_clᵀ ΔP A_cl + D(P), A_cl = A + BK(P). Doubling loses accuracy when
// I + G_k H_k is ill-conditioned (cheap inputs, R ≪ Q); one or two corrections computed from
// the defect itself restore it. Corrections are kept only while the defect shrinks.
MatrixXd refine(const Prepared& p, MatrixXd P, int& steps) {
  double defect_norm = dare_defect(p, P).norm();
  steps = 0;
  // Already at round-off level: a correction cannot improve it.
  if (defect_norm <= 64 * std::numeric_limits<double>::epsilon() * P.norm()) return P;
  for (; steps < 4; ++steps) {
    const MatrixXd K = lqr_gain(p.A, p.B, p.R, p.N, P);
    const MatrixXd closed_loop = p.A + p.B * K;
    const MatrixXd correction = solve_stein(closed_loop, dare_defect(p, P));
    const MatrixXd candidate = P + correction;
    const double candidate_norm = dare_defect(p, candidate).norm();
    if (!(candidate_norm < 0.5 * defect_norm)) break;
    P = candidate;
    defect_norm = candidate_norm;
  }
  return P;
}

DareSolution solve_by_doubling(const Prepared& p, const DareOptions& options) {
  const Index n = p.A.rows();
  const MatrixXd identity = MatrixXd::Identity(n, n);
  MatrixXd Ak = p.A_bar, Gk = p.G, Hk = p.H;
  double previous_change = std::numeric_limits<double>::infinity();
  for (int k = 1; k <= options.max_doublings; ++k) {
    // I + G_k H_k has real eigenvalues >= 1 (G_k, H_k >= 0): LU with partial pivoting suffices.
    const Eigen::PartialPivLU<MatrixXd> w(identity + Gk * Hk);
    const MatrixXd w_inv_a = w.solve(Ak);
    const MatrixXd w_inv_g = w.solve(Gk);
    MatrixXd H_next = Hk + Ak.transpose() * Hk * w_inv_a;
    MatrixXd G_next = Gk + Ak * w_inv_g * Ak.transpose();
    Ak = (Ak * w_inv_a).eval();
    symmetrize(H_next);
    symmetrize(G_next);
    if (!H_next.allFinite() || !G_next.allFinite() || !Ak.allFinite())
      throw Error(ExitCode::failure, "solve_dare: the doubling iteration overflowed");
    const double change = relative_change(H_next, Hk);
    Hk = std::move(H_next);
    Gk = std::move(G_next);
    // Quadratic convergence: once the change is tiny, a change that no longer shrinks is round-off.
    if (change <= options.tolerance || (change <= std::sqrt(options.tolerance) && change >= previous_change)) {
      int corrections = 0;
      if (options.refine) Hk = refine(p, Hk, corrections);
      DareSolution solution = finish("solve_dare", p, Hk, k);
      solution.refinement_steps = corrections;
      return solution;
    }
    previous_change = change;
  }
  throw Error(ExitCode::failure, "solve_dare: no convergence in " + std::to_string(options.max_doublings) +
                                     " doublings (closed loop on the unit circle?)");
}

DareSolution solve_by_iteration(const Prepared& p, const DareOptions& options) {
  const Index n = p.A.rows();
  MatrixXd P = MatrixXd::Zero(n, n);
  const MatrixXd At = p.A.transpose();
  // Linear convergence: the change falls geometrically until round-off; stagnation below
  // sqrt(tolerance) for many steps is that floor.
  double best_change = std::numeric_limits<double>::infinity();
  int steps_since_best = 0;
  for (int k = 1; k <= options.max_iterations; ++k) {
    const MatrixXd PA = P * p.A, PB = P * p.B;
    const MatrixXd S = p.R + p.B.transpose() * PB;
    const MatrixXd M = p.B.transpose() * PA + p.N.transpose();
    MatrixXd P_next = At * PA - M.transpose() * S.llt().solve(M) + p.Q;
    symmetrize(P_next);
    if (!P_next.allFinite()) throw Error(ExitCode::failure, "solve_dare_by_iteration: the iteration overflowed");
    const double change = relative_change(P_next, P);
    P = std::move(P_next);
    if (change <= options.tolerance) return finish("solve_dare_by_iteration", p, P, k);
    if (change < best_change) {
      best_change = change;
      steps_since_best = 0;
    } else if (++steps_since_best > 200 && best_change <= std::sqrt(options.tolerance)) {
      return finish("solve_dare_by_iteration", p, P, k);
    }
  }
  throw Error(ExitCode::failure, "solve_dare_by_iteration: no convergence in " +
                                     std::to_string(options.max_iterations) + " steps");
}

}  // namespace

MatrixXd lqr_gain(const MatrixXd& A, const MatrixXd& B, const MatrixXd& R, const MatrixXd& N_in, const MatrixXd& P) {
  const MatrixXd N = cross_term_or_zero(N_in, A.rows(), B.cols());
  if (P.rows() != A.rows() || P.cols() != A.rows() || B.rows() != A.rows() || R.rows() != B.cols() ||
      N.rows() != A.rows() || N.cols() != B.cols())
    throw std::invalid_argument("lqr_gain: sizes do not fit (A " + shape(A) + ", B " + shape(B) + ", R " + shape(R) +
                                ", N " + shape(N) + ", P " + shape(P) + ")");
  const MatrixXd S = R + B.transpose() * P * B;
  const MatrixXd rhs = B.transpose() * P * A + N.transpose();
  const Eigen::LLT<MatrixXd> llt(S);
  if (llt.info() == Eigen::Success) return -llt.solve(rhs);
  return -S.ldlt().solve(rhs);
}

double dare_relative_residual(const MatrixXd& A, const MatrixXd& B, const MatrixXd& Q, const MatrixXd& R,
                              const MatrixXd& N_in, const MatrixXd& P) {
  check_shapes("dare_relative_residual", A, B, Q, R, N_in);
  if (P.rows() != A.rows() || P.cols() != A.rows())
    throw std::invalid_argument("dare_relative_residual: P must be " + shape(A) + ", got " + shape(P));
  const MatrixXd N = cross_term_or_zero(N_in, A.rows(), B.cols());
  const MatrixXd S = R + B.transpose() * P * B;
  const MatrixXd M = B.transpose() * P * A + N.transpose();
  const MatrixXd residual = A.transpose() * P * A - M.transpose() * S.ldlt().solve(M) + Q - P;
  return residual.norm() / std::max(P.norm(), std::numeric_limits<double>::min());
}

DareSolution solve_dare(const MatrixXd& A, const MatrixXd& B, const MatrixXd& Q, const MatrixXd& R,
                        const MatrixXd& N, const DareOptions& options) {
  const Prepared p = prepare("solve_dare", A, B, Q, R, N);
  return run_diagnosed("solve_dare", p, options, [&] { return solve_by_doubling(p, options); });
}

DareSolution solve_dare_by_iteration(const MatrixXd& A, const MatrixXd& B, const MatrixXd& Q, const MatrixXd& R,
                                     const MatrixXd& N, const DareOptions& options) {
  const Prepared p = prepare("solve_dare_by_iteration", A, B, Q, R, N);
  return run_diagnosed("solve_dare_by_iteration", p, options, [&] { return solve_by_iteration(p, options); });
}

bool is_stabilizable(const MatrixXd& A, const MatrixXd& B, double rank_tolerance, double unit_circle_margin) {
  if (A.rows() != A.cols() || B.rows() != A.rows())
    throw std::invalid_argument("is_stabilizable: A " + shape(A) + " and B " + shape(B) + " do not fit");
  return !first_rank_deficient_mode(A, B, true, rank_tolerance, unit_circle_margin).has_value();
}

bool is_detectable(const MatrixXd& A, const MatrixXd& Q, double rank_tolerance, double unit_circle_margin) {
  if (A.rows() != A.cols() || Q.rows() != A.rows() || Q.cols() != A.rows())
    throw std::invalid_argument("is_detectable: A " + shape(A) + " and Q " + shape(Q) + " do not fit");
  MatrixXd Qs = Q;
  symmetrize(Qs);
  return !first_rank_deficient_mode(A, symmetric_square_root(Qs), false, rank_tolerance, unit_circle_margin)
              .has_value();
}

}  // namespace gait::stability
