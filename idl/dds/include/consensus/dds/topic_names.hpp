#pragma once
// The topic names of a run, one home for the processes (wire.hpp) and for the permissions of
// secure runs (security.hpp), which need them without the DDS library.
#include <string>

namespace consensus::dds::wire {

// One name per type. Run isolation comes from the discovery Tag, not from the names.
inline constexpr const char* kAgentSampleTopic = "consensus_AgentSample";
inline constexpr const char* kHelloTopic = "consensus_Hello";
inline constexpr const char* kGrantTopic = "consensus_Grant";
inline constexpr const char* kProgressTopic = "consensus_Progress";
inline constexpr const char* kStopTopic = "consensus_Stop";

/// One sample topic per directed edge `from` -> `to`: a sample message travels only to the one
/// robot that receives it over that edge, each edge is batched by its own delay, and a secure
/// run's permissions name the one robot that may write it and the one that may read it.
inline std::string sample_topic_name(int from, int to) {
  return std::string(kAgentSampleTopic) + "_r" + std::to_string(from) + "_to_r" +
         std::to_string(to);
}

/// The DDS partition of robot `robot`'s Hello and Progress writers. The clock reads those
/// topics in every robot's partition; a secure run's permissions let robot i write them only in
/// its own, so access control refuses a robot speaking for another one, and the clock checks
/// that a message's robot id names the partition of the writer it came from.
inline std::string robot_partition(int robot) { return "robot_" + std::to_string(robot); }

}  // namespace consensus::dds::wire
