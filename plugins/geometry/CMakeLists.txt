# geometry: the model-based chain — undistortion and stereo triangulation.
add_library(rhecs_geometry_model STATIC dlt.cpp calibration_formats.cpp)
target_link_libraries(rhecs_geometry_model PUBLIC rhecs_core opencv_core PRIVATE opencv_calib3d yaml-cpp)
target_include_directories(rhecs_geometry_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rhecs_geometry_model PROPERTIES CXX_VISIBILITY_PRESET hidden)

rhecs_add_plugin(rhecs_geometry LIBRARIES rhecs_geometry_model opencv_core opencv_calib3d SOURCES
  calibration_file.cpp
  finger_file.cpp
  undistort.cpp
  undistort_opencv.cpp
  triangulate_midpoint.cpp
  triangulate_dlt.cpp
  triangulate_optimal.cpp
)
