#pragma once
// Authenticity without DDS Security (docs/architecture.md, "Trust on the wire"): who may
// publish what. Every topic of a run has
// a known set of genuine writers (one per robot stream, one clock), and discovery tells a reader
// which writers it matched. A reader pins the writer it matched first and refuses samples from
// any other; a second writer on a single-writer topic is an intruder and ends the run, named by
// its GUID and, as its participant announces them, its process, pid and host.
//
// This is no defence against a process that joins before the genuine one (that needs
// authentication, i.e. DDS Security); it turns every later impersonation into a failed run
// with a clear message instead of silently changed results.
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "consensus/dds/domain.hpp"
#include "consensus/dds/topic.hpp"
#include "consensus/error/error.hpp"

namespace consensus::dds {

/// A writer as discovery describes it.
struct WriterIdentity {
  std::uint64_t handle = 0;  ///< publication handle, as in SampleInfo::publication_handle
  std::string guid;          ///< the writer's GUID, 32 hex digits
  std::string participant;   ///< its participant's GUID
  std::string process;       ///< "process NAME pid N on host H" when the participant says so
  std::vector<std::string> partitions;  ///< the writer's partition policy (empty: default)
  /// "writer GUID (participant GUID, process NAME pid N on host H)".
  std::string describe() const;
};

/// The participants discovery knows, with the process, pid and host each announces (Cyclone
/// puts them into a participant's QoS): a reader of the DCPSParticipant built-in topic. Create
/// it in a main thread, before any listener may use it (creating entities inside a listener
/// can deadlock Cyclone's receive thread); reading it is safe anywhere.
class PeerDirectory : public Entity {
 public:
  explicit PeerDirectory(const Participant& participant);
  /// "process NAME pid N on host H" of participant `guid` (hex), "" if unknown.
  std::string process(const std::string& guid) const;
};

/// Handles of the writers the reader matches now.
std::vector<std::uint64_t> matched_publications(const detail::ReaderBase& reader);
/// What discovery knows about matched writer `handle` (its process from `peers` if given);
/// nullopt if it is no longer matched.
std::optional<WriterIdentity> matched_publication(const detail::ReaderBase& reader,
                                                  std::uint64_t handle,
                                                  const PeerDirectory* peers = nullptr);

/// Another process publishes where only a genuine peer may (thrown by SoleWriter and
/// ParticipantPins). what() says "another process is publishing as <claimed>: ...".
struct Intruder : error::Error {
  explicit Intruder(std::string what) : error::Error(error::Kind::Failure, std::move(what)) {}
};

/// The one writer a reader accepts on a topic that has exactly one genuine writer (a robot's
/// sample stream, the clock's grants and stops). The first writer matched is pinned; any other
/// writer, matched now or since (the status's total count), makes check() throw Intruder.
class SoleWriter {
 public:
  /// `claimed`: whom the writer speaks for, e.g. "robot 5" or "the clock".
  SoleWriter(std::string claimed, const PeerDirectory& peers)
      : claimed_(std::move(claimed)), peers_(&peers) {}

  /// Pins the first writer matched and throws Intruder if another one has matched. Returns
  /// whether a writer is pinned.
  bool check(const detail::ReaderBase& reader);
  /// check(reader), and throws Intruder unless `info` comes from the pinned writer.
  void check(const detail::ReaderBase& reader, const SampleInfo& info);

  bool pinned() const noexcept { return pinned_.has_value(); }
  /// The pinned writer's publication handle, 0 if none is pinned yet.
  std::uint64_t pinned_handle() const noexcept { return pinned_ ? pinned_->handle : 0; }
  const std::string& claimed() const noexcept { return claimed_; }

 private:
  [[noreturn]] void intruder(const detail::ReaderBase& reader, std::uint64_t handle,
                             const std::string& how) const;
  std::string claimed_;
  const PeerDirectory* peers_;
  std::optional<WriterIdentity> pinned_;
  /// Earlier handles of the pinned writer: Cyclone gives a writer that was lost and found
  /// again (its proxy re-created, e.g. after a security re-handshake on a starved host) a new
  /// handle but the same GUID, which is the same writer, not a second one.
  std::vector<std::uint64_t> pinned_before_;
};

/// Topics with one genuine writer per robot (Hello, Progress, on the clock): each robot id is
/// pinned to the participant whose writer first spoke for it; a sample for that robot from a
/// writer of any other participant, or from a writer outside that robot's partition
/// (wire::robot_partition), throws Intruder ("another process is publishing as robot 5").
class ParticipantPins {
 public:
  explicit ParticipantPins(const PeerDirectory& peers) : peers_(&peers) {}

  /// Throws Intruder unless the writer of `info` writes in `robot`'s partition only and
  /// belongs to the participant pinned for `robot` (pinning it if none is).
  void check(const detail::ReaderBase& reader, const SampleInfo& info, std::int32_t robot);

 private:
  // Hashed: the clock checks every Hello and progress report of N robots (O(1) each, so
  // admission and a round cost O(N), not O(N^2)).
  const PeerDirectory* peers_;
  std::unordered_map<std::int32_t, WriterIdentity> pins_;  ///< robot -> the writer that pinned it
  struct Known {
    std::string participant;
    std::vector<std::string> partitions;
  };
  std::unordered_map<std::uint64_t, Known> known_;  ///< handle -> its writer, cached
};

}  // namespace consensus::dds
