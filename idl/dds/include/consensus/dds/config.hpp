#pragma once
// Generation of the Cyclone XML configuration. The generated config always disables multicast,
// sets a participant index (auto, or a fixed one: unicast discovery is impossible without one)
// and lists explicit unicast peers; by default everything stays on the loopback interface.
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace consensus::dds {

/// Largest MaxAutoParticipantIndex: Cyclone's unicast port mapping (7400 + 250 d + 11 + 2 i)
/// leaves room for indices 0..119 before one domain's ports run into the next one's.
inline constexpr int kMaxParticipantIndexLimit = 119;
/// Largest fixed ParticipantIndex: Cyclone 0.10.2 accepts 0..120 ("out of range" beyond), and
/// up to 119 a participant's ports stay inside its domain's range. So one run on one host has
/// at most 120 DDS processes (the clock and 119 robots).
inline constexpr int kMaxFixedParticipantIndex = kMaxParticipantIndexLimit;
/// The range of the ports local runs reserve for their participants (own_port): below
/// Cyclone's default mapping (7400 + 250 d + ..., every domain) and the ephemeral range.
inline constexpr int kReservedPortFirst = 3000;
inline constexpr int kReservedPortLast = 7399;
/// Largest domain id (and ExternalDomainId) whose port range (7400 + 250 d) still fits UDP.
inline constexpr std::uint32_t kMaxDomainId = 230;
/// Bounds of MaxMessageSize and FragmentSize [bytes]: Cyclone's own floor, and the largest
/// payload that fits one UDP datagram (64 KiB) with its headers.
inline constexpr int kMinUdpPayload = 1024;
inline constexpr int kMaxUdpPayload = 65000;
/// Loopback sizes [bytes]: loopback's MTU is 64 KiB, so a whole message goes out as one
/// datagram, and 16 kB fragments hold a batch of kMaxSampleBatch samples of a 2-joint arm.
inline constexpr int kLoopbackMaxMessageSize = kMaxUdpPayload;
inline constexpr int kLoopbackFragmentSize = 16000;

/// Heartbeat interval of local lockstep runs (see NetworkConfig::heartbeat_interval).
inline constexpr std::chrono::milliseconds kLocalLockstepHeartbeat{500};

struct NetworkConfig {
  /// Interface name ("lo") or its IPv4 address. Only non-loopback for test namespaces.
  std::string network_interface = "lo";
  /// Unicast discovery peers, IPv4 dotted quads; multicast (224.0.0.0/4) is rejected. A peer
  /// without a port is sent SPDP on the ports of every index 0..max_participant_index; with
  /// ":PORT" (see discovery_port) only that one participant is.
  std::vector<std::string> peers{"127.0.0.1"};
  /// Discovery/ParticipantIndex: a fixed index instead of auto (0..kMaxFixedParticipantIndex).
  /// Creating the participant fails if that index's ports are taken on this host.
  std::optional<int> participant_index;
  /// A discovery port of its own instead of Cyclone's domain/index port mapping: the
  /// participant listens on own_port (discovery) and own_port + 1 (data), written as
  /// Discovery/Ports with this Base, DomainGain 0 and ParticipantIndex 0. Local runs use it
  /// with ports the launcher reserved (kReservedPortFirst..kReservedPortLast), which no
  /// default-mapped participant of any domain and no ephemeral socket can ever take.
  std::optional<int> own_port;
  /// ParticipantIndex none: both unicast ports ephemeral (chosen by the kernel, so they cannot
  /// collide). For tools that join a run whose participants they name as IP:PORT peers: those
  /// answer the tool's SPDP although they never heard of it.
  bool ephemeral_ports = false;
  /// Cyclone's discovery trace (Tracing/Category discovery) into this file; "" = none.
  std::string trace_file;
  /// MaxAutoParticipantIndex. Cyclone 0.10.2 admits at most this many processes per domain on
  /// one host (not +1): size it with participant_index_for().
  int max_participant_index = 16;
  /// Discovery/Tag: only participants with the same tag discover each other, which keeps
  /// concurrent runs apart. [A-Za-z0-9_-]{0,64}; empty means no tag.
  std::string tag;
  /// Participant lease: a killed process is dropped (matched counts fall) after this long.
  std::chrono::milliseconds lease_duration{1000};
  /// Discovery/ExternalDomainId: domains with different local ids in one process appear as
  /// this one domain on the network, so they talk over loopback UDP (used by tests).
  std::optional<std::uint32_t> external_domain_id;
  /// General/MaxMessageSize and General/FragmentSize [bytes]. Cyclone's defaults (14720 and
  /// 1344) suit an Ethernet MTU; on loopback (MTU 65536) larger fragments carry a batch of
  /// samples in one datagram instead of ten.
  std::optional<int> max_message_size;
  std::optional<int> fragment_size;
  /// Internal/Watermarks/WhcHigh and WhcHighInit [bytes] (a writer starts at the initial value),
  /// with the adaptive watermark off. A reliable writer holding more unacknowledged data waits
  /// for acks in dds_write (or, with max blocking 0, fails at once), and acks are requested at
  /// half of it. Larger is slower: the writer history itself costs time (case 1: 1.0 s at
  /// 64 kB, 1.3 s at 1 MB, 2.0 s at 64 MB); Cyclone's adaptive default starts at 30 kB, which
  /// batches of 256 samples overrun.
  std::uint32_t writer_history_watermark = 256u << 10;
  /// Internal/HeartbeatInterval: a reliable writer with unacknowledged data sends a heartbeat
  /// this often and each reader answers it (two datagrams and wake-ups per writer-reader pair).
  /// The heartbeat is also what recovers a lost last sample of a burst. Cyclone's 100 ms is
  /// kept where losses happen or latency counts (real time, several hosts) and in secure runs
  /// (the key exchange's repairs wait on it). Local plain lockstep runs use
  /// kLocalLockstepHeartbeat: on loopback data carry piggybacked heartbeats and a full history
  /// asks for acks at once, and a 64-robot run made 18 % fewer context switches and used 9 %
  /// less CPU with it (docs/scaling.md); a rare loss costs a stall, not a result.
  std::chrono::milliseconds heartbeat_interval{100};
  /// Internal/WriterLingerDuration: how long deleting a reliable writer waits for acks of what
  /// it still holds (Cyclone's default 1 s). Nothing of a run depends on that wait: what must
  /// arrive is waited for explicitly (the clock's stop, a failed robot's report) or proven
  /// arrived (the clock stops a run only when every robot reached the horizon). With the
  /// default, every agent's exit waited ~0.8 s for the acks of its last batches, which
  /// heartbeats request only every kLocalLockstepHeartbeat (docs/scaling.md).
  std::chrono::milliseconds writer_linger{50};
};

/// MaxAutoParticipantIndex for `processes` DDS processes on one host plus headroom for tools.
int participant_index_for(int processes, int headroom = 4);

/// Cyclone's unicast discovery port of participant `index` in `domain` with the default
/// Discovery/Ports: PB + DG domain + PG index + d1 = 7400 + 250 domain + 2 index + 10 (user data
/// goes to the next port, d3 = 11).
int discovery_port(std::uint32_t domain, int index);

/// A participant another one must discover: its host's address and its fixed index.
struct DiscoveryPeer {
  std::string address;  ///< IPv4 dotted quad
  int port = 0;         ///< its unicast discovery port
};

/// The config of one process of a run whose participants have fixed ports: `base` with exactly
/// `peers` (address:port) as unicast peers. Without multicast Cyclone then discovers only these
/// participants (and whoever contacts it), so discovery follows the communication graph
/// instead of growing with all pairs. The caller sets the process's own port (participant_index
/// or own_port).
NetworkConfig graph_discovery_config(NetworkConfig base, const std::vector<DiscoveryPeer>& peers);

/// Throws std::invalid_argument naming the offending field.
void validate(const NetworkConfig& config);

/// The CycloneDDS XML for dds_create_domain (Domain id="any"). Validates first.
std::string cyclone_xml(const NetworkConfig& config);

}  // namespace consensus::dds
