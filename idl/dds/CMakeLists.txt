# Thin C++ RAII layer over the Cyclone DDS C API: the only code of the project that includes
# <dds/dds.h> (only in src/; the public headers forward-declare what they need).

# The config generator alone, without the C library: the launcher needs only this.
add_library(consensus_dds_config STATIC src/config.cpp)
target_include_directories(consensus_dds_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)

add_library(consensus_dds STATIC
  src/error.cpp
  src/entity.cpp
  src/domain.cpp
  src/qos.cpp
  src/topic.cpp
  src/waitset.cpp
  src/listener.cpp
  src/status.cpp
  src/wire.cpp
  src/trust.cpp
)
target_include_directories(consensus_dds PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_dds PUBLIC consensus_dds_config consensus_idl CycloneDDS::ddsc)
