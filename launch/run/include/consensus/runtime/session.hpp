#pragma once
// The DDS side shared by the agent and clock processes: the domain from the run's config, the
// participant and the five topics of idl/consensus.idl.
#include <atomic>
#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "consensus/dds/dds.hpp"
#include "consensus/runtime/process.hpp"
#include "consensus/runtime/runtime.hpp"

namespace consensus::runtime {

struct Session {
  Session(const Connection& connection, std::uint64_t run_id);

  /// One sample topic per directed edge `from` -> `to` (dds::wire::sample_topic_name): one
  /// writer (robot `from`), one reader (robot `to`).
  static std::string sample_topic_name(int from, int to);
  /// Robot `robot`'s Hello and Progress writers: the control profile in its own partition
  /// (dds::wire::robot_partition), where a secure run's permissions let only that robot write.
  static dds::Qos robot_control_writer_qos(int robot);
  /// The clock's Hello and Progress readers: the control profile in every robot's partition.
  static dds::Qos robots_control_reader_qos(const std::vector<int>& robots);

  std::uint64_t run_id;
  std::optional<dds::SecurityFiles> security;  ///< a secure run's files of this participant
  dds::Domain domain;
  dds::Participant participant;
  dds::Topic<dds::wire::Hello> hello;
  dds::Topic<dds::wire::Grant> grant;
  dds::Topic<dds::wire::Progress> progress;
  dds::Topic<dds::wire::Stop> stop;
};

/// The XML of `connection`: the launcher's file, or a loopback-only config tagged by run id.
std::string connection_xml(const Connection& connection, std::uint64_t run_id);
/// Progress sample borrowing `message` and `q`.
dds::wire::Progress make_progress(std::uint64_t run_id, int robot, std::int64_t step,
                                  std::int32_t status, const std::string& message,
                                  const std::vector<double>& q);

}  // namespace consensus::runtime
