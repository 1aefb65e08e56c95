#include "gait/stability/eigen_report.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "gait/numerics/finite_difference.hpp"

namespace gait::stability {
namespace {

void require_square_finite(const Eigen::MatrixXd& m, const char* what) {
  if (m.rows() != m.cols() || m.rows() == 0)
    throw std::invalid_argument(std::string(what) + ": matrix must be square and non-empty, got " +
                                std::to_string(m.rows()) + " x " + std::to_string(m.cols()));
  if (!m.allFinite()) throw std::invalid_argument(std::string(what) + ": matrix has a non-finite entry");
}

// Modulus descending; ties (conjugate pairs, ±λ) broken by real part, then imaginary part,
// descending, so that the order is reproducible.
bool before(const std::complex<double>& a, const std::complex<double>& b) {
  const double ma = std::abs(a), mb = std::abs(b);
  const double tie = 1e-12 * std::max({1.0, ma, mb});
  if (std::abs(ma - mb) > tie) return ma > mb;
  if (std::abs(a.real() - b.real()) > tie) return a.real() > b.real();
  return a.imag() > b.imag();
}

nlohmann::json complex_json(const std::complex<double>& z) { return {{"re", z.real()}, {"im", z.imag()}}; }

nlohmann::json report_json(const EigenvalueReport& r) {
  nlohmann::json eigenvalues = nlohmann::json::array();
  for (std::size_t i = 0; i < r.eigenvalues.size(); ++i) {
    nlohmann::json e = complex_json(r.eigenvalues[i]);
    e["modulus"] = r.moduli[i];
    eigenvalues.push_back(e);
  }
  nlohmann::json mode = nlohmann::json::array();
  for (Eigen::Index i = 0; i < r.dominant_mode.size(); ++i) mode.push_back(complex_json(r.dominant_mode[i]));
  return {{"eigenvalues", eigenvalues},
          {"spectral_radius", r.spectral_radius},
          {"dominant_eigenvalue", complex_json(r.dominant_eigenvalue)},
          {"dominant_mode", mode},
          {"classification", to_string(r.classification)},
          {"marginal_band", r.marginal_band}};
}

double nearest_distance(const std::complex<double>& z, const std::vector<std::complex<double>>& set) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& w : set) best = std::min(best, std::abs(z - w));
  return best;
}

}  // namespace

std::string to_string(StabilityClass classification) {
  switch (classification) {
    case StabilityClass::asymptotically_stable: return "asymptotically_stable";
    case StabilityClass::marginal: return "marginal";
    case StabilityClass::unstable: return "unstable";
  }
  return "unknown";
}

std::vector<std::complex<double>> sorted_eigenvalues(const Eigen::MatrixXd& matrix) {
  require_square_finite(matrix, "sorted_eigenvalues");
  Eigen::EigenSolver<Eigen::MatrixXd> solver(matrix, false);
  if (solver.info() != Eigen::Success) throw std::runtime_error("sorted_eigenvalues: QR iteration failed");
  std::vector<std::complex<double>> values(solver.eigenvalues().data(),
                                           solver.eigenvalues().data() + solver.eigenvalues().size());
  std::sort(values.begin(), values.end(), before);
  return values;
}

EigenvalueReport eigenvalue_report(const Eigen::MatrixXd& jacobian, double marginal_band) {
  require_square_finite(jacobian, "eigenvalue_report");
  if (!(marginal_band >= 0.0)) throw std::invalid_argument("eigenvalue_report: marginal_band must be >= 0");
  Eigen::EigenSolver<Eigen::MatrixXd> solver(jacobian, true);
  if (solver.info() != Eigen::Success) throw std::runtime_error("eigenvalue_report: QR iteration failed");
  const Eigen::Index n = jacobian.rows();
  std::vector<Eigen::Index> order(n);
  for (Eigen::Index i = 0; i < n; ++i) order[i] = i;
  const Eigen::VectorXcd& lambda = solver.eigenvalues();
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return before(lambda[a], lambda[b]); });

  EigenvalueReport report;
  report.marginal_band = marginal_band;
  for (Eigen::Index i : order) {
    report.eigenvalues.push_back(lambda[i]);
    report.moduli.push_back(std::abs(lambda[i]));
  }
  report.spectral_radius = report.moduli.front();
  report.dominant_eigenvalue = report.eigenvalues.front();
  Eigen::VectorXcd mode = solver.eigenvectors().col(order.front());
  mode.normalize();
  Eigen::Index largest = 0;
  mode.cwiseAbs().maxCoeff(&largest);
  mode *= std::polar(1.0, -std::arg(mode[largest]));
  report.dominant_mode = mode;
  if (std::abs(report.spectral_radius - 1.0) <= marginal_band)
    report.classification = StabilityClass::marginal;
  else
    report.classification =
        report.spectral_radius < 1.0 ? StabilityClass::asymptotically_stable : StabilityClass::unstable;
  return report;
}

JacobianComparison compare_jacobians(const Eigen::MatrixXd& analytic, const Eigen::MatrixXd& reference,
                                     double negligible, double marginal_band) {
  if (analytic.rows() != reference.rows() || analytic.cols() != reference.cols())
    throw std::invalid_argument("compare_jacobians: shapes differ (" + std::to_string(analytic.rows()) + " x " +
                                std::to_string(analytic.cols()) + " vs " + std::to_string(reference.rows()) +
                                " x " + std::to_string(reference.cols()) + ")");
  JacobianComparison c;
  c.negligible = negligible;
  c.analytic = eigenvalue_report(analytic, marginal_band);
  c.reference = eigenvalue_report(reference, marginal_band);
  c.max_relative_error = numerics::max_relative_error(analytic, reference, negligible);
  c.max_absolute_error = (analytic - reference).cwiseAbs().maxCoeff();
  c.spectral_radius_difference = std::abs(c.analytic.spectral_radius - c.reference.spectral_radius);
  for (const auto& z : c.analytic.eigenvalues)
    c.spectrum_distance = std::max(c.spectrum_distance, nearest_distance(z, c.reference.eigenvalues));
  for (const auto& z : c.reference.eigenvalues)
    c.spectrum_distance = std::max(c.spectrum_distance, nearest_distance(z, c.analytic.eigenvalues));
  return c;
}

std::string to_json(const EigenvalueReport& report) { return report_json(report).dump(2); }

std::string to_json(const JacobianComparison& c) {
  const nlohmann::json j = {{"max_relative_error", c.max_relative_error},
                            {"max_absolute_error", c.max_absolute_error},
                            {"negligible", c.negligible},
                            {"spectral_radius_difference", c.spectral_radius_difference},
                            {"spectrum_distance", c.spectrum_distance},
                            {"analytic", report_json(c.analytic)},
                            {"reference", report_json(c.reference)}};
  return j.dump(2);
}

std::string to_text(const EigenvalueReport& report) {
  std::ostringstream out;
  out << std::setprecision(6) << std::fixed;
  out << "eigenvalues (by modulus):\n";
  for (std::size_t i = 0; i < report.eigenvalues.size(); ++i) {
    const auto& z = report.eigenvalues[i];
    out << "  " << std::setw(3) << i + 1 << "  " << std::setw(11) << z.real() << (z.imag() < 0 ? " - " : " + ")
        << std::setw(10) << std::abs(z.imag()) << "i   |λ| = " << report.moduli[i] << "\n";
  }
  out << "spectral radius: " << report.spectral_radius << "\n";
  out << "classification: " << to_string(report.classification) << " (marginal band "
      << std::scientific << std::setprecision(1) << report.marginal_band << ")\n";
  return out.str();
}

}  // namespace gait::stability
