# Thin C++ RAII layer over the Cyclone DDS C API: the only code of the project that includes
# <dds/dds.h> (only in src/; the public headers forward-declare what they need).

# The config generator alone, without the C library: the launcher needs only this, so it is
# built also WITH_DDS=OFF.
add_library(consensus_dds_config STATIC src/config.cpp)
add_library(consensus::dds_config ALIAS consensus_dds_config)
target_include_directories(consensus_dds_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_dds_config PRIVATE consensus_net)

if(NOT CONSENSUS_WITH_DDS)
  return()  # the rest, the secure runs' files included, is the DDS side
endif()

# Secure runs' files (the DDS Security plugins' properties): in the config library, which the
# launcher links without libddsc.
target_sources(consensus_dds_config PRIVATE src/security.cpp)
# Cyclone's DDS Security plugins, loaded by full path (secure runs, docs/security.md). Debian
# ships them in libddsc's private folder, which dlopen does not search.
find_path(CONSENSUS_DDS_SECURITY_PLUGIN_DIR libdds_security_auth.so
  PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/libddsc0debian /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}
        /usr/local/lib /usr/lib
  DOC "Folder of Cyclone DDS's libdds_security_{auth,ac,crypto}.so")
if(NOT CONSENSUS_DDS_SECURITY_PLUGIN_DIR)
  message(FATAL_ERROR "Cyclone DDS's security plugins (libdds_security_auth.so) not found: "
                      "install cyclonedds's libddsc0debian, or set CONSENSUS_DDS_SECURITY_PLUGIN_DIR")
endif()
target_compile_definitions(consensus_dds_config PRIVATE
  CONSENSUS_DDS_SECURITY_PLUGIN_DIR="${CONSENSUS_DDS_SECURITY_PLUGIN_DIR}")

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
target_link_libraries(consensus_dds PUBLIC consensus_dds_config consensus_idl consensus_error CycloneDDS::ddsc)
