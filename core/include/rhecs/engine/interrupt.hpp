#pragma once
#include <atomic>

namespace rhecs {

/// While alive, SIGINT (Ctrl-C) and SIGTERM (Slurm, systemd, docker stop) set flags instead of
/// killing the process, so that a run stops cleanly. The first asks for a stop: no new frame (or
/// batch run) starts, those in flight finish, every device is stopped safely. The second asks
/// for a stop at once: frames in flight are cut short (each stage finishes the call it is in),
/// devices are still stopped safely. A third kills as usual.
///
/// Once a signal has come the process is on its way out, so the destructor leaves the handler in
/// place: a second signal that arrives after the stop finished, while the results are printed and
/// the process exits, does not kill it halfway with a status that hides what it did.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;
  /// A stop was asked (the first signal).
  const std::atomic<bool>& flag() const;
  /// A stop at once was asked (the second signal).
  const std::atomic<bool>& urgentFlag() const;
  bool interrupted() const { return flag().load(); }
  /// The first signal received (SIGINT or SIGTERM); 0 when none.
  int signal() const;
  /// The exit status a process stopped by it reports: 128 + the signal (130, 143).
  int exitCode() const { return 128 + signal(); }
  /// A stop asked from inside the process (the live view's stop): taken as `signal` coming, so
  /// that it is the same stop as Ctrl-C's, a second one the same as a second Ctrl-C.
  static void request(int signal);
  /// "SIGINT", "SIGTERM".
  static const char* signalName(int signal);
};

}  // namespace rhecs
