#include "gait/stability/poincare_section.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "gait/errors.hpp"

namespace gait::stability {
namespace {

void check_step_sizes(const Eigen::MatrixXd& phi, const Eigen::VectorXd& f, const Eigen::VectorXd& grad_h) {
  const Eigen::Index n = f.size();
  if (phi.rows() != n || phi.cols() != n || grad_h.size() != n)
    throw std::invalid_argument("Poincare section: step Jacobian is " + std::to_string(phi.rows()) + " x " +
                                std::to_string(phi.cols()) + ", vector field has " + std::to_string(n) +
                                " entries, section gradient " + std::to_string(grad_h.size()) +
                                " (all must be n)");
}

double transversal_rate(const Eigen::VectorXd& f, const Eigen::VectorXd& grad_h) {
  const double rate = grad_h.dot(f);
  if (!(std::abs(rate) > 1e-12 * grad_h.norm() * f.norm())) {
    std::ostringstream msg;
    msg << "Poincare section: the flow is tangent to the section (grad h . f = " << rate
        << "); the return time is not differentiable there";
    throw Error(ExitCode::failure, msg.str());
  }
  return rate;
}

}  // namespace

Eigen::RowVectorXd return_time_gradient(const Eigen::MatrixXd& step_jacobian, const Eigen::VectorXd& vector_field,
                                        const Eigen::VectorXd& section_gradient) {
  check_step_sizes(step_jacobian, vector_field, section_gradient);
  const double rate = transversal_rate(vector_field, section_gradient);
  return -(section_gradient.transpose() * step_jacobian) / rate;
}

Eigen::MatrixXd section_map_jacobian(const Eigen::MatrixXd& step_jacobian, const Eigen::VectorXd& vector_field,
                                     const Eigen::VectorXd& section_gradient) {
  const Eigen::RowVectorXd dtau = return_time_gradient(step_jacobian, vector_field, section_gradient);
  return step_jacobian + vector_field * dtau;
}

Eigen::MatrixXd restrict_to_fixed_coordinate(const Eigen::MatrixXd& full, Eigen::Index i) {
  const Eigen::Index n = full.rows();
  if (full.cols() != n || n < 1) throw std::invalid_argument("restrict_to_fixed_coordinate: matrix must be square");
  if (i < 0 || i >= n)
    throw std::invalid_argument("restrict_to_fixed_coordinate: coordinate " + std::to_string(i) +
                                " out of range 0.." + std::to_string(n - 1));
  Eigen::MatrixXd r(n - 1, n - 1);
  for (Eigen::Index a = 0, ra = 0; a < n; ++a) {
    if (a == i) continue;
    for (Eigen::Index b = 0, rb = 0; b < n; ++b) {
      if (b == i) continue;
      r(ra, rb++) = full(a, b);
    }
    ++ra;
  }
  return r;
}

SectionRestriction restrict_to_section(const Eigen::MatrixXd& full, const Eigen::VectorXd& normal) {
  const Eigen::Index n = full.rows();
  if (full.cols() != n || normal.size() != n || n < 1)
    throw std::invalid_argument("restrict_to_section: matrix must be square and the normal of the same size");
  const double norm = normal.norm();
  if (!(norm > 0.0)) throw std::invalid_argument("restrict_to_section: the normal is zero");
  // A Householder QR of ν gives an orthonormal basis whose first vector is ±ν/‖ν‖; the rest
  // spans ν⊥.
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(normal);
  const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(n, n);
  SectionRestriction s;
  s.basis = q.rightCols(n - 1);
  s.jacobian = s.basis.transpose() * full * s.basis;
  const double scale = full.norm();
  s.off_section_leakage = scale > 0.0 ? (normal.transpose() * full).norm() / (norm * scale) : 0.0;
  return s;
}

}  // namespace gait::stability
