#pragma once
// Happens-before that ThreadSanitizer cannot see, stated where rhecs relies on it. oneTBB's
// scheduler (libtbb.so) is built by Debian without TSan, so the order a task spawn, a flow-graph
// edge or the end of a parallel section gives is invisible to it, and every hand-over across
// one is reported as a race. Code that hands data across such an order calls
// `happensBefore(&token)` after writing and `happensAfter(&token)` before reading, on the same
// token; what TSan still reports is then a real race. Outside a TSan build both are empty.

#if defined(__SANITIZE_THREAD__)
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace rhecs {

inline void happensBefore([[maybe_unused]] const void* token) {
#if defined(__SANITIZE_THREAD__)
  __tsan_release(const_cast<void*>(token));
#endif
}

inline void happensAfter([[maybe_unused]] const void* token) {
#if defined(__SANITIZE_THREAD__)
  __tsan_acquire(const_cast<void*>(token));
#endif
}

}  // namespace rhecs
