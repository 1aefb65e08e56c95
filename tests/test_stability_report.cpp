// Eigenvalue reports, Jacobian comparisons, and the Poincaré-section algebra on a linear hybrid
// system whose return map is known in closed form.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>
#include <nlohmann/json.hpp>

#include <cmath>
#include <random>

#include "gait/errors.hpp"
#include "gait/numerics/finite_difference.hpp"
#include "gait/stability/eigen_report.hpp"
#include "gait/stability/fixed_point.hpp"
#include "gait/stability/poincare_section.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using cplx = std::complex<double>;
namespace st = gait::stability;

MatrixXd gaussian(Eigen::Index rows, Eigen::Index cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = g(rng);
  return m;
}

// J = V D V⁻¹ with D real block-diagonal: eigenvalues 1.2·scale, 0.9·scale·e^{±0.7i},
// −0.5·scale, 0.1·scale.
MatrixXd known_spectrum_matrix(double scale, MatrixXd* V_out = nullptr) {
  MatrixXd D = MatrixXd::Zero(5, 5);
  D(0, 0) = 1.2;
  D.block(1, 1, 2, 2) << 0.9 * std::cos(0.7), -0.9 * std::sin(0.7), 0.9 * std::sin(0.7), 0.9 * std::cos(0.7);
  D(3, 3) = -0.5;
  D(4, 4) = 0.1;
  const MatrixXd V = gaussian(5, 5, 7) + 3.0 * MatrixXd::Identity(5, 5);
  if (V_out) *V_out = V;
  return V * (scale * D) * V.inverse();
}

TEST(EigenReport, KnownSpectrumSortedWithDominantMode) {
  MatrixXd V;
  const MatrixXd J = known_spectrum_matrix(1.0, &V);
  const auto r = st::eigenvalue_report(J);
  const std::vector<cplx> expected = {1.2, std::polar(0.9, 0.7), std::polar(0.9, -0.7), -0.5, 0.1};
  ASSERT_EQ(r.eigenvalues.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_LT(std::abs(r.eigenvalues[i] - expected[i]), 1e-12) << i;
    EXPECT_NEAR(r.moduli[i], std::abs(expected[i]), 1e-12);
  }
  EXPECT_NEAR(r.spectral_radius, 1.2, 1e-12);
  EXPECT_EQ(r.classification, st::StabilityClass::unstable);
  // Dominant mode: J v = λ v, unit norm, largest component real positive, parallel to V e₀.
  const Eigen::VectorXcd& v = r.dominant_mode;
  EXPECT_NEAR(v.norm(), 1.0, 1e-14);
  EXPECT_LT((J.cast<cplx>() * v - r.dominant_eigenvalue * v).norm(), 1e-12);
  Eigen::Index largest = 0;
  v.cwiseAbs().maxCoeff(&largest);
  EXPECT_NEAR(v[largest].imag(), 0.0, 1e-14);
  EXPECT_GT(v[largest].real(), 0.0);
  const VectorXd direction = V.col(0).normalized();
  EXPECT_NEAR(std::abs(direction.cast<cplx>().dot(v)), 1.0, 1e-12);
}

TEST(EigenReport, ClassificationAgainstTheUnitCircle) {
  EXPECT_EQ(st::eigenvalue_report(known_spectrum_matrix(0.8)).classification, st::StabilityClass::asymptotically_stable);
  EXPECT_EQ(st::eigenvalue_report(known_spectrum_matrix(1.0 / 1.2)).classification, st::StabilityClass::marginal);
  EXPECT_EQ(st::eigenvalue_report(known_spectrum_matrix(1.0 / 1.2 + 1e-3)).classification, st::StabilityClass::unstable);
  EXPECT_EQ(st::eigenvalue_report(known_spectrum_matrix(1.0 / 1.2 + 1e-3), 1e-2).classification,
            st::StabilityClass::marginal);
}

TEST(EigenReport, TiesAreOrderedReproducibly) {
  MatrixXd J = MatrixXd::Zero(4, 4);
  J(0, 0) = -0.5;
  J(1, 1) = 0.5;
  J.block(2, 2, 2, 2) << 0.0, -0.5, 0.5, 0.0;  // ±0.5i
  const auto values = st::sorted_eigenvalues(J);
  EXPECT_LT(std::abs(values[0] - cplx(0.5, 0)), 1e-15);
  EXPECT_LT(std::abs(values[1] - cplx(0, 0.5)), 1e-15);
  EXPECT_LT(std::abs(values[2] - cplx(0, -0.5)), 1e-15);
  EXPECT_LT(std::abs(values[3] - cplx(-0.5, 0)), 1e-15);
}

