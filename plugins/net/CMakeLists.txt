# net: a pipeline split across processes and machines (issue 18). The packet codec is a
# framework-free library (packet_codec.hpp): every core packet type as a CBOR header and the
# images' bodies, tested on its own.
add_library(rhecs_net_codec STATIC packet_codec.cpp endpoint.cpp)
target_include_directories(rhecs_net_codec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rhecs_net_codec PUBLIC rhecs_core PRIVATE rhecs_image_mat opencv_imgcodecs nlohmann_json::nlohmann_json)
set_target_properties(rhecs_net_codec PROPERTIES CXX_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)

# The transport stages, over ZeroMQ (Debian's libzmq3-dev and cppzmq-dev): a packet as a message
# (transport.hpp) and the CURVE keys (curve.hpp: also the tool's `rhecs keys create`).
add_library(rhecs_net_link STATIC transport.cpp curve.cpp)
target_include_directories(rhecs_net_link PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rhecs_net_link PUBLIC rhecs_net_codec cppzmq)
set_target_properties(rhecs_net_link PROPERTIES CXX_VISIBILITY_PRESET hidden POSITION_INDEPENDENT_CODE ON)

rhecs_add_plugin(rhecs_net LIBRARIES rhecs_net_link SOURCES
  publish.cpp
  subscribe.cpp
)
