cmake_minimum_required(VERSION 3.22)
project(rhecs VERSION 0.2.0 DESCRIPTION "Stereo-vision robot hand-eye coordination" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RHECS_BUILD_TESTS "Build tests and benchmarks" ON)
# OFF: the benchmarks are left out of `all` (still built by name); the sanitizer builds of CI,
# whose time goes in compiling, run the tests only.
option(RHECS_BUILD_BENCHMARKS "Build the benchmarks with the tests" ON)
# address (ON means the same): ASan + UBSan; thread: ThreadSanitizer. fuzz (clang only): the
# libFuzzer targets in tests/fuzz, with ASan + UBSan.
set(RHECS_SANITIZE OFF CACHE STRING "OFF, address (or ON), thread, or fuzz")
set_property(CACHE RHECS_SANITIZE PROPERTY STRINGS OFF address ON thread fuzz)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra -Wpedantic)
string(TOLOWER "${RHECS_SANITIZE}" RHECS_SANITIZE_KIND)
if(RHECS_SANITIZE_KIND MATCHES "^(on|address|true|1)$")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(RHECS_SANITIZE_KIND STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
elseif(RHECS_SANITIZE_KIND STREQUAL "fuzz")
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RHECS_SANITIZE=fuzz needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Everything is instrumented for coverage; only the fuzz targets link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
elseif(NOT RHECS_SANITIZE_KIND MATCHES "^(off|false|0|)$")
  message(FATAL_ERROR "RHECS_SANITIZE=${RHECS_SANITIZE}: use OFF, address (or ON), thread or fuzz")
endif()

include(GNUInstallDirs)
set(RHECS_PLUGIN_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/rhecs/plugins")
set(RHECS_CMAKE_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/rhecs")

# Build-tree layout mirrors the install layout, so the tool finds its plugins the same way in both.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/lib")
set(RHECS_BUILD_PLUGIN_DIR "${PROJECT_BINARY_DIR}/lib/rhecs/plugins")

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")  # FindCivetWeb.cmake
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(cppzmq REQUIRED)  # ZeroMQ (libzmq3-dev) and its C++ header (cppzmq-dev): plugins/net
# Only the modules used are linked (each target names its own); the list is what the project needs.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d videoio)
find_package(Threads REQUIRED)
# io.stream_out publishes frames through GStreamer's appsrc (libgstreamer-plugins-base1.0-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(GSTREAMER_APP REQUIRED IMPORTED_TARGET gstreamer-app-1.0>=1.20)

add_subdirectory(core)
include(core/cmake/RhecsPlugin.cmake)
add_subdirectory(plugins)
add_subdirectory(apps)

if(RHECS_SANITIZE_KIND STREQUAL "fuzz")
  add_subdirectory(tests/fuzz)
elseif(RHECS_BUILD_TESTS)
  find_package(GTest REQUIRED)
  find_package(benchmark REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
