# `rhecs batch`: batch files, their runs, results, summaries and plots. A library of the tool's
# (not of core: plugins never need it), so that the tests can drive it without the tool.
add_library(rhecs_batch STATIC batch.cpp plots.cpp program.cpp report.cpp slurm_batch.cpp)
target_include_directories(rhecs_batch PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(rhecs_batch PUBLIC rhecs_core PRIVATE yaml-cpp TBB::tbb)

# Issue 18: `rhecs batch FILE --mpi` under mpirun (Debian's OpenMPI: libopenmpi-dev, openmpi-bin).
# Its C API from C++: the deprecated C++ bindings left out.
set(MPI_CXX_SKIP_MPICXX ON)
find_package(MPI COMPONENTS CXX)
if(NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "MPI (Debian's libopenmpi-dev) is needed for rhecs batch --mpi: bash .ci/deps installs it")
endif()
add_library(rhecs_batch_mpi STATIC mpi_batch.cpp)
target_link_libraries(rhecs_batch_mpi PUBLIC rhecs_batch PRIVATE MPI::MPI_CXX)
