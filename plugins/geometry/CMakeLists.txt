# geometry: the model-based chain — undistortion and stereo triangulation.
rhecs_add_plugin(rhecs_geometry LIBRARIES opencv_core opencv_calib3d SOURCES
  calibration_file.cpp
  undistort.cpp
  undistort_opencv.cpp
  triangulate_midpoint.cpp
  triangulate_dlt.cpp
  triangulate_optimal.cpp
)
