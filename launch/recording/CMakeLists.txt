# Recording (docs/recording.md): a streaming MCAP writer and the run's channels (robot state,
# edges, spread, events, metadata), fed by consensus-sim (on a thread of its own) and
# consensus-launch; a reader of its own files for rebuilding one. No transport: the live view
# plugs in as a LiveSink.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
# The CRC32s of chunks and of the data section: ISA-L's crc32_gzip_refl is zlib's crc32,
# several times faster (carry-less multiply), which the writer's thread feels.
pkg_check_modules(ISAL REQUIRED IMPORTED_TARGET libisal)
find_package(Threads REQUIRED)
add_library(consensus_recording
  src/mcap_writer.cpp
  src/run_recorder.cpp
  src/csv_follower.cpp
  src/mcap_reader.cpp
  src/recorder_thread.cpp
)
target_include_directories(consensus_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_recording PUBLIC consensus_run
  PRIVATE PkgConfig::ZSTD PkgConfig::ISAL Threads::Threads nlohmann_json::nlohmann_json)
target_compile_definitions(consensus_recording PRIVATE CONSENSUS_VERSION="${PROJECT_VERSION}")
