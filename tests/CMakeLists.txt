include(GoogleTest)

set(RHECS_TEST_PLUGIN_DIR "${PROJECT_BINARY_DIR}/tests/plugins")
set(RHECS_BAD_PLUGIN_DIR "${PROJECT_BINARY_DIR}/tests/bad_plugins")

# The probe the test stages report to, shared by the test plugin and the test programs.
add_library(rhecs_test_probe SHARED plugins/probe.cpp)
target_include_directories(rhecs_test_probe PUBLIC plugins)

rhecs_add_plugin(rhecs_test SOURCES plugins/test_stages.cpp plugins/log_stages.cpp plugins/device_stages.cpp LIBRARIES rhecs_test_probe
                 OUTPUT_DIRECTORY "${RHECS_TEST_PLUGIN_DIR}")

# Plugins that must fail to load, each for its own reason.
add_library(not_a_plugin MODULE bad_plugins/not_a_plugin.cpp)
set_target_properties(not_a_plugin PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY "${RHECS_BAD_PLUGIN_DIR}")
rhecs_add_plugin(wrong_abi SOURCES bad_plugins/wrong_abi.cpp OUTPUT_DIRECTORY "${RHECS_BAD_PLUGIN_DIR}")
rhecs_add_plugin(duplicate SOURCES bad_plugins/duplicate.cpp OUTPUT_DIRECTORY "${RHECS_BAD_PLUGIN_DIR}")
configure_file(bad_plugins/garbage.so.in "${RHECS_BAD_PLUGIN_DIR}/garbage.so" COPYONLY)

set(RHECS_TEST_DEFINITIONS
  RHECS_TEST_PLUGIN_DIR="${RHECS_TEST_PLUGIN_DIR}"
  RHECS_BAD_PLUGIN_DIR="${RHECS_BAD_PLUGIN_DIR}"
  RHECS_PLUGIN_DIR="${RHECS_BUILD_PLUGIN_DIR}"
  RHECS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RHECS_PROJECT_VERSION="${PROJECT_VERSION}"
  RHECS_BINARY="$<TARGET_FILE:rhecs>")

