#include "rhecs/engine/interrupt.hpp"

#include <csignal>

namespace rhecs {

namespace {
std::atomic<bool> g_stop{false}, g_urgent{false};
std::atomic<int> g_first_signal{0}, g_count{0};
struct sigaction g_previous_int {}, g_previous_term {};

extern "C" void onSignal(int sig) {
  // Only async-signal-safe work here: lock-free atomics, and signal() for the third time.
  int expected = 0;
  g_first_signal.compare_exchange_strong(expected, sig);
  const int n = g_count.fetch_add(1) + 1;
  if (n == 1) g_stop.store(true);
  if (n == 2) g_urgent.store(true);
  if (n >= 2) std::signal(sig, SIG_DFL);  // the next one of this kind: the user insists
}
}  // namespace

InterruptGuard::InterruptGuard() {
  g_stop.store(false), g_urgent.store(false), g_first_signal.store(0), g_count.store(0);
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &g_previous_int);
  sigaction(SIGTERM, &sa, &g_previous_term);
}

InterruptGuard::~InterruptGuard() {
  if (g_count.load() > 0) return;  // stopping: see the class comment
  sigaction(SIGINT, &g_previous_int, nullptr);
  sigaction(SIGTERM, &g_previous_term, nullptr);
}

const std::atomic<bool>& InterruptGuard::flag() const { return g_stop; }
const std::atomic<bool>& InterruptGuard::urgentFlag() const { return g_urgent; }
int InterruptGuard::signal() const { return g_first_signal.load(); }

void InterruptGuard::request(int signal) { onSignal(signal); }

const char* InterruptGuard::signalName(int signal) {
  switch (signal) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    default: return "a signal";
  }
}

}  // namespace rhecs
