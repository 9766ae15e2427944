#include "rhecs/engine/interrupt.hpp"

#include <csignal>

namespace rhecs {

namespace {
std::atomic<bool> g_interrupted{false};
struct sigaction g_previous {};

extern "C" void onSigint(int) {
  g_interrupted.store(true);
  // A second Ctrl-C takes the default action: the user insists.
  std::signal(SIGINT, SIG_DFL);
}
}  // namespace

InterruptGuard::InterruptGuard() {
  g_interrupted.store(false);
  struct sigaction sa {};
  sa.sa_handler = onSigint;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &g_previous);
}

InterruptGuard::~InterruptGuard() { sigaction(SIGINT, &g_previous, nullptr); }

const std::atomic<bool>& InterruptGuard::flag() const { return g_interrupted; }

}  // namespace rhecs
