#include "interrupt.hpp"

#include <csignal>

namespace gait::cli {
namespace {

// A signal handler can only reach static storage; std::atomic<bool> is lock-free, so storing to
// it is async-signal-safe.
std::atomic<bool> interrupted{false};
extern "C" void on_interrupt(int) { interrupted.store(true); }

}  // namespace

std::atomic<bool>& interrupt_flag() { return interrupted; }

InterruptGuard::InterruptGuard() {
  interrupted.store(false);
  previous_ = std::signal(SIGINT, on_interrupt);
}

InterruptGuard::~InterruptGuard() { std::signal(SIGINT, previous_ == SIG_ERR ? SIG_DFL : previous_); }

}  // namespace gait::cli
