# Finds civetweb (Debian's libcivetweb-dev) as the imported target CivetWeb::CivetWeb.
#
# Why not its own civetweb-config.cmake: Debian's (1.15+dfsg-4) also declares the target
# civetweb::server, whose file /usr/bin/civetweb is in another package (civetweb, the stand-alone
# server), and CMake stops at the missing file. The library and header are all rhecs needs.
find_path(CivetWeb_INCLUDE_DIR civetweb.h)
find_library(CivetWeb_LIBRARY civetweb)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(CivetWeb REQUIRED_VARS CivetWeb_LIBRARY CivetWeb_INCLUDE_DIR
  REASON_FAILURE_MESSAGE "install Debian's libcivetweb-dev (bash .ci/deps does)")
if(CivetWeb_FOUND AND NOT TARGET CivetWeb::CivetWeb)
  add_library(CivetWeb::CivetWeb UNKNOWN IMPORTED)
  set_target_properties(CivetWeb::CivetWeb PROPERTIES IMPORTED_LOCATION "${CivetWeb_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${CivetWeb_INCLUDE_DIR}" INTERFACE_LINK_LIBRARIES "${CMAKE_DL_LIBS}")
endif()
