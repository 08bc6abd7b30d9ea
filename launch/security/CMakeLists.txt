# Security material of secure runs (docs/security.md), made with libcrypto: used by
# consensus-launch (a new CA per run) and consensus-security (a lab's own CA). No DDS library.
add_library(consensus_security STATIC security_material.cpp)
target_include_directories(consensus_security PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
find_package(OpenSSL 3 REQUIRED)
target_link_libraries(consensus_security PUBLIC consensus_run consensus_dds_config
  PRIVATE OpenSSL::Crypto)

add_executable(consensus-security security_main.cpp)
target_link_libraries(consensus-security PRIVATE consensus_security CLI11::CLI11)