TEST(EigenReport, JsonAndTextCarryTheReport) {
  const auto r = st::eigenvalue_report(known_spectrum_matrix(1.0));
  const auto j = nlohmann::json::parse(st::to_json(r));
  EXPECT_EQ(j["classification"], "unstable");
  EXPECT_DOUBLE_EQ(j["spectral_radius"].get<double>(), r.spectral_radius);
  ASSERT_EQ(j["eigenvalues"].size(), 5u);
  EXPECT_DOUBLE_EQ(j["eigenvalues"][1]["im"].get<double>(), r.eigenvalues[1].imag());
  EXPECT_DOUBLE_EQ(j["eigenvalues"][1]["modulus"].get<double>(), r.moduli[1]);
  EXPECT_EQ(j["dominant_mode"].size(), 5u);
  const std::string text = st::to_text(r);
  EXPECT_NE(text.find("spectral radius: 1.200000"), std::string::npos) << text;
  EXPECT_NE(text.find("unstable"), std::string::npos);
}

TEST(EigenReport, BadMatricesThrow) {
  EXPECT_THROW(st::eigenvalue_report(MatrixXd::Zero(2, 3)), std::invalid_argument);
  EXPECT_THROW(st::eigenvalue_report(MatrixXd()), std::invalid_argument);
  MatrixXd nan = MatrixXd::Identity(2, 2);
  nan(0, 1) = NAN;
  EXPECT_THROW(st::eigenvalue_report(nan), std::invalid_argument);
}

TEST(JacobianComparison, FiniteDifferencesOfASmoothMap) {
  // f(x) = (sin x₀ + x₁², x₀ x₂, exp(−x₁) + x₂³): Jacobian in closed form.
  auto f = [](const VectorXd& x, VectorXd& out) {
    out.resize(3);
    out << std::sin(x[0]) + x[1] * x[1], x[0] * x[2], std::exp(-x[1]) + x[2] * x[2] * x[2];
  };
  VectorXd x(3);
  x << 0.4, -0.9, 0.7;
  MatrixXd exact(3, 3);
  exact << std::cos(x[0]), 2 * x[1], 0, x[2], 0, x[0], 0, -std::exp(-x[1]), 3 * x[2] * x[2];
  const MatrixXd fd = gait::numerics::central_difference_jacobian(f, x, 3);
  const auto c = st::compare_jacobians(exact, fd);
  EXPECT_LT(c.max_relative_error, 1e-8);
  EXPECT_LT(c.spectrum_distance, 1e-8);
  EXPECT_LT(c.spectral_radius_difference, 1e-8);
  EXPECT_EQ(c.analytic.eigenvalues.size(), 3u);
}

TEST(JacobianComparison, KnownPerturbation) {
  MatrixXd a = MatrixXd::Zero(3, 3), b = MatrixXd::Zero(3, 3);
  a.diagonal() << 0.5, 0.9, -0.2;
  b.diagonal() << 0.5, 0.91, -0.2;
  const auto c = st::compare_jacobians(a, b);
  EXPECT_NEAR(c.spectrum_distance, 0.01, 1e-14);
  EXPECT_NEAR(c.spectral_radius_difference, 0.01, 1e-14);
  EXPECT_NEAR(c.max_absolute_error, 0.01, 1e-14);
  EXPECT_NEAR(c.max_relative_error, 0.01 / 0.91, 1e-12);
  const auto j = nlohmann::json::parse(st::to_json(c));
  EXPECT_NEAR(j["spectrum_distance"].get<double>(), 0.01, 1e-14);
  EXPECT_THROW(st::compare_jacobians(a, MatrixXd::Zero(2, 2)), std::invalid_argument);
}

// ---- A linear hybrid system with a closed-form return map.
// Section S = {νᵀx = d}. A step starts on (or near) S, applies the reset x⁺ = R x + r, then flows
// ẋ = F x + v until νᵀx = d again. With νᵀF = 0, νᵀx(t) = νᵀx⁺ + t νᵀv, so the return time is
// τ(x) = (d − νᵀx⁺)/(νᵀv) and P(x) = e^{Fτ}x⁺ + Γ(τ) v, Γ(τ) = ∫₀^τ e^{Fs} ds.
struct LinearHybrid {
  VectorXd nu;
  double d = 1.0;
  MatrixXd F, R;
  VectorXd v, r;

