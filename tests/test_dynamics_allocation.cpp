// The double-precision algorithms allocate nothing once Data is built. Eigen allocates with
// std::malloc, not operator new, so this executable interposes glibc's malloc family (and thus
// operator new, which calls malloc) with counting wrappers around glibc's own __libc_ entry
// points, then calls every algorithm on every model.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstddef>
#include <random>

#include "gait/dynamics/algorithms.hpp"
#include "model_factory.hpp"

namespace {
std::atomic<long> allocations{0};
std::atomic<bool> counting{false};
[[maybe_unused]] void count() {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
// AddressSanitizer owns malloc; the counters stay at zero and the tests below skip.
#define GAIT_COUNTING_MALLOC 0
#else
#define GAIT_COUNTING_MALLOC 1
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t size) {
  count();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) {
  count();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) {
  count();
  return __libc_realloc(p, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
  count();
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  count();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  count();
  *out = __libc_memalign(alignment, size);
  return *out == nullptr ? 12 /* ENOMEM */ : 0;
}
void free(void* p) { __libc_free(p); }
}
#endif

namespace {

namespace dyn = gait::dynamics;

/// Counts the operator new calls made while f runs.
template <class F>
long allocations_during(F&& f) {
  allocations = 0;
  counting = true;
  f();
  counting = false;
  return allocations.load();
}

TEST(DynamicsAllocation, CountingWorks) {
  if (!GAIT_COUNTING_MALLOC) GTEST_SKIP() << "malloc is owned by AddressSanitizer";
  // The counter must see Eigen's and operator new's allocations, or the zeros below prove nothing.
  EXPECT_GE(allocations_during([] {
              Eigen::VectorXd big(1000);
              big.setOnes();
              ASSERT_EQ(big.sum(), 1000.0);
            }),
            1);
  EXPECT_GE(allocations_during([] {
              auto* p = new std::vector<double>(100, 1.0);
              delete p;
            }),
            1);
  // ... and those made inside libgait: integrate returns a new vector.
  const auto model = gait::test::rabbit_model();
  const Eigen::VectorXd q = gait::dynamics::neutral_configuration(model);
  const Eigen::VectorXd v = Eigen::VectorXd::Ones(model.nv());
  double sink = 0.0;
  EXPECT_GE(allocations_during([&] { sink += gait::dynamics::integrate(model, q, v, 0.1)[0]; }), 1);
  EXPECT_NEAR(sink, 0.1, 1e-15);
}

TEST(DynamicsAllocation, DoubleAlgorithmsAllocateNothing) {
  if (!GAIT_COUNTING_MALLOC) GTEST_SKIP() << "malloc is owned by AddressSanitizer";
  std::mt19937 rng(5u);
  for (const auto& [name, model] : gait::test::all_models()) {
    SCOPED_TRACE(name);
    dyn::Data<double> data(model);
    const Eigen::VectorXd q = gait::test::random_configuration(model, rng);
    const Eigen::VectorXd v = gait::test::random_tangent(model, rng);
    const Eigen::VectorXd a = gait::test::random_tangent(model, rng);
    Eigen::Matrix<double, 3, Eigen::Dynamic> Jp(3, model.nv());
    Eigen::Matrix<double, 6, Eigen::Dynamic> Jb(6, model.nv());
    double sink = 0.0;
    EXPECT_EQ(allocations_during([&] { dyn::forward_kinematics(model, data, q); }), 0) << "forward_kinematics(q)";
    EXPECT_EQ(allocations_during([&] { dyn::forward_kinematics(model, data, q, v); }), 0) << "forward_kinematics(q, v)";
    EXPECT_EQ(allocations_during([&] { dyn::forward_kinematics(model, data, q, v, a); }), 0) << "forward_kinematics(q, v, a)";
    EXPECT_EQ(allocations_during([&] { sink += dyn::rnea(model, data, q, v, a)[0]; }), 0) << "rnea";
    EXPECT_EQ(allocations_during([&] { sink += dyn::nonlinear_effects(model, data, q, v)[0]; }), 0) << "nle";
    EXPECT_EQ(allocations_during([&] { sink += dyn::crba(model, data, q)(0, 0); }), 0) << "crba";
    EXPECT_EQ(allocations_during([&] { sink += dyn::aba(model, data, q, v, a)[0]; }), 0) << "aba";
    EXPECT_EQ(allocations_during([&] { sink += dyn::kinetic_energy(model, data, q, v); }), 0) << "kinetic_energy";
    EXPECT_EQ(allocations_during([&] { sink += dyn::potential_energy(model, data, q); }), 0) << "potential_energy";
    EXPECT_EQ(allocations_during([&] { sink += dyn::center_of_mass(model, data, q).x(); }), 0) << "center_of_mass";
    EXPECT_EQ(allocations_during([&] {
                for (int p = 0; p < model.num_points(); ++p) {
                  dyn::point_jacobian(model, data, q, p, Jp);
                  sink += dyn::point_jdot_v(model, data, q, v, p).x();
                  sink += dyn::point_position(model, data, p).x() + dyn::point_velocity(model, data, p).x() +
                          dyn::point_acceleration(model, data, p).x();
                }
              }),
              0)
        << "point functions";
    EXPECT_EQ(allocations_during([&] {
                for (int b = 0; b < model.num_bodies(); ++b) dyn::body_jacobian(model, data, q, b, Jb);
              }),
              0)
        << "body_jacobian";
    EXPECT_TRUE(std::isfinite(sink));
  }
}

}  // namespace
