#pragma once
/// Discrete-time LQR through the discrete algebraic Riccati equation (DARE), for the
/// event-based outer loop of seed 001 §III-K (eqs. 84–85): δx[k+1] = A δx[k] + B β[k].
///
/// Cost Σ_k x_kᵀQx_k + 2 x_kᵀN u_k + u_kᵀR u_k, with R > 0 and [Q N; Nᵀ R] ≥ 0. The DARE is
///   P = AᵀPA − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q.
///
/// SIGN CONVENTION (the pipeline's, seed 001 eq. 85 β[k] = K δx[k]): the gain is returned so
/// that u = K x, i.e. K = −(R + BᵀPB)⁻¹(BᵀPA + Nᵀ), and the closed loop is A + B K.
/// (Textbooks write u = −K' x with K' = −K.)
///
/// solve_dare uses the structure-preserving doubling algorithm (SDA; Chu, Fan, Lin & Wang,
/// 2004/2005): with Ā = A − B R⁻¹Nᵀ, G = B R⁻¹Bᵀ, H = Q − N R⁻¹Nᵀ it iterates
///   A_{k+1} = A_k (I + G_k H_k)⁻¹ A_k,
///   G_{k+1} = G_k + A_k (I + G_k H_k)⁻¹ G_k A_kᵀ,
///   H_{k+1} = H_k + A_kᵀ H_k (I + G_k H_k)⁻¹ A_k,
/// and H_k → P quadratically (error ~ ρ(A+BK)^{2^{k+1}}). Doubling loses digits when I + G_k H_k
/// is ill-conditioned (inputs much cheaper than states), so the result is polished by Newton
/// steps in defect-correction form: ΔP solves the Stein equation ΔP = A_clᵀ ΔP A_cl + D(P),
/// with D(P) the DARE defect and A_cl = A + BK(P) (options.refine). Why SDA rather than the ordered Schur
/// form of the symplectic matrix: Eigen has no ordered (real) Schur or QZ; the symplectic
/// matrix needs A⁻¹ (singular A, e.g. deadbeat or delay states, are common in step-to-step
/// linearisations); SDA needs neither, only solves with I + G_k H_k, whose eigenvalues are
/// real and ≥ 1 because G_k, H_k ≥ 0, and it keeps the iterates symmetric.
/// solve_dare_by_iteration is the independent, slow check: the Riccati difference equation
/// from P₀ = 0, which converges linearly (rate ρ(A+BK)²).
///
/// Errors: sizes that do not fit → std::invalid_argument. Q or R not symmetric, R not positive
/// definite, [Q N; Nᵀ R] not positive semidefinite → gait::ConfigError, checked up front.
/// (A, B) not stabilisable or (Q − N R⁻¹Nᵀ, A − B R⁻¹Nᵀ) not detectable → gait::ConfigError
/// naming the offending mode. Those PBH tests cost one SVD per mode on or outside the unit
/// circle, so they run only when a solve fails; every returned result is verified instead (finite,
/// A + BK strictly stable), and with either assumption violated no result passes that check
/// (no stabilising gain exists, or the cost leaves the unseen unstable mode alone). Other
/// failures (no convergence within the limit, overflow, a non-stabilising result with both
/// assumptions holding, e.g. a pencil eigenvalue on the unit circle) → gait::Error
/// (ExitCode::failure). A result is never returned silently wrong.
#include <Eigen/Dense>

#include <complex>
#include <vector>

namespace gait::stability {

struct DareOptions {
  /// SDA: at most this many doublings (each squares the contraction; 60 covers ρ = 1 − 1e-16).
  int max_doublings = 100;
  /// Riccati difference equation: at most this many steps.
  int max_iterations = 200000;
  /// Stop when ‖P_{k+1} − P_k‖_F ≤ tolerance ‖P_{k+1}‖_F (or when the change stagnates at
  /// round-off level below sqrt(tolerance)).
  double tolerance = 1e-14;
  /// PBH rank tests (run after a failure): a mode is uncontrollable/unobservable when the smallest
  /// singular value of the normalised PBH matrix is below this.
  double rank_tolerance = 1e-10;
  /// Modes with |λ| ≥ 1 − unit_circle_margin count as not asymptotically stable.
  double unit_circle_margin = 1.5e-8;
  /// solve_dare only: after doubling, apply Newton corrections ΔP = A_clᵀΔP A_cl + D(P) (Stein
  /// equation by Smith doubling, D the DARE defect) while they at least halve the defect.
  bool refine = true;
};

struct DareSolution {
  Eigen::MatrixXd P;  ///< n × n, symmetric positive semidefinite, stabilising
  Eigen::MatrixXd K;  ///< m × n, u = K x: K = −(R + BᵀPB)⁻¹(BᵀPA + Nᵀ)
  /// Eigenvalues of A + B K, sorted by modulus (descending).
  std::vector<std::complex<double>> closed_loop_eigenvalues;
  double closed_loop_spectral_radius = 0.0;
  /// ‖AᵀPA − (AᵀPB + N)(R + BᵀPB)⁻¹(BᵀPA + Nᵀ) + Q − P‖_F / ‖P‖_F
  double relative_residual = 0.0;
  int iterations = 0;  ///< doublings (SDA) or difference-equation steps
  int refinement_steps = 0;  ///< Newton defect corrections accepted after doubling (solve_dare)
};

/// Stabilising solution of the DARE by structure-preserving doubling.
/// A: n × n, B: n × m, Q: n × n, R: m × m, N: n × m or empty (= 0). Errors: see file comment.
DareSolution solve_dare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                        const Eigen::MatrixXd& R, const Eigen::MatrixXd& N = Eigen::MatrixXd(),
                        const DareOptions& options = {});

/// The same solution by iterating the Riccati difference equation from P = 0 (independent check;
/// linear convergence). Same arguments and errors.
DareSolution solve_dare_by_iteration(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                     const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                                     const Eigen::MatrixXd& N = Eigen::MatrixXd(),
                                     const DareOptions& options = {});

/// The relative residual above for any symmetric P (N may be empty). Throws on size mismatch.
double dare_relative_residual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                              const Eigen::MatrixXd& R, const Eigen::MatrixXd& N, const Eigen::MatrixXd& P);

/// The LQR gain for a given P in the pipeline convention u = K x (m × n).
Eigen::MatrixXd lqr_gain(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& R,
                         const Eigen::MatrixXd& N, const Eigen::MatrixXd& P);

/// PBH test: every mode with |λ| ≥ 1 − margin has rank [A − λI, B] = n.
bool is_stabilizable(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double rank_tolerance = 1e-10,
                     double unit_circle_margin = 1.5e-8);
/// PBH test on (Q, A) with Q = CᵀC ≥ 0: every mode with |λ| ≥ 1 − margin has rank [A − λI; C] = n.
bool is_detectable(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q, double rank_tolerance = 1e-10,
                   double unit_circle_margin = 1.5e-8);

}  // namespace gait::stability
