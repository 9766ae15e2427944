#pragma once
#include <atomic>

namespace rhecs {

/// While alive, SIGINT (Ctrl-C) sets a flag instead of killing the process, so a run can stop
/// cleanly. A second Ctrl-C kills as usual.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;
  const std::atomic<bool>& flag() const;
  bool interrupted() const { return flag().load(); }
};

}  // namespace rhecs
