// A shared library without the rhecs entry point.
extern "C" int some_function() { return 42; }
