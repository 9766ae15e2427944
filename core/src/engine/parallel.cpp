#include "rhecs/engine/parallel.hpp"

#include "rhecs/engine/happens_before.hpp"

#include <oneapi/tbb/parallel_invoke.h>
#include <oneapi/tbb/task_arena.h>

#include <exception>

namespace rhecs::detail {
namespace {

/// One view's task. A named functor, not a lambda, so that it can name its own address (in a
/// register, no read needed) as the token of its hand-over: parallel_invoke spawns and joins
/// inside libtbb, which ThreadSanitizer cannot see (happens_before.hpp).
struct ViewTask {
  void (*call)(const void* view, int i);
  const void* view;
  int i;
  mutable std::exception_ptr failed;  // parallel_invoke takes const functors

  void operator()() const {
    happensAfter(this);
    try {
      call(view, i);
    } catch (...) {
      failed = std::current_exception();
    }
    happensBefore(this);
  }
};

}  // namespace

void forBothViews(void (*call)(const void* view, int i), const void* view) {
  ViewTask one{call, view, 0, {}}, two{call, view, 1, {}};
  // Their addresses escape here, so both are built before the hand-over is stated.
  happensBefore(&one);
  happensBefore(&two);
  // parallel_invoke keeps references to them: the worker calls `two` itself, no copy.
  tbb::this_task_arena::isolate([&] { tbb::parallel_invoke(one, two); });
  happensAfter(&one);
  happensAfter(&two);
  if (one.failed) std::rethrow_exception(one.failed);
  if (two.failed) std::rethrow_exception(two.failed);
}

}  // namespace rhecs::detail
