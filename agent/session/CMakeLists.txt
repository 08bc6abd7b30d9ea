# The DDS side of a distributed run, shared by the agent and clock processes: the domain from
# the run's config, the participant and the run's topics. Its header names no DDS type (the
# session's entities live in session.cpp), so its users compile without the DDS layer.
add_library(consensus_session STATIC src/session.cpp)
add_library(consensus::session ALIAS consensus_session)
target_include_directories(consensus_session PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(consensus_session PUBLIC consensus_run PRIVATE consensus_dds)
