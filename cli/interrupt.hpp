#pragma once
// Ctrl-C during a long solve: SIGINT only sets a flag that the solver's callbacks poll, so the
// solve stops at the next iteration and the best point is still written.
#include <atomic>

namespace gait::cli {

/// The process's interrupt flag, set by SIGINT while an InterruptGuard is alive.
std::atomic<bool>& interrupt_flag();

/// Clears the flag and installs the SIGINT handler; restores the previous disposition on exit.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

 private:
  void (*previous_)(int);
};

}  // namespace gait::cli
