add_executable(rhecs main.cpp describe.cpp plots.cpp)
target_link_libraries(rhecs PRIVATE rhecs_core opencv_core opencv_imgproc opencv_imgcodecs)
set_target_properties(rhecs PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS rhecs RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
