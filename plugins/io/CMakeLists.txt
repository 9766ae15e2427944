# io: recording and playback.
rhecs_add_plugin(rhecs_io LIBRARIES opencv_core opencv_imgcodecs SOURCES
  stereo_recorder.cpp
)
