// The integration hot path (right-hand side, Jacobian, sensitivity right-hand side, guards and the
// per-event jump) does not allocate: with a reused Simulator and recording off, the number of heap
// allocations of a run does not depend on how many steps or events it takes.
//
// This executable interposes malloc/calloc/realloc (glibc keeps the originals as __libc_*), so
// allocations made by CVODES (C malloc), Eigen (std::malloc) and the C++ runtime are all counted.
#include <gtest/gtest.h>

#include <string>

#include <cstddef>

#include "gait/sim/simulate.hpp"

// AddressSanitizer owns malloc itself; the count is then unavailable and the tests skip.
#if defined(__SANITIZE_ADDRESS__)
#define GAIT_COUNT_ALLOCATIONS 0
#else
#define GAIT_COUNT_ALLOCATIONS 1
#endif

namespace {
// The interposed allocator's counter: process-wide by necessity, touched only by this test body
// (single-threaded) between switching counting on and off.
long allocation_count = 0;
bool counting = false;
}  // namespace

#if GAIT_COUNT_ALLOCATIONS
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);

void* malloc(std::size_t size) {
  if (counting) ++allocation_count;
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  if (counting) ++allocation_count;
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) {
  if (counting) ++allocation_count;
  return __libc_realloc(pointer, size);
}
}
#endif

namespace {

using Eigen::MatrixXd;
using Eigen::RowVectorXd;
using Eigen::VectorXd;
using gait::sim::HybridSystem;
using gait::sim::SimulationOptions;
using gait::sim::StopCondition;
using gait::sim::StopReason;
using gait::sim::Transition;

// A damped oscillator (x1, x2) with p = (w, c, d): x1' = x2, x2' = -w^2 x1 - c x2. Its guard
// x1 - d (falling) kicks the velocity, x2+ = 1.2 x2, to keep the motion going, and switches to the
// other of two identical domains so that every event also re-initialises the guard set.
class KickedOscillator : public HybridSystem {
 public:
  int state_dim() const override { return 2; }
  int param_dim() const override { return 3; }
  int num_domains() const override { return 2; }
  void flow(int, double, const VectorXd& x, const VectorXd& p, VectorXd& xdot) const override {
    xdot << x[1], -p[0] * p[0] * x[0] - p[1] * x[1];
  }
  void flow_jacobians(int, double, const VectorXd& x, const VectorXd& p, MatrixXd& dfdx,
                      MatrixXd& dfdp) const override {
    dfdx << 0, 1, -p[0] * p[0], -p[1];
    dfdp << 0, 0, 0, -2 * p[0] * x[0], -x[1], 0;
  }
  int num_guards(int) const override { return 1; }
  void guards(int, double, const VectorXd& x, const VectorXd& p, VectorXd& g) const override { g[0] = x[0] - p[2]; }
  void guard_gradients(int, int, double, const VectorXd&, const VectorXd&, RowVectorXd& dgdx,
                       RowVectorXd& dgdp) const override {
    dgdx << 1, 0;
    dgdp << 0, 0, -1;
  }
  int guard_direction(int, int) const override { return gait::sim::GuardDirection::falling; }
  Transition transition(int domain, int) const override { return Transition::to(1 - domain); }
  void reset(int, int, const VectorXd& x, const VectorXd&, VectorXd& x_plus) const override {
    x_plus << x[0], 1.2 * x[1];
  }
  void reset_jacobians(int, int, const VectorXd&, const VectorXd&, MatrixXd& dx, MatrixXd& dp) const override {
    dx << 1, 0, 0, 1.2;
    dp.setZero();
  }
};

long allocations_of_run(gait::sim::Simulator& simulator, const StopCondition& stop, int* events, long* steps,
                        const MatrixXd* seeds = nullptr) {
  const VectorXd x0 = (VectorXd(2) << 1.0, 0.0).finished();
  const VectorXd p = (VectorXd(3) << 6.0, 0.2, 0.1).finished();
  allocation_count = 0;
  counting = true;
  const auto result = seeds != nullptr ? simulator.run(0, 0.0, x0, p, stop, *seeds) : simulator.run(0, 0.0, x0, p, stop);
  counting = false;
  EXPECT_TRUE(result.reached_stop()) << result.message;
  *events = result.num_events;
  *steps = result.stats.steps;
  return allocation_count;
}

TEST(SimAllocation, AllocationsDoNotGrowWithStepsOrEvents) {
  if (!GAIT_COUNT_ALLOCATIONS) GTEST_SKIP() << "allocation counting is unavailable under AddressSanitizer";
  const KickedOscillator model;
  // Seeded sensitivities along two directions of (x0, p).
  const MatrixXd seeds = (MatrixXd(5, 2) << 1.0, 0.0, 0.0, 0.5, 0.2, 0.0, 0.0, 1.0, 0.3, -0.4).finished();
  for (int variant = 0; variant < 6; ++variant) {
    const bool sensitivities = variant % 2 == 1 || variant >= 4, scanned = variant >= 2, seeded = variant >= 4;
    SimulationOptions options;
    options.sensitivities = sensitivities;
    options.record_trajectory = false;
    options.record_events = false;
    options.max_step = 0.01;  // many steps per event
    // Extrema of two state functions: new maxima and minima keep coming as the kicks pump the motion.
    if (scanned) options.extremum_rows = (MatrixXd(2, 2) << 1.0, 0.0, 0.3, 1.0).finished();
    if (seeded) options.sensitivity_directions = 2;
    const MatrixXd* seed = seeded ? &seeds : nullptr;
    gait::sim::Simulator simulator(model, options);
    int events_short = 0, events_long = 0;
    long steps_short = 0, steps_long = 0;
    allocations_of_run(simulator, StopCondition::at_time(1.0), &events_short, &steps_short, seed);  // warm-up
    const long short_run = allocations_of_run(simulator, StopCondition::at_time(2.0), &events_short, &steps_short, seed);
    const long long_run = allocations_of_run(simulator, StopCondition::at_time(12.0), &events_long, &steps_long, seed);
    SCOPED_TRACE(std::string(sensitivities ? "with sensitivities" : "without sensitivities") +
                 (scanned ? ", scanning for extrema" : "") + (seeded ? ", seeded" : ""));
    ASSERT_GT(events_long, events_short + 5);
    ASSERT_GT(steps_long, 5 * steps_short);
    EXPECT_EQ(long_run, short_run) << "allocations: " << short_run << " for " << steps_short << " steps and "
                                   << events_short << " events, " << long_run << " for " << steps_long
                                   << " steps and " << events_long << " events";
  }
}

// The counter itself works: recording a trajectory allocates as it grows.
TEST(SimAllocation, CounterSeesRecordingAllocations) {
  if (!GAIT_COUNT_ALLOCATIONS) GTEST_SKIP() << "allocation counting is unavailable under AddressSanitizer";
  const KickedOscillator model;
  SimulationOptions options;
  options.max_step = 0.01;
  gait::sim::Simulator simulator(model, options);
  int events = 0;
  long steps = 0;
  const long recorded = allocations_of_run(simulator, StopCondition::at_time(12.0), &events, &steps);
  EXPECT_GT(recorded, events);
}

}  // namespace
