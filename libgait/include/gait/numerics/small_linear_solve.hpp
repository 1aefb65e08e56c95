#pragma once
/// A small dense linear system A x = b in a scalar S (double or an Eigen::AutoDiffScalar).
#include <Eigen/Dense>

#include <cmath>
#include <utility>

#include "gait/control/bezier.hpp"

namespace gait::numerics {

/// Solves the square system by partial-pivot LU written out scalar by scalar, so that every
/// AutoDiff intermediate is materialised (Eigen's LU mixes unevaluated AutoDiff expressions).
/// Pivots are chosen by value. A singular A gives non-finite entries, not an exception: callers
/// inside a simulation or an NLP evaluation turn those into a failed step.
template <class S>
Eigen::Matrix<S, Eigen::Dynamic, 1> solve_small_system(Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> a,
                                                        Eigen::Matrix<S, Eigen::Dynamic, 1> b) {
  using control::detail::value_of;
  const Eigen::Index p = b.size();
  for (Eigen::Index k = 0; k < p; ++k) {
    Eigen::Index pivot = k;
    for (Eigen::Index i = k + 1; i < p; ++i)
      if (std::abs(value_of(a(i, k))) > std::abs(value_of(a(pivot, k)))) pivot = i;
    if (pivot != k) {
      a.row(k).swap(a.row(pivot));
      std::swap(b[k], b[pivot]);
    }
    const S inv = S(1.0 / a(k, k));
    for (Eigen::Index i = k + 1; i < p; ++i) {
      const S factor = S(a(i, k) * inv);
      for (Eigen::Index j = k + 1; j < p; ++j) {
        const S t = S(factor * a(k, j));
        a(i, j) = S(a(i, j) - t);
      }
      const S t = S(factor * b[k]);
      b[i] = S(b[i] - t);
    }
  }
  Eigen::Matrix<S, Eigen::Dynamic, 1> x(p);
  for (Eigen::Index k = p - 1; k >= 0; --k) {
    S sum = b[k];
    for (Eigen::Index j = k + 1; j < p; ++j) {
      const S t = S(a(k, j) * x[j]);
      sum = S(sum - t);
    }
    x[k] = S(sum / a(k, k));
  }
  return x;
}

}  // namespace gait::numerics
