# `rhecs batch`: batch files, their runs, results, summaries and plots. A library of the tool's
# (not of core: plugins never need it), so that the tests can drive it without the tool.
add_library(rhecs_batch STATIC batch.cpp plots.cpp report.cpp)
target_include_directories(rhecs_batch PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(rhecs_batch PUBLIC rhecs_core PRIVATE yaml-cpp TBB::tbb)
