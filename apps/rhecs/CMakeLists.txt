add_subdirectory(batch)
add_subdirectory(calibrate)
add_subdirectory(view)
add_executable(rhecs main.cpp cli.cpp describe.cpp batch_command.cpp calibrate_command.cpp keys_command.cpp view_command.cpp)
target_link_libraries(rhecs PRIVATE rhecs_core rhecs_batch rhecs_batch_mpi rhecs_view rhecs_calibrate rhecs_geometry_model rhecs_net_link CLI11::CLI11)
# `rhecs --version`: the project's version, from project() in the top CMakeLists.txt.
target_compile_definitions(rhecs PRIVATE RHECS_VERSION="${PROJECT_VERSION}")
set_target_properties(rhecs PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS rhecs RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
