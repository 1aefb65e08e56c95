#pragma once
/// Spectral quadrature on Chebyshev–Gauss–Lobatto nodes (Trefethen, Spectral Methods in MATLAB,
/// 2000, ch. 6 and 12): the interpolant of values at the nodes, integrated term by term in the
/// Chebyshev basis. For smooth integrands the error falls faster than any power of the node count,
/// which is what lets a step of the zero dynamics be computed from a few dozen evaluations.
#include <Eigen/Dense>

#include <cmath>
#include <stdexcept>

namespace gait::numerics {

/// The N + 1 Chebyshev–Gauss–Lobatto nodes on [0, length], increasing: s_j = length (1 − cos(π j / N)) / 2.
inline Eigen::VectorXd chebyshev_lobatto_nodes(int intervals, double length) {
  if (intervals < 1) throw std::invalid_argument("chebyshev_lobatto_nodes: intervals must be >= 1");
  const double pi = std::acos(-1.0);
  Eigen::VectorXd s(intervals + 1);
  for (int j = 0; j <= intervals; ++j) s[j] = 0.5 * length * (1.0 - std::cos(pi * j / intervals));
  // The cosine leaves the far end at length (1 − 1e-16): make the ends exact.
  s[0] = 0.0;
  s[intervals] = length;
  return s;
}

/// Cumulative integration matrix Q ((N + 1) × (N + 1)) on the nodes of chebyshev_lobatto_nodes:
/// (Q f)_j = ∫₀^{s_j} p(s) ds, p the degree-N interpolant of the values f at the nodes. It is
/// exact for polynomials of degree ≤ N; its last row holds the Clenshaw–Curtis weights of ∫₀^length.
inline Eigen::MatrixXd chebyshev_cumulative_integration(int intervals, double length) {
  if (intervals < 1) throw std::invalid_argument("chebyshev_cumulative_integration: intervals must be >= 1");
  const int N = intervals;
  const double pi = std::acos(-1.0);
  // On x ∈ [−1, 1] with x_j = −cos(π j / N) = cos(π (N − j) / N): T_k(x_j) = cos(k π (N − j) / N).
  auto chebyshev_at_node = [&](int k, int j) { return std::cos(k * pi * (N - j) / N); };
  Eigen::MatrixXd Q(N + 1, N + 1);
  Eigen::VectorXd a(N + 3), b(N + 2);
  for (int column = 0; column <= N; ++column) {
    // Interpolation coefficients of the unit vector e_column: a_k = (2/N) Σ″_j f_j T_k(x_j), with
    // the end terms of the sum and a_0, a_N halved.
    a.setZero();
    const double end_factor = (column == 0 || column == N) ? 0.5 : 1.0;
    for (int k = 0; k <= N; ++k) a[k] = 2.0 / N * end_factor * chebyshev_at_node(k, column);
    a[0] *= 0.5;
    a[N] *= 0.5;
    // Antiderivative: ∫T_0 = T_1, ∫T_1 = T_2/4, ∫T_k = T_{k+1}/(2(k+1)) − T_{k−1}/(2(k−1)), so
    // b_k = (c_{k−1} a_{k−1} − a_{k+1}) / (2k), c_0 = 2, c_k = 1 otherwise.
    b.setZero();
    for (int k = 1; k <= N + 1; ++k) b[k] = ((k == 1 ? 2.0 : 1.0) * a[k - 1] - a[k + 1]) / (2.0 * k);
    double at_start = 0.0;  // the antiderivative at x = −1, where T_k = (−1)^k
    for (int k = 1; k <= N + 1; ++k) at_start += (k % 2 == 0 ? 1.0 : -1.0) * b[k];
    for (int j = 0; j <= N; ++j) {
      double value = 0.0;
      for (int k = 1; k <= N + 1; ++k) value += b[k] * chebyshev_at_node(k, j);
      // ds = (length / 2) dx.
      Q(j, column) = 0.5 * length * (value - at_start);
    }
  }
  return Q;
}

/// The degree-N interpolant of `values` (at the nodes of chebyshev_lobatto_nodes(N, length)) at
/// s, by the barycentric formula with weights (−1)^j, halved at both ends (Berrut & Trefethen,
/// SIAM Review 46, 2004): stable for any N, exact at the nodes.
inline double chebyshev_interpolate(const Eigen::VectorXd& values, double length, double s) {
  const int N = static_cast<int>(values.size()) - 1;
  if (N < 1) throw std::invalid_argument("chebyshev_interpolate: at least two values are needed");
  const Eigen::VectorXd nodes = chebyshev_lobatto_nodes(N, length);
  double numerator = 0.0, denominator = 0.0;
  for (int j = 0; j <= N; ++j) {
    const double difference = s - nodes[j];
    if (difference == 0.0) return values[j];
    const double weight = ((j % 2 == 0) ? 1.0 : -1.0) * ((j == 0 || j == N) ? 0.5 : 1.0) / difference;
    numerator += weight * values[j];
    denominator += weight;
  }
  return numerator / denominator;
}

}  // namespace gait::numerics
