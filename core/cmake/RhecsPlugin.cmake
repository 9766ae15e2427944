# rhecs_add_plugin(<name> SOURCES <file>... [LIBRARIES <target>...] [NO_INSTALL])
#
# Builds a stage plugin: a shared module linked to rhecs::core. Inside the rhecs tree the module
# lands in the build's plugin folder (found by `rhecs` without options) and is installed next
# to the tool's own plugins; out of tree it lands in the current binary folder, to be named with
# `--plugin-path` or RHECS_PLUGIN_PATH (or installed by the caller).
function(rhecs_add_plugin name)
  cmake_parse_arguments(ARG "NO_INSTALL" "OUTPUT_DIRECTORY" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT ARG_SOURCES)
    message(FATAL_ERROR "rhecs_add_plugin(${name}): SOURCES is required")
  endif()
  add_library(${name} MODULE ${ARG_SOURCES})
  if(TARGET rhecs::core)
    target_link_libraries(${name} PRIVATE rhecs::core ${ARG_LIBRARIES})
  else()
    target_link_libraries(${name} PRIVATE rhecs_core ${ARG_LIBRARIES})
  endif()
  set_target_properties(${name} PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden)
  if(ARG_OUTPUT_DIRECTORY)
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${ARG_OUTPUT_DIRECTORY}")
  elseif(DEFINED RHECS_BUILD_PLUGIN_DIR)
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${RHECS_BUILD_PLUGIN_DIR}")
  else()
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
  endif()
  if(DEFINED RHECS_PLUGIN_INSTALL_DIR AND NOT ARG_NO_INSTALL AND NOT ARG_OUTPUT_DIRECTORY)
    install(TARGETS ${name} LIBRARY DESTINATION ${RHECS_PLUGIN_INSTALL_DIR})
  endif()
endfunction()