  explicit LinearHybrid(const VectorXd& normal) : nu(normal) {
    const Eigen::Index n = nu.size();
    const MatrixXd projector = MatrixXd::Identity(n, n) - nu * nu.transpose() / nu.squaredNorm();
    F = projector * (-0.4 * MatrixXd::Identity(n, n) + 0.5 * gaussian(n, n, 3));
    v = gaussian(n, 1, 4);
    v += (1.0 - nu.dot(v)) / nu.squaredNorm() * nu;  // νᵀv = 1: the flow crosses S forwards
    R = 0.5 * gaussian(n, n, 5) / std::sqrt(double(n));
    r = projector * gaussian(n, 1, 6);
  }

  double return_time(const VectorXd& x) const { return (d - nu.dot(R * x + r)) / nu.dot(v); }

  // e^{Fτ} and Γ(τ)v from the exponential of the augmented matrix [F v; 0 0].
  void flow(double t, MatrixXd& transition, VectorXd& forced) const {
    const Eigen::Index n = nu.size();
    MatrixXd aug = MatrixXd::Zero(n + 1, n + 1);
    aug.topLeftCorner(n, n) = F;
    aug.topRightCorner(n, 1) = v;
    const MatrixXd e = (aug * t).exp();
    transition = e.topLeftCorner(n, n);
    forced = e.topRightCorner(n, 1);
  }

  VectorXd map(const VectorXd& x) const {
    MatrixXd transition;
    VectorXd forced;
    flow(return_time(x), transition, forced);
    return transition * (R * x + r) + forced;
  }

  // Φ = ∂x(τ)/∂x at fixed τ, and the vector field at the arrival point.
  void step_derivatives(const VectorXd& x, MatrixXd& phi, VectorXd& f) const {
    MatrixXd transition;
    VectorXd forced;
    flow(return_time(x), transition, forced);
    phi = transition * R;
    f = F * map(x) + v;
  }
};

VectorXd normal_vector() { return (VectorXd(4) << 1.0, 0.3, 0.0, -0.2).finished(); }

TEST(PoincareSection, ClosedFormReturnTimeIsTheRoot) {
  // The closed-form τ is where νᵀx(t) = d: checked by evaluating the flow there.
  const LinearHybrid sys(normal_vector());
  const VectorXd x = gaussian(4, 1, 9) * 0.3;
  const double tau = sys.return_time(x);
  ASSERT_GT(tau, 0.0);
  EXPECT_NEAR(sys.nu.dot(sys.map(x)), sys.d, 1e-12);
}

TEST(PoincareSection, SectionMapJacobianMatchesFiniteDifferences) {
  const LinearHybrid sys(normal_vector());
  const VectorXd x = gaussian(4, 1, 9) * 0.3;
  MatrixXd phi;
  VectorXd f;
  sys.step_derivatives(x, phi, f);
  const MatrixXd dp = st::section_map_jacobian(phi, f, sys.nu);
  auto p = [&](const VectorXd& y, VectorXd& out) { out = sys.map(y); };
  const MatrixXd fd = gait::numerics::central_difference_jacobian(p, x, 4);
  EXPECT_LT(gait::numerics::max_relative_error(dp, fd), 1e-7);
  // ∂τ/∂x = −νᵀR/(νᵀv) in closed form, and by finite differences of τ.
  const Eigen::RowVectorXd dtau = st::return_time_gradient(phi, f, sys.nu);
  EXPECT_LT((dtau + sys.nu.transpose() * sys.R / sys.nu.dot(sys.v)).norm(), 1e-12);
  auto tau = [&](const VectorXd& y, VectorXd& out) { out = VectorXd::Constant(1, sys.return_time(y)); };
  EXPECT_LT(gait::numerics::max_relative_error(dtau, gait::numerics::central_difference_jacobian(tau, x, 1)), 1e-8);
  // Without the return-time correction Φ alone is wrong: the test can fail.
  EXPECT_GT(gait::numerics::max_relative_error(phi, fd), 1e-3);
}

