add_library(rhecs_core SHARED
  src/engine/contract.cpp
  src/engine/config.cpp
  src/engine/registry.cpp
  src/engine/plugin_loader.cpp
  src/engine/pipeline_spec.cpp
  src/engine/validate.cpp
  src/engine/engine.cpp
  src/engine/stats.cpp
  src/engine/memory.cpp
  src/engine/interrupt.cpp
  src/engine/text.cpp
  src/engine/log.cpp
  src/engine/output_file.cpp
  src/engine/parallel.cpp
  src/common/text_file.cpp
  src/common/yaml_document.cpp
  src/domain/camera_model.cpp
  src/domain/tsai_calibration.cpp
  src/domain/least_squares.cpp
  src/domain/system_calibration.cpp
  src/domain/finger_kinematics.cpp
  src/domain/finger_kinematics_io.cpp
  src/domain/taught_place.cpp
  src/domain/stereo_rig.cpp
  src/domain/triangulation.cpp
  src/domain/control.cpp
)
add_library(rhecs::core ALIAS rhecs_core)
set_target_properties(rhecs_core PROPERTIES OUTPUT_NAME rhecs_core EXPORT_NAME core VERSION ${PROJECT_VERSION} SOVERSION 0)
target_include_directories(rhecs_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(rhecs_core PUBLIC cxx_std_20)
target_link_libraries(rhecs_core PUBLIC Eigen3::Eigen PRIVATE yaml-cpp nlohmann_json::nlohmann_json TBB::tbb Threads::Threads ${CMAKE_DL_LIBS})
target_compile_definitions(rhecs_core PRIVATE
  RHECS_INSTALL_PLUGIN_DIR="${CMAKE_INSTALL_PREFIX}/${RHECS_PLUGIN_INSTALL_DIR}")

install(TARGETS rhecs_core EXPORT rhecsTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/rhecs DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT rhecsTargets NAMESPACE rhecs:: DESTINATION ${RHECS_CMAKE_INSTALL_DIR})

include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/rhecsConfig.cmake.in
  "${PROJECT_BINARY_DIR}/rhecsConfig.cmake" INSTALL_DESTINATION ${RHECS_CMAKE_INSTALL_DIR}
  PATH_VARS RHECS_PLUGIN_INSTALL_DIR)
write_basic_package_version_file("${PROJECT_BINARY_DIR}/rhecsConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${PROJECT_BINARY_DIR}/rhecsConfig.cmake" "${PROJECT_BINARY_DIR}/rhecsConfigVersion.cmake"
  cmake/RhecsPlugin.cmake DESTINATION ${RHECS_CMAKE_INSTALL_DIR})
