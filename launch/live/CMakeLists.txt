# The live view (docs/recording.md): a Foxglove WebSocket server (Boost.Beast) for the
# recording's channels, used by consensus-launch --live. Listens on loopback unless told.
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)
add_library(consensus_live src/foxglove_server.cpp)
target_include_directories(consensus_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_live PUBLIC consensus_recording
  PRIVATE Boost::boost Threads::Threads consensus_net nlohmann_json::nlohmann_json)
