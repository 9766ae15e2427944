# io: recording, playback, preview and streaming.
# The GStreamer publisher, framework-free, shared by io.stream_out and the tests.
add_library(rhecs_io_stream STATIC gst_publisher.cpp)
target_link_libraries(rhecs_io_stream PUBLIC rhecs_core PRIVATE PkgConfig::GSTREAMER_APP)
target_include_directories(rhecs_io_stream PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rhecs_io_stream PROPERTIES CXX_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)

rhecs_add_plugin(rhecs_io LIBRARIES rhecs_io_stream rhecs_image_mat opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio SOURCES
  stereo_recorder.cpp
  playback.cpp
  feature_log.cpp
  pose_log.cpp
  recorder.cpp
  preview.cpp
  stream_out.cpp
)
