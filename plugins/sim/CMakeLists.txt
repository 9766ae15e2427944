# sim: the simulated hand-eye rig. The models (scene renderer, joint loop, calibration error,
# world) form a small library shared by the stages and tested directly.
add_library(rhecs_sim_model STATIC scene.cpp board.cpp hand_model.cpp calibration_error.cpp world.cpp)
target_link_libraries(rhecs_sim_model PUBLIC rhecs_core PRIVATE TBB::tbb)
target_include_directories(rhecs_sim_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rhecs_sim_model PROPERTIES CXX_VISIBILITY_PRESET hidden)

rhecs_add_plugin(rhecs_sim LIBRARIES rhecs_sim_model rhecs_dynamixel_protocol TBB::tbb SOURCES
  stereo_camera.cpp
  calibration_board.cpp
  hand.cpp
  joint_script.cpp
  pan_tilt.cpp
  encoders.cpp
  dynamixel_twin.cpp
)
