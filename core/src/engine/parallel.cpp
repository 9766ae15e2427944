#include "rhecs/engine/parallel.hpp"

#include <oneapi/tbb/parallel_invoke.h>
#include <oneapi/tbb/task_arena.h>

#include <array>
#include <exception>

namespace rhecs {

void forBothViews(const std::function<void(int view)>& view) {
  std::array<std::exception_ptr, 2> failed;
  auto run = [&](int i) {
    try {
      view(i);
    } catch (...) {
      failed[static_cast<std::size_t>(i)] = std::current_exception();
    }
  };
  tbb::this_task_arena::isolate([&] { tbb::parallel_invoke([&] { run(0); }, [&] { run(1); }); });
  for (const std::exception_ptr& e : failed)
    if (e) std::rethrow_exception(e);
}

}  // namespace rhecs
