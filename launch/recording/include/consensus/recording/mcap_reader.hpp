#pragma once
// Reads back what McapWriter wrote (docs/recording.md, "The file"): the metadata records and the
// messages of chosen topics, in file order. Not a general MCAP reader (the tests use the
// reference reader for that): the launcher uses it to rebuild a run's run.mcap once the other
// hosts' files are gathered, keeping the events and metadata the clock host recorded.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace consensus::recording {

struct RecordedMessage {
  std::string topic;
  std::uint64_t log_time = 0, publish_time = 0;
  std::string data;
};

struct RecordedFile {
  /// By record name ("consensus.run"): its key-value pairs.
  std::map<std::string, std::map<std::string, std::string>> metadata;
  std::vector<RecordedMessage> messages;  ///< of the topics asked for, in file order
};

/// Reads `path` up to its end or its last complete record (a file cut short by a crash); throws
/// std::runtime_error("PATH: ...") if it is not an MCAP file or a chunk does not decompress.
RecordedFile read_recorded_file(const std::string& path, const std::vector<std::string>& topics);

}  // namespace consensus::recording
