# common: headers shared by the plugin families (and their tests), no stages of its own.
add_library(rhecs_image_mat INTERFACE)
target_link_libraries(rhecs_image_mat INTERFACE rhecs_core opencv_core)
target_include_directories(rhecs_image_mat INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
