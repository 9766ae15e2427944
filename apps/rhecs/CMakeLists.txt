add_executable(rhecs main.cpp describe.cpp)
target_link_libraries(rhecs PRIVATE rhecs_core)
set_target_properties(rhecs PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS rhecs RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