function(rhecs_test name)
  add_executable(${name} ${ARGN} ${PROJECT_SOURCE_DIR}/tests/unit/leak_check_at_exit.cpp)
  target_link_libraries(${name} PRIVATE rhecs_core rhecs_test_probe GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE ${RHECS_TEST_DEFINITIONS})
  add_dependencies(${name} rhecs_test rhecs_signal not_a_plugin wrong_abi duplicate rhecs)
  # A test's time limit: 120 s, or ${name}_timeout_s (set before the call) for a slower program.
  set(timeout_s 120)
  if(DEFINED ${name}_timeout_s)
    set(timeout_s ${${name}_timeout_s})
  endif()
  # ${name}_environment (set before the call): ENVIRONMENT_MODIFICATION entries for its tests.
  set(environment "")
  if(DEFINED ${name}_environment)
    set(environment ENVIRONMENT_MODIFICATION "${${name}_environment}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT ${timeout_s} ${environment})
endfunction()

rhecs_test(test_engine_unit unit/test_text.cpp unit/test_validation.cpp unit/test_plugins.cpp unit/test_engine.cpp)
target_include_directories(test_engine_unit PRIVATE "${PROJECT_SOURCE_DIR}/core/src")
target_link_libraries(test_engine_unit PRIVATE nlohmann_json::nlohmann_json TBB::tbb)
# Its validation tests check pipelines of the project's own stages (helpers.hpp loads them all).
add_dependencies(test_engine_unit rhecs_control rhecs_eval rhecs_geometry rhecs_io rhecs_sim rhecs_vision)
rhecs_test(test_batch unit/test_batch.cpp unit/test_batch_plots.cpp)
target_link_libraries(test_batch PRIVATE rhecs_batch)
# Issue 18: mpirun -n 3 rhecs batch FILE --mpi (OpenMPI), its hand-out, a dead rank and --resume.
set(test_mpi_batch_timeout_s 240)
# Under ASan: OpenMPI's own allocations are suppressed by the OpenMPI functions in their stacks
# (.ci/lsan.supp), which only the slow unwinder reaches through its libraries.
set(test_mpi_batch_environment "ASAN_OPTIONS=string_append::fast_unwind_on_malloc=0")
rhecs_test(test_mpi_batch integration/test_mpi_batch.cpp)
target_link_libraries(test_mpi_batch PRIVATE rhecs_batch)
# Issue 18: rhecs batch FILE --slurm against a one-node Slurm the test starts (munged, slurmctld, slurmd).
set(test_slurm_batch_timeout_s 300)
rhecs_test(test_slurm_batch integration/test_slurm_batch.cpp)
target_link_libraries(test_slurm_batch PRIVATE rhecs_batch)
rhecs_test(test_cli integration/test_cli.cpp)
target_link_libraries(test_cli PRIVATE nlohmann_json::nlohmann_json)
# Issue 18: the packet codec of a pipeline split across processes (plugins/net/packet_codec.hpp).
rhecs_test(test_net unit/test_net_codec.cpp)
target_link_libraries(test_net PRIVATE rhecs_net_codec nlohmann_json::nlohmann_json)
# Issue 18: net.publish → net.subscribe over ZeroMQ on 127.0.0.1, and a bare socket's messages.
rhecs_test(test_net_transport integration/test_net_transport.cpp)
target_link_libraries(test_net_transport PRIVATE rhecs_net_link)
add_dependencies(test_net_transport rhecs_net)
add_executable(bench_net bench/bench_net.cpp)
target_link_libraries(bench_net PRIVATE rhecs_net_link benchmark::benchmark)
# Issue 17: what the live view gathers of a run (apps/rhecs/view/view_watcher.hpp).
rhecs_test(test_view unit/test_view.cpp)
target_link_libraries(test_view PRIVATE rhecs_view)

# Issue 17: the live view and the batch report in a real browser, Debian's headless chromium
# driven by playwright-core (tests/browser/package.json; bash .ci/deps installs it with npm ci):
# Node.js's own test runner runs each file against the tool just built. A screenshot of the live
# view is kept in test-artifacts/.
find_program(RHECS_NODE node)
if(NOT RHECS_NODE)
  message(FATAL_ERROR "Node.js (node, 20 or later) is needed for the browser tests: bash .ci/deps installs it")
endif()
foreach(browser_test live_view view_access report)
  add_test(NAME browser.${browser_test} COMMAND ${RHECS_NODE} --test ${PROJECT_SOURCE_DIR}/tests/browser/${browser_test}.test.mjs
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(browser.${browser_test} PROPERTIES TIMEOUT 180
    ENVIRONMENT "RHECS_BINARY=$<TARGET_FILE:rhecs>;RHECS_BUILD_DIR=${PROJECT_BINARY_DIR};RHECS_ARTIFACT_DIR=${PROJECT_BINARY_DIR}/test-artifacts")
endforeach()
rhecs_test(test_domain unit/test_calibration_formats.cpp unit/test_camera_model.cpp unit/test_kinematics.cpp unit/test_stereo_rig.cpp unit/test_triangulation.cpp
  unit/test_control.cpp unit/test_tsai_calibration.cpp unit/test_system_calibration.cpp unit/test_taught_place.cpp)
# rhecs_sim_model: the system calibration's study draws the simulator's own calibration errors.
target_link_libraries(test_domain PRIVATE rhecs_geometry_model rhecs_sim_model opencv_calib3d opencv_imgproc opencv_imgcodecs)
# Issue 14: Tsai's calibration on OpenCV's sample chessboard views (Debian's opencv-doc), against
# calibrateCamera on the same corners; the test is skipped where the images are not installed.
target_compile_definitions(test_domain PRIVATE RHECS_OPENCV_SAMPLES="/usr/share/doc/opencv-doc/examples/data")

# Issue 14: `rhecs calibrate` on opencv-doc's chessboard pairs, against OpenCV's stereo_calib
# sample procedure and the board's square size; skipped where the images are not installed.
rhecs_test(test_calibrate integration/test_calibrate.cpp)
target_link_libraries(test_calibrate PRIVATE rhecs_calibrate opencv_calib3d opencv_imgproc opencv_imgcodecs)
target_compile_definitions(test_calibrate PRIVATE RHECS_OPENCV_SAMPLES="/usr/share/doc/opencv-doc/examples/data")

# Issue 14: the simulator's rendered board views (pipelines/sim_calibration_views.yaml) calibrated
# by the tool and by Tsai's method, against the simulator's true rig.
rhecs_test(test_calibrate_sim integration/test_calibrate_sim.cpp)
target_link_libraries(test_calibrate_sim PRIVATE rhecs_calibrate rhecs_sim_model opencv_calib3d opencv_imgproc opencv_imgcodecs)
add_dependencies(test_calibrate_sim rhecs_sim rhecs_io)

# A plugin built out of tree against the installed package, run by the installed tool.
add_test(NAME out_of_tree_plugin
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBUILD_DIR=${PROJECT_BINARY_DIR}
          -DWORK_DIR=${PROJECT_BINARY_DIR}/out_of_tree -DGENERATOR=${CMAKE_GENERATOR}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree/run_test.cmake)
set_tests_properties(out_of_tree_plugin PROPERTIES TIMEOUT 300)

add_executable(bench_engine bench/bench_engine.cpp)
target_link_libraries(bench_engine PRIVATE rhecs_core benchmark::benchmark)
target_compile_definitions(bench_engine PRIVATE ${RHECS_TEST_DEFINITIONS})
add_dependencies(bench_engine rhecs_test)

# The pick-and-place's perception and control on a recording: the engine against a plain loop.
add_executable(bench_loop bench/bench_loop.cpp)
target_link_libraries(bench_loop PRIVATE rhecs_core benchmark::benchmark)
target_compile_definitions(bench_loop PRIVATE ${RHECS_TEST_DEFINITIONS})
add_dependencies(bench_loop rhecs_sim rhecs_vision rhecs_geometry rhecs_eval rhecs_control rhecs_io)

add_executable(bench_sim bench/bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE rhecs_sim_model TBB::tbb benchmark::benchmark)

add_executable(bench_io bench/bench_io.cpp)
target_link_libraries(bench_io PRIVATE rhecs_sim_model rhecs_image_mat opencv_core opencv_imgcodecs opencv_videoio benchmark::benchmark)

rhecs_test(test_sim unit/test_sim.cpp)
target_link_libraries(test_sim PRIVATE rhecs_sim_model)

rhecs_test(test_sim_pipelines integration/test_sim_pipelines.cpp)
target_link_libraries(test_sim_pipelines PRIVATE opencv_core opencv_imgcodecs)
add_dependencies(test_sim_pipelines rhecs_sim rhecs_io)

# It runs sim_track (120 frames, rendered 6×6) three times: ~10 s in Release, several times that under ASan.
set(test_playback_timeout_s 300)
rhecs_test(test_playback integration/test_playback.cpp)
target_link_libraries(test_playback PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(test_playback rhecs_sim rhecs_io rhecs_vision rhecs_geometry rhecs_eval)

rhecs_test(test_perception integration/test_perception.cpp)
add_dependencies(test_perception rhecs_sim rhecs_vision rhecs_geometry rhecs_eval)
# The backlash tests run 10 pick-and-places each: ~20 s in Release, over 120 s under ASan on 2 cores.
set(test_pick_place_timeout_s 900)
rhecs_test(test_pick_place integration/test_pick_place.cpp)
add_dependencies(test_pick_place rhecs_sim rhecs_vision rhecs_geometry rhecs_eval rhecs_control)

add_executable(bench_vision bench/bench_vision.cpp)
target_link_libraries(bench_vision PRIVATE rhecs_vision_model rhecs_geometry_model rhecs_sim_model benchmark::benchmark)
# The vpDot2 comparison, only where ViSP is installed: it is a peer to measure, not a dependency.
# Debian's libvisp-blob-dev ships no CMake or pkg-config file (libvisp-dev does): then its header
# and libraries are looked for directly. CI installs it (.ci/deps), so there it must be found.
find_package(VISP QUIET COMPONENTS visp_core visp_blob)
if(NOT VISP_FOUND)
  find_path(RHECS_VISP_INCLUDE_DIR visp3/blob/vpDot2.h PATH_SUFFIXES ${CMAKE_LIBRARY_ARCHITECTURE})
  find_library(RHECS_VISP_BLOB_LIBRARY visp_blob)
  find_library(RHECS_VISP_CORE_LIBRARY visp_core)
  if(RHECS_VISP_INCLUDE_DIR AND RHECS_VISP_BLOB_LIBRARY AND RHECS_VISP_CORE_LIBRARY)
    set(VISP_FOUND TRUE)
    set(VISP_INCLUDE_DIRS ${RHECS_VISP_INCLUDE_DIR})
    set(VISP_LIBRARIES ${RHECS_VISP_BLOB_LIBRARY} ${RHECS_VISP_CORE_LIBRARY})
  endif()
endif()
if(NOT VISP_FOUND AND "$ENV{CI}" STREQUAL "true")
  message(FATAL_ERROR "CI: ViSP's vpDot2 (libvisp-blob-dev, .ci/deps) not found: the real-image tests need it")
endif()
set(visp_image_dir /usr/share/visp-images-data/ViSP-images)
if(VISP_FOUND)
  add_library(bench_visp_dot2 STATIC bench/visp_dot2.cpp)
  set_target_properties(bench_visp_dot2 PROPERTIES CXX_STANDARD 17)  # ViSP 3.5's headers are not C++20
  target_include_directories(bench_visp_dot2 SYSTEM PRIVATE ${VISP_INCLUDE_DIRS})
  target_link_libraries(bench_visp_dot2 PRIVATE ${VISP_LIBRARIES})
  target_compile_definitions(bench_vision PRIVATE RHECS_HAVE_VISP)
  target_link_libraries(bench_vision PRIVATE bench_visp_dot2)
endif()

rhecs_test(test_vision unit/test_vision.cpp unit/test_corner_tracker.cpp unit/test_vision_real.cpp unit/test_component_fill.cpp)
target_link_libraries(test_vision PRIVATE rhecs_vision_model rhecs_sim_model)
# Issue 13: tracking on real sequences (visp-images-data), against vpDot2 where ViSP is found.
target_compile_definitions(test_vision PRIVATE RHECS_VISP_IMAGES="${visp_image_dir}")
if(VISP_FOUND)
  target_compile_definitions(test_vision PRIVATE RHECS_HAVE_VISP)
  target_link_libraries(test_vision PRIVATE bench_visp_dot2)
endif()

# Issue 11: the documents cite only what the repository holds (the paper, domain/README.md §N),
# and every domain/README.md section they cite exists.
add_test(NAME docs_cite_what_the_repository_holds
         COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/docs_check.cmake)

# Issue 12: an hour of realtime pick-and-place in one process (not in CI: see the README).
add_executable(soak bench/soak.cpp)
target_link_libraries(soak PRIVATE rhecs_core CLI11::CLI11)
target_compile_definitions(soak PRIVATE ${RHECS_TEST_DEFINITIONS})
add_dependencies(soak rhecs_sim rhecs_vision rhecs_geometry rhecs_eval rhecs_control)

rhecs_test(test_camera unit/test_camera.cpp)
target_link_libraries(test_camera PRIVATE rhecs_camera_model opencv_videoio opencv_imgcodecs)

add_executable(bench_camera bench/bench_camera.cpp)
target_link_libraries(bench_camera PRIVATE rhecs_core opencv_core opencv_imgcodecs opencv_videoio benchmark::benchmark)
target_compile_definitions(bench_camera PRIVATE ${RHECS_TEST_DEFINITIONS})
add_dependencies(bench_camera rhecs_camera)

rhecs_test(test_camera_pipelines integration/test_camera_pipelines.cpp)
target_link_libraries(test_camera_pipelines PRIVATE opencv_core opencv_imgcodecs)
add_dependencies(test_camera_pipelines rhecs_camera rhecs_io)

# Issue 15: the digital twin's cameras: the simulator's views published by io.stream_out (raw
# frames over TCP on 127.0.0.1) from one `rhecs run`, read by camera.stereo in another, pixel
# for pixel; the publisher killed or frozen, a port in use, a bad pipeline; the stream's latency.
rhecs_test(test_camera_stream integration/test_camera_stream.cpp)
target_link_libraries(test_camera_stream PRIVATE rhecs_camera_model rhecs_io_stream opencv_core opencv_imgcodecs)
add_dependencies(test_camera_stream rhecs_camera rhecs_io rhecs_sim)

# Issue 14: the system calibration in simulation, recording → `rhecs calibrate system` → reach
# (one recording of 27 grid poses before the visibility cut, two reaches).
set(test_system_calibration_timeout_s 600)
rhecs_test(test_system_calibration integration/test_system_calibration.cpp)
add_dependencies(test_system_calibration rhecs_sim rhecs_vision rhecs_geometry rhecs_eval rhecs_control rhecs_io)

# Issue 15: Dynamixel Protocol 2.0 against the e-manual's packets, and the decoder on streams of garbage.
rhecs_test(test_dynamixel unit/test_dynamixel_protocol.cpp unit/test_dynamixel_bus.cpp)
target_link_libraries(test_dynamixel PRIVATE rhecs_dynamixel_protocol)

# Issue 15: a frame's servo traffic (sync write + sync read of 3 servos) over a real pty.
add_executable(bench_dynamixel bench/bench_dynamixel.cpp)
target_link_libraries(bench_dynamixel PRIVATE rhecs_dynamixel_protocol benchmark::benchmark Threads::Threads)

# Issue 15: the twin and the rig in two processes (real-time runs of some seconds each).
set(test_twin_timeout_s 300)
rhecs_test(test_twin integration/test_twin.cpp)
# rhecs_dynamixel_protocol: a test speaks to the twin's servos itself, as ServoGroup does.
target_link_libraries(test_twin PRIVATE nlohmann_json::nlohmann_json rhecs_dynamixel_protocol)
add_dependencies(test_twin rhecs_sim rhecs_dynamixel rhecs_camera rhecs_io rhecs_vision rhecs_geometry rhecs_eval rhecs_control)

if(NOT RHECS_BUILD_BENCHMARKS)
  set_target_properties(bench_engine bench_loop bench_sim bench_io bench_vision soak bench_camera bench_dynamixel bench_net
                        PROPERTIES EXCLUDE_FROM_ALL ON)
endif()
