#pragma once
/// Eigenvalue stability reports for Jacobians of Poincaré maps (SPEC §5, seed 001 §III-K), and
/// the comparison of an analytic Jacobian with a finite-difference one (entries and spectra).
///
/// A fixed point of a discrete map is locally exponentially stable iff the spectral radius of
/// the map's Jacobian there is < 1. The report sorts the eigenvalues by modulus (largest first;
/// of a conjugate pair the one with positive imaginary part first), names the dominant one and
/// its eigenvector, and classifies: |ρ − 1| ≤ marginal_band is "marginal" (the linearisation
/// decides nothing), below is "asymptotically_stable", above is "unstable".
///
/// The structs hold plain values (no JSON type in this header); to_json and to_text format them.
#include <Eigen/Dense>

#include <complex>
#include <string>
#include <vector>

#include "gait/stability/poincare_section.hpp"

namespace gait::stability {

enum class StabilityClass { asymptotically_stable, marginal, unstable };

/// "asymptotically_stable", "marginal" or "unstable".
std::string to_string(StabilityClass classification);

struct EigenvalueReport {
  std::vector<std::complex<double>> eigenvalues;  ///< sorted by modulus, descending
  std::vector<double> moduli;                     ///< |λ_i| in the same order
  double spectral_radius = 0.0;                   ///< ρ = max |λ_i|
  std::complex<double> dominant_eigenvalue;       ///< λ with |λ| = ρ (first in the order above)
  /// Unit 2-norm eigenvector of the dominant eigenvalue, phase fixed so that its largest-modulus
  /// component is real and positive (so the report is deterministic).
  Eigen::VectorXcd dominant_mode;
  StabilityClass classification = StabilityClass::asymptotically_stable;
  double marginal_band = 1e-6;
};

/// Eigenvalues of a real matrix sorted as in EigenvalueReport.
/// Throws std::invalid_argument if the matrix is not square or has a non-finite entry.
std::vector<std::complex<double>> sorted_eigenvalues(const Eigen::MatrixXd& matrix);

/// Full report for a square real matrix (n ≥ 1). marginal_band ≥ 0.
/// Throws std::invalid_argument if the matrix is empty, not square or not finite.
EigenvalueReport eigenvalue_report(const Eigen::MatrixXd& jacobian, double marginal_band = 1e-6);

/// An analytic (e.g. sensitivity) Jacobian against a reference (e.g. finite differences).
struct JacobianComparison {
  /// max |A_ij − R_ij| / max(|R_ij|, negligible·max|R|)  (gait::numerics::max_relative_error)
  double max_relative_error = 0.0;
  double max_absolute_error = 0.0;  ///< max |A_ij − R_ij|
  double negligible = 1e-8;
  EigenvalueReport analytic;
  EigenvalueReport reference;
  double spectral_radius_difference = 0.0;  ///< |ρ(A) − ρ(R)|
  /// Hausdorff distance between the spectra: the largest distance from an eigenvalue of one
  /// matrix to the nearest eigenvalue of the other (needs no matching of eigenvalues).
  double spectrum_distance = 0.0;
};

/// Throws std::invalid_argument if the shapes differ or a matrix is not square.
JacobianComparison compare_jacobians(const Eigen::MatrixXd& analytic,
                                     const Eigen::MatrixXd& reference, double negligible = 1e-8,
                                     double marginal_band = 1e-6);

/// JSON text (nlohmann-json in the implementation): complex numbers as {"re": .., "im": ..}.
std::string to_json(const EigenvalueReport& report);
std::string to_json(const JacobianComparison& comparison);
/// Human-readable multi-line report: one eigenvalue per line with its modulus, then ρ and class.
std::string to_text(const EigenvalueReport& report);

}  // namespace gait::stability