TEST(PoincareSection, RestrictionKeepsTheSpectrumMinusTheZero) {
  const LinearHybrid sys(normal_vector());
  const VectorXd x = gaussian(4, 1, 10) * 0.3;
  MatrixXd phi;
  VectorXd f;
  sys.step_derivatives(x, phi, f);
  const MatrixXd dp = st::section_map_jacobian(phi, f, sys.nu);
  EXPECT_LT((sys.nu.transpose() * dp).norm(), 1e-13 * dp.norm());  // lands on S
  const auto restricted = st::restrict_to_section(dp, sys.nu);
  EXPECT_LT(restricted.off_section_leakage, 1e-13);
  EXPECT_LT((sys.nu.transpose() * restricted.basis).norm(), 1e-14);
  EXPECT_LT((restricted.basis.transpose() * restricted.basis - MatrixXd::Identity(3, 3)).norm(), 1e-14);
  auto full = st::sorted_eigenvalues(dp);
  const auto part = st::sorted_eigenvalues(restricted.jacobian);
  // The full spectrum is the restricted one plus a zero (the smallest modulus).
  EXPECT_LT(std::abs(full.back()), 1e-12);
  full.pop_back();
  ASSERT_EQ(full.size(), part.size());
  for (std::size_t i = 0; i < part.size(); ++i) EXPECT_LT(std::abs(full[i] - part[i]), 1e-12) << i;
  // A matrix that does not map into the section shows its leakage.
  EXPECT_GT(st::restrict_to_section(phi, sys.nu).off_section_leakage, 1e-3);
}

TEST(PoincareSection, FixedPointOnACoordinateSection) {
  // Section x₀ = 1: coordinate 0 is fixed; Newton on the other three with the section Jacobian.
  const LinearHybrid sys(VectorXd::Unit(4, 0));
  st::FixedPointMap map = [&](const VectorXd& x, VectorXd& value, MatrixXd* jacobian) {
    value = sys.map(x);
    if (jacobian) {
      MatrixXd phi;
      VectorXd f;
      sys.step_derivatives(x, phi, f);
      *jacobian = st::section_map_jacobian(phi, f, sys.nu);
    }
  };
  st::FixedPointOptions options;
  options.free_coordinates = {1, 2, 3};
  VectorXd x0 = VectorXd::Zero(4);
  x0[0] = sys.d;
  const auto report = st::find_fixed_point(map, x0, options);
  ASSERT_TRUE(report.converged()) << report.message;
  EXPECT_LT((sys.map(report.x) - report.x).norm(), 1e-10);
  EXPECT_EQ(report.x[0], sys.d);

  // Restricted Jacobian: dropping the fixed coordinate equals the orthonormal-basis restriction
  // (same spectrum), and matches finite differences of the map on the section.
  const MatrixXd by_coordinate = st::restrict_to_fixed_coordinate(report.jacobian, 0);
  const auto by_normal = st::restrict_to_section(report.jacobian, sys.nu);
  const auto a = st::sorted_eigenvalues(by_coordinate), b = st::sorted_eigenvalues(by_normal.jacobian);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_LT(std::abs(a[i] - b[i]), 1e-12);
  auto on_section = [&](const VectorXd& z, VectorXd& out) {
    VectorXd x(4);
    x << sys.d, z;
    out = sys.map(x).tail(3);
  };
  const MatrixXd fd = gait::numerics::central_difference_jacobian(on_section, report.x.tail(3), 3);
  const auto comparison = st::compare_jacobians(by_coordinate, fd);
  EXPECT_LT(comparison.max_relative_error, 1e-7);
  EXPECT_LT(comparison.spectrum_distance, 1e-8);
}

TEST(PoincareSection, TangentFlowAndBadShapesAreErrors) {
  const VectorXd grad = VectorXd::Unit(3, 0);
  const VectorXd tangent = VectorXd::Unit(3, 1);
  EXPECT_THROW(st::section_map_jacobian(MatrixXd::Identity(3, 3), tangent, grad), gait::Error);
  EXPECT_THROW(st::section_map_jacobian(MatrixXd::Identity(2, 2), tangent, grad), std::invalid_argument);
  EXPECT_THROW(st::restrict_to_fixed_coordinate(MatrixXd::Identity(3, 3), 3), std::invalid_argument);
  EXPECT_THROW(st::restrict_to_section(MatrixXd::Identity(3, 3), VectorXd::Zero(3)), std::invalid_argument);
}

}  // namespace
