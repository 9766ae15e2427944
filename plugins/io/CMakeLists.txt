# io: recording and playback.
rhecs_add_plugin(rhecs_io LIBRARIES opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio SOURCES
  stereo_recorder.cpp
  recorder.cpp
  preview.cpp
)
