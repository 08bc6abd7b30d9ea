#pragma once
// How a process of a distributed run reaches the others: the DDS config, domain and run id, and
// a secure run's material. Plain data, no DDS.
#include <cstdint>
#include <string>

namespace consensus::scenario {
struct Scenario;
}  // namespace consensus::scenario

namespace consensus::run {

/// How a process reaches the others of its run.
struct Connection {
  std::string dds_config_file;  ///< Cyclone XML written by the launcher; "" = loopback default
  std::uint32_t domain_id = 0;
  std::uint64_t run_id = 0;  ///< 0 = derived from the scenario hash
  /// Secure run: the security folder (dds::security_files) and this process's participant
  /// name in it ("clock", "robot_3"); "" = a plain run.
  std::string security_dir;
  std::string security_participant;
};
/// The run id a Connection resolves to for `scenario`.
std::uint64_t resolve_run_id(const Connection& connection, const scenario::Scenario& scenario);

}  // namespace consensus::run
