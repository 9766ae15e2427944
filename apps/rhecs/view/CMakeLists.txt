# `rhecs run --view`: the live web view. civetweb (Debian's libcivetweb-dev) serves it: a small C
# web server with WebSockets, made to be embedded, and nothing else to carry.
find_package(CivetWeb MODULE REQUIRED)  # cmake/FindCivetWeb.cmake: why not its config file
# The page is built in: the tool serves it from memory, wherever it is installed.
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/page.html" RHECS_VIEW_PAGE)
configure_file(page.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/page.cpp" @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS page.html)
add_library(rhecs_view STATIC view_watcher.cpp live_view.cpp "${CMAKE_CURRENT_BINARY_DIR}/page.cpp")
target_include_directories(rhecs_view PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/.." PRIVATE "${PROJECT_SOURCE_DIR}/plugins/common")
target_link_libraries(rhecs_view PUBLIC rhecs_core PRIVATE CivetWeb::CivetWeb opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
