#pragma once
/// A root of a scalar function inside a bracket [a, b] where it changes sign, by regula falsi with
/// the Illinois modification: a secant step inside the bracket, and when the same end moves twice
/// in a row the other end's value is halved, so that the bracket closes from both sides
/// (superlinear, never slower than bisection by much). Used where the function is smooth but each
/// evaluation costs something (an integrator's interpolant, an RK4 step): no derivative needed.
#include <algorithm>
#include <cmath>

namespace gait::numerics {

/// The final bracket of illinois_root. f(b) has the sign f had at the initial b (or is zero), so
/// a caller that needs a point past the root (a guard just crossed) takes b; `last` is the last
/// point evaluated, the best estimate of the root itself.
struct RootBracket {
  double a = 0.0, b = 0.0;
  double last = 0.0;
};

/// f(a) = fa and f(b) = fb must have opposite signs. Stops when |b − a| ≤ x_tolerance, f is zero
/// at the new point, |f(b)| < f_tolerance, or after max_iterations evaluations.
template <class F>
RootBracket illinois_root(F&& f, double a, double b, double fa, double fb, double x_tolerance, double f_tolerance,
                          int max_iterations) {
  RootBracket out{a, b, 0.5 * (a + b)};
  int moved = 0;  // +1: a moved last, −1: b moved last
  for (int iteration = 0; iteration < max_iterations && std::abs(b - a) > x_tolerance; ++iteration) {
    double c = fa == fb ? 0.5 * (a + b) : b - fb * (b - a) / (fb - fa);
    if (!(c > std::min(a, b) && c < std::max(a, b))) c = 0.5 * (a + b);  // round-off outside the bracket
    const double fc = f(c);
    out.last = c;
    if (fc == 0.0) {
      b = c;
      break;
    }
    if ((fc > 0.0) == (fb > 0.0)) {
      b = c;
      fb = fc;
      if (moved == -1) fa *= 0.5;
      moved = -1;
    } else {
      a = c;
      fa = fc;
      if (moved == +1) fb *= 0.5;
      moved = +1;
    }
    if (std::abs(fb) < f_tolerance) break;
  }
  out.a = a;
  out.b = b;
  return out;
}

}  // namespace gait::numerics
