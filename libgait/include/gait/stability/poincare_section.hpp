#pragma once
/// Poincaré-map algebra that needs no robot (SPEC §5): the Jacobian of a map onto a section
/// from a fixed-time step Jacobian, the return-time gradient, and the restriction of a full
/// Jacobian to the (n−1)-dimensional section.
///
/// Setting: a step starts at x₀, flows (through any resets) and stops when the section function
/// h(x) = 0 is reached, at time τ(x₀). Let Φ = ∂x(t)/∂x₀ at the fixed time t = τ(x₀) (the
/// sensitivity matrix of the step, saltation at intermediate events included), f the vector
/// field at the arrival point x(τ) and ∇h the section's gradient there. Differentiating
/// h(x(τ(x₀), x₀)) = 0 gives
///   ∂τ/∂x₀ = −∇hᵀ Φ / (∇hᵀ f),
///   DP = Φ + f ∂τ/∂x₀ = (I − f ∇hᵀ / (∇hᵀ f)) Φ.
/// ∇hᵀ DP = 0: the map lands on the section, so DP has a zero eigenvalue with left eigenvector
/// ∇h and its other n−1 eigenvalues are those of the map restricted to the section.
#include <Eigen/Dense>

namespace gait::stability {

/// ∂τ/∂x₀ (1 × n) = −∇hᵀ Φ / (∇hᵀ f). Φ: n × n; f, grad_h: n.
/// Throws std::invalid_argument on size mismatch; gait::Error (ExitCode::failure) if the flow
/// is (numerically) tangent to the section, |∇hᵀ f| ≤ 1e-12 ‖∇h‖ ‖f‖: there the return time and
/// the Poincaré map are not differentiable.
Eigen::RowVectorXd return_time_gradient(const Eigen::MatrixXd& step_jacobian,
                                        const Eigen::VectorXd& vector_field,
                                        const Eigen::VectorXd& section_gradient);

/// DP (n × n) = (I − f ∇hᵀ / (∇hᵀ f)) Φ. Same arguments and errors as return_time_gradient.
Eigen::MatrixXd section_map_jacobian(const Eigen::MatrixXd& step_jacobian,
                                     const Eigen::VectorXd& vector_field,
                                     const Eigen::VectorXd& section_gradient);

/// Restriction to a section {x_i = const} on which coordinate i is fixed: DP with row i and
/// column i removed ((n−1) × (n−1)). Valid when P lands on the section (row i of DP ≈ 0).
/// Throws std::invalid_argument if the matrix is not square or i is out of range.
Eigen::MatrixXd restrict_to_fixed_coordinate(const Eigen::MatrixXd& full_jacobian,
                                             Eigen::Index fixed_coordinate);

/// The restriction to a hyperplane section with normal ν, in an orthonormal basis T of ν⊥.
struct SectionRestriction {
  Eigen::MatrixXd basis;     ///< T: n × (n−1), orthonormal columns, Tᵀν = 0
  Eigen::MatrixXd jacobian;  ///< Tᵀ DP T: (n−1) × (n−1)
  /// ‖νᵀ DP‖ / (‖ν‖ ‖DP‖): how far DP is from mapping into the section (≈ 0 for a section map).
  double off_section_leakage = 0.0;
};

/// Throws std::invalid_argument if the matrix is not square, sizes differ or ν = 0.
SectionRestriction restrict_to_section(const Eigen::MatrixXd& full_jacobian,
                                       const Eigen::VectorXd& normal);

}  // namespace gait::stability
