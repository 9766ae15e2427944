// Under LeakSanitizer (the CI's sanitizer build): the leak check runs at the start of the
// process's exit, before the libraries' exit-time teardown. GCC 12's LeakSanitizer reads
// glibc 2.36's dynamic TLS of dlopen'ed libraries (the plugins, OpenCV's video I/O) wrongly once
// that teardown has begun: its tracer crashed ("Tracer caught signal 11") after a test had
// passed, in one test process in three. Checked here, the leaks are the same and the check
// sound; LeakSanitizer checks once per process, so its own check at exit then does nothing.
#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/lsan_interface.h>

#include <cstdlib>

namespace {
const int registered = [] {
  // Exit handlers run in reverse order of registration: this one, registered after
  // LeakSanitizer's own (at its start-up), runs before it and before static destructors that
  // were registered earlier.
  std::atexit([] { __lsan_do_leak_check(); });
  return 0;
}();
}  // namespace
#endif
