# `cmake --install build --prefix P` and `cpack -G DEB`:
#   P/bin                          the programs (siblings, as the launcher expects)
#   P/share/consensus/scenarios    the shipped scenarios
#   P/include, P/lib               the method core (consensus::method) and the plant (and its
#                                  real-time helpers) it needs
#   P/lib/cmake/consensus          find_package(consensus) -> consensus::method, consensus::plant
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Programs: every one that this configuration builds (DDS ones only WITH_DDS; consensus-robot
# once launch/robot exists).
set(consensus_programs)
foreach(program consensus-sim consensus-sweep consensus-check consensus-agent consensus-clock consensus-launch
                consensus-robot consensus-security)
  if(TARGET ${program})
    list(APPEND consensus_programs ${program})
  endif()
endforeach()
# The project's libraries are static (BUILD_SHARED_LIBS unset), so the programs carry all of the
# project's code and need only the system's shared libraries.
if(BUILD_SHARED_LIBS)
  message(WARNING "install rules assume static project libraries; BUILD_SHARED_LIBS=ON installs "
                  "programs that miss consensus_scenario, consensus_sim, ...")
endif()
install(TARGETS ${consensus_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Python helpers (consensus-plot wants python3-matplotlib and python3-numpy: Recommends below).
install(PROGRAMS tools/consensus-plot tools/make-scenario DESTINATION ${CMAKE_INSTALL_BINDIR})

# The scenarios and the files they name (a delay trace, relative to its scenario).
install(DIRECTORY launch/scenarios/ DESTINATION ${CMAKE_INSTALL_DATADIR}/consensus/scenarios
  FILES_MATCHING PATTERN "*.yaml" PATTERN "*.csv")
install(DIRECTORY launch/sweeps/ DESTINATION ${CMAKE_INSTALL_DATADIR}/consensus/sweeps
  FILES_MATCHING PATTERN "*.yaml")

# The method core, the plant it links, the plant's real-time helpers and IPv4 addresses, the
# error base and the exit statuses (all static by default, so all are exported).
install(TARGETS consensus_exit_code consensus_error consensus_realtime consensus_net consensus_plant
  consensus_method
  EXPORT consensusTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set_target_properties(consensus_plant PROPERTIES EXPORT_NAME plant)
set_target_properties(consensus_realtime PROPERTIES EXPORT_NAME realtime)
set_target_properties(consensus_net PROPERTIES EXPORT_NAME net)
set_target_properties(consensus_error PROPERTIES EXPORT_NAME error)
set_target_properties(consensus_exit_code PROPERTIES EXPORT_NAME exit_code)
set_target_properties(consensus_method PROPERTIES EXPORT_NAME method)
install(DIRECTORY base/exit_code/include/consensus base/error/include/consensus
  base/realtime/include/consensus base/net/include/consensus plant/include/consensus
  agent/method/include/consensus
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")

set(consensus_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/consensus)
install(EXPORT consensusTargets NAMESPACE consensus:: DESTINATION ${consensus_cmake_dir})
configure_package_config_file(cmake/consensusConfig.cmake.in
  ${PROJECT_BINARY_DIR}/consensusConfig.cmake INSTALL_DESTINATION ${consensus_cmake_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/consensusConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/consensusConfig.cmake
  ${PROJECT_BINARY_DIR}/consensusConfigVersion.cmake DESTINATION ${consensus_cmake_dir})

# cpack -G DEB (in the build folder) -> consensus_<version>_<arch>.deb.
set(CPACK_PACKAGE_NAME consensus)
set(CPACK_PACKAGE_VENDOR "consensus")
set(CPACK_PACKAGE_CONTACT "consensus maintainers <consensus@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
  "Adaptive consensus of networked robot arms: simulator, DDS agents, launcher, method core")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# Runtime libraries from dpkg-shlibdeps (Cyclone DDS, yaml-cpp, MuJoCo, libstdc++ ...); the -dev
# packages are what find_package(consensus) needs on a consumer's machine.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libeigen3-dev (>= 3.4), libmujoco-dev, libssl-dev")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3, python3-matplotlib, python3-numpy, openssh-client")
include(CPack)
