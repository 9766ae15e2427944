# io: recording and playback.
rhecs_add_plugin(rhecs_io LIBRARIES rhecs_image_mat opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio TBB::tbb SOURCES
  stereo_recorder.cpp
  playback.cpp
  feature_log.cpp
  pose_log.cpp
  recorder.cpp
  preview.cpp
)
