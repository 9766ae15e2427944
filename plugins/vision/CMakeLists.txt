# vision: feature detection and tracking in the images.
add_library(rhecs_vision_model STATIC blob.cpp blob_tracker.cpp component_fill.cpp row_spans.cpp feature_tracker.cpp rim_fit.cpp edge_tracker.cpp)
target_link_libraries(rhecs_vision_model PUBLIC rhecs_core rhecs_image_mat opencv_core opencv_imgproc)
target_include_directories(rhecs_vision_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
set_target_properties(rhecs_vision_model PROPERTIES CXX_VISIBILITY_PRESET hidden)

rhecs_add_plugin(rhecs_vision LIBRARIES rhecs_vision_model SOURCES
  threshold.cpp
  colour_segment.cpp
  corner_tracker.cpp
  merge.cpp
)
