# `rhecs calibrate`: pattern detection, OpenCV's calibration, the coverage picture and the rig
# file. A library of the tool's, so that the tests can drive it without the tool.
add_library(rhecs_calibrate STATIC calibrate.cpp system.cpp)
target_include_directories(rhecs_calibrate PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/..")
# features2d: findCirclesGrid's blob detector.
target_link_libraries(rhecs_calibrate PUBLIC rhecs_core opencv_core PRIVATE rhecs_geometry_model opencv_calib3d opencv_features2d opencv_imgproc opencv_imgcodecs)
