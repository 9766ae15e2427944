# camera: real image sources — V4L2 cameras, video files, image sequences, GStreamer pipelines.
add_library(rhecs_camera_model STATIC video_capture_source.cpp image_sequence.cpp grabber.cpp)
target_link_libraries(rhecs_camera_model PUBLIC rhecs_core rhecs_image_mat opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio Threads::Threads)
target_include_directories(rhecs_camera_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rhecs_camera_model PROPERTIES CXX_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)

rhecs_add_plugin(rhecs_camera LIBRARIES rhecs_camera_model SOURCES
  capture.cpp
  stereo.cpp
)
