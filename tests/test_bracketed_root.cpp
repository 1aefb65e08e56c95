// Regula falsi with the Illinois modification (gait/numerics/bracketed_root.hpp) on functions
// whose roots are known in closed form, including the one-sided curvature that stalls plain
// regula falsi, and the side of the final bracket the callers rely on.
#include <gtest/gtest.h>

#include <cmath>

#include "gait/numerics/bracketed_root.hpp"

namespace {

using gait::numerics::illinois_root;

TEST(BracketedRoot, FindsTheRootOfACubicWithOneSidedCurvatureInFewEvaluations) {
  // x³ − 2 on [0, 2]: convex over the whole bracket, so plain regula falsi keeps one end fixed and
  // converges linearly; the Illinois halving restores superlinear convergence.
  int evaluations = 0;
  const auto f = [&](double x) {
    ++evaluations;
    return x * x * x - 2.0;
  };
  const auto r = illinois_root(f, 0.0, 2.0, -2.0, 6.0, 1e-14, 0.0, 100);
  EXPECT_NEAR(r.last, std::cbrt(2.0), 1e-13);
  EXPECT_LT(evaluations, 20);
}

TEST(BracketedRoot, TheFinalBracketKeepsTheSignOfEachEnd) {
  // cos x − x changes sign once on [0, 1] (root 0.739085133215161): b stays on the negative side,
  // where the initial b was, a on the positive side.
  const auto f = [](double x) { return std::cos(x) - x; };
  const double root = 0.7390851332151607;
  const auto r = illinois_root(f, 0.0, 1.0, 1.0, std::cos(1.0) - 1.0, 1e-12, 0.0, 100);
  EXPECT_LE(f(r.b), 0.0);
  EXPECT_GE(f(r.a), 0.0);
  EXPECT_NEAR(r.b, root, 1e-12);
  EXPECT_NEAR(r.last, root, 1e-12);
}

TEST(BracketedRoot, StopsOnTheValueToleranceAndOnTheIterationLimit) {
  const auto f = [](double x) { return x - 0.3; };
  // A line: the first secant step lands on the root (to round-off).
  const auto exact = illinois_root(f, 0.0, 1.0, -0.3, 0.7, 0.0, 1e-12, 100);
  EXPECT_NEAR(exact.last, 0.3, 1e-15);
  int evaluations = 0;
  const auto g = [&](double x) {
    ++evaluations;
    return std::atan(x - 0.3);
  };
  const auto capped = illinois_root(g, -10.0, 10.0, g(-10.0), g(10.0), 0.0, 0.0, 3);
  EXPECT_EQ(evaluations, 2 + 3);
  EXPECT_GT(std::abs(capped.b - capped.a), 0.0);
}

}  // namespace
