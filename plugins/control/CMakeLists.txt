# control: the tasks (sequencers emitting targets) and the controllers (stages that reach them).
add_library(rhecs_control_model STATIC controllers.cpp)
target_link_libraries(rhecs_control_model PUBLIC rhecs_core)
target_include_directories(rhecs_control_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rhecs_control_model PROPERTIES CXX_VISIBILITY_PRESET hidden)

rhecs_add_plugin(rhecs_control LIBRARIES rhecs_control_model SOURCES
  pick_place.cpp
  reach.cpp
  calibration_poses.cpp
  visual_servo.cpp
  model_based.cpp
  teach_place.cpp
)
