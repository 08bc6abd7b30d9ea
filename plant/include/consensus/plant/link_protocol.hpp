#pragma once
// The binary protocol of the "link" robot backend: one UDP datagram per control cycle between an
// agent (the controller) and the process that owns the arm (consensus-robot, or a real robot's
// controller box behind a bridge). Transport-free: encode into / decode from a byte buffer, no
// sockets. docs/hardware.md gives the rationale ("Why UDP, and not DDS, between controller and
// arm") and the exchange ("Cycle").
//
// Every integer is little-endian; every double is its IEEE 754 binary64 bit pattern, written
// little-endian byte by byte (memcpy to a u64, then shifts), so a value round-trips bit-exactly
// and the code is correct on a big-endian host too. Offsets are bytes from the datagram start.
//
// Header (40 bytes, both packet types):
//   offset  size  field
//        0     4  magic "CSLK" (0x43 0x53 0x4C 0x4B)
//        4     2  protocol version (u16) = kLinkProtocolVersion = 2
//        6     2  packet type (u16): State = 1 (robot -> agent), Command = 2 (agent -> robot)
//        8     4  robot id (u32): which robot of the run
//       12     2  dof n (u16), 1..kLinkMaxDof
//       14     2  flags (u16), meaning per packet type (state_flags / command_flags)
//       16     8  session id (u64): random per run, so a stale peer of an old run is rejected
//       24     8  sequence (u64): the control step k the packet belongs to
//       32     8  counter (u64): the sender's datagram number, strictly increasing within a
//                 session (a retransmission gets a new one): the receiver refuses a counter
//                 it has seen already, so a recorded datagram cannot be replayed
//
// State payload (robot -> agent), size 84 + 16 n:
//       40     8  stamp (f64) [s], the robot's clock at the measurement
//       48    8n  q[0..n) (f64) [rad], measured joint positions
//   48+8n     8n  v[0..n) (f64) [rad/s], measured joint velocities (for logging only)
//  48+16n      2  fault code (u16, LinkFaultCode): the first fault since activation, 0 if none
//  50+16n      2  reserved (u16), sent as 0, ignored
//  52+16n     32  MAC: HMAC-SHA-256 under the link key of bytes [0, 52+16n)
//
// Command payload (agent -> robot), size 72 + 8 n:
//       40    8n  tau[0..n) (f64) [N m], the torque to hold until the next command
//    40+8n    32  MAC: HMAC-SHA-256 under the link key of bytes [0, 40+8n)
//
// The MAC (link_key.hpp) covers header and payload and sits in the last 32 bytes; the key is
// per robot and run, so a datagram of another robot or run fails it too.
//
// Decoding checks, in this order, and stops at the first failure (decode_state/decode_command):
//   1. TooLong       the datagram exceeds kLinkMaxPacketSize
//   2. Truncated     the datagram is shorter than header + MAC
//   3. BadMagic      bytes 0..3 are not "CSLK"
//   4. WrongVersion  the version is not 2 (the layout after the header may differ)
//   5. BadMac        the last 32 bytes are not the MAC of the rest under the link key (forged,
//                    altered, cut, corrupted, or made with another key)
//   6. WrongType     a State where a Command was expected, or an unknown type
//   7. WrongDof      the declared dof is not the expected one
//   8. Truncated / TooLong  the size is not the one the declared type and dof imply
//   9. WrongRobot    another robot's packet
//  10. WrongSession  a packet of another run (a stale peer)
//  11. NonFinite     a NaN or infinity in stamp, q, v or tau
// The receiver then checks the sender (LinkGuard::admit, udp_link.hpp):
//  12. WrongSender   an authentic datagram from another address than the pinned peer's
//  13. Replay        a counter not above the last one accepted from the peer
// Decoding never throws and never reads outside [data, data + size).
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "consensus/plant/link_key.hpp"

namespace consensus::plant {

inline constexpr std::array<std::uint8_t, 4> kLinkMagic = {'C', 'S', 'L', 'K'};
inline constexpr std::uint16_t kLinkProtocolVersion = 2;
inline constexpr std::size_t kLinkHeaderSize = 40;
inline constexpr int kLinkMaxDof = 64;

enum class LinkPacketType : std::uint16_t {
  State = 1,    ///< robot -> agent: the measurement of step k
  Command = 2,  ///< agent -> robot: the torque of step k
};

/// Bits of the header flags of a State packet. Unknown bits are reserved (sent as 0, ignored).
namespace state_flags {
// Bits 0-7: faults (any of them means the robot stopped itself and holds zero torque).
/// The robot stopped itself because commands stopped arriving (its watchdog expired).
inline constexpr std::uint16_t kFaultWatchdog = 1u << 0;
/// A commanded torque exceeded the robot's limit; the robot stopped instead of applying it.
inline constexpr std::uint16_t kFaultTorqueLimit = 1u << 1;
/// A joint left its allowed range (or its velocity limit); the robot stopped.
inline constexpr std::uint16_t kFaultJointLimit = 1u << 2;
/// Any other fault; the fault code says which.
inline constexpr std::uint16_t kFaultOther = 1u << 3;
inline constexpr std::uint16_t kAnyFault =
    kFaultWatchdog | kFaultTorqueLimit | kFaultJointLimit | kFaultOther;
// Bits 8-15: status.
/// The robot is active: it applies the commanded torques (clear: it holds zero torque / brakes).
inline constexpr std::uint16_t kActive = 1u << 8;
}  // namespace state_flags

/// Bits of the header flags of a Command packet. Unknown bits are reserved (sent as 0, ignored).
namespace command_flags {
/// Deactivate: the robot ignores tau and holds zero torque (a real arm engages its brakes).
inline constexpr std::uint16_t kStop = 1u << 0;
/// Query: report the current state, apply nothing (tau is ignored, the robot does not advance).
/// The agent's activate() sends one with sequence 0 to learn the state of step 0.
inline constexpr std::uint16_t kQuery = 1u << 1;
}  // namespace command_flags

/// The fault code of a State packet: the first fault since activation (latched), 0 if none.
enum class LinkFaultCode : std::uint16_t {
  None = 0,
  Watchdog = 1,         ///< no valid command within the robot's watchdog time
  TorqueLimit = 2,      ///< a commanded torque beyond the limit
  JointLimit = 3,       ///< a joint position or velocity beyond its limit
  CommandRejected = 4,  ///< commands arrived but were unusable (wrong session, NaN, ...)
  Internal = 5,         ///< the robot's own failure (physics, hardware)
};
const char* to_string(LinkFaultCode code) noexcept;

/// Why a datagram was rejected, or Ok. The order of the checks is in the file comment.
enum class LinkDecodeResult : std::uint8_t {
  Ok = 0,
  Truncated,
  BadMagic,
  WrongVersion,
  WrongType,
  BadMac,
  WrongDof,
  WrongRobot,
  WrongSession,
  NonFinite,
  TooLong,
  WrongSender,
  Replay,
};
inline constexpr int kLinkDecodeResultCount = 13;
/// "ok", "truncated", "bad_magic", ... (snake case, usable as a JSON key).
const char* to_string(LinkDecodeResult result) noexcept;

inline constexpr std::size_t link_state_size(int dof) {
  return kLinkHeaderSize + 8 + 16 * std::size_t(dof) + 4 + kLinkMacSize;
}
inline constexpr std::size_t link_command_size(int dof) {
  return kLinkHeaderSize + 8 * std::size_t(dof) + kLinkMacSize;
}
/// The largest valid datagram (a State of kLinkMaxDof joints); receive buffers need this much.
inline constexpr std::size_t kLinkMaxPacketSize = link_state_size(kLinkMaxDof);

/// The header fields common to both packet types (magic, version and MAC are implied).
struct LinkHeader {
  LinkPacketType type = LinkPacketType::State;
  std::uint32_t robot_id = 0;
  std::uint16_t dof = 0;
  std::uint16_t flags = 0;
  std::uint64_t session_id = 0;
  std::uint64_t sequence = 0;
  std::uint64_t counter = 0;
};

struct LinkStatePacket {
  std::uint32_t robot_id = 0;
  std::uint64_t session_id = 0;
  std::uint64_t sequence = 0;  ///< control step k
  std::uint64_t counter = 0;   ///< the sender's datagram number (replay protection)
  std::uint16_t flags = 0;     ///< state_flags
  LinkFaultCode fault = LinkFaultCode::None;
  double stamp = 0.0;  ///< [s], robot clock
  Eigen::VectorXd q;   ///< [rad]
  Eigen::VectorXd v;   ///< [rad/s], same size as q
};

struct LinkCommandPacket {
  std::uint32_t robot_id = 0;
  std::uint64_t session_id = 0;
  std::uint64_t sequence = 0;  ///< control step k
  std::uint64_t counter = 0;   ///< the sender's datagram number (replay protection)
  std::uint16_t flags = 0;     ///< command_flags
  Eigen::VectorXd tau;         ///< [N m]
};

/// What the receiver accepts: the peer robot, the run and the arm's size.
struct LinkExpectation {
  std::uint32_t robot_id = 0;
  std::uint64_t session_id = 0;
  int dof = 0;
};

/// Writes the datagram of `packet`, MAC'd with `mac`, to out[0, link_state_size(dof)) and
/// returns its size, or 0 when it cannot be encoded (dof outside 1..kLinkMaxDof, v not the
/// size of q, capacity too small, libcrypto failed). Non-finite values are encoded as they are:
/// the receiver rejects them.
std::size_t encode_state(const LinkStatePacket& packet, LinkMac& mac, std::uint8_t* out,
                         std::size_t capacity) noexcept;
/// The same for a Command: returns link_command_size(dof) or 0.
std::size_t encode_command(const LinkCommandPacket& packet, LinkMac& mac, std::uint8_t* out,
                           std::size_t capacity) noexcept;
/// Gives an encoded datagram data[0, size) a new counter and its new MAC, for a re-send
/// (every datagram on the wire has its own counter). False if size is not a datagram's.
bool restamp(std::uint8_t* data, std::size_t size, std::uint64_t counter, LinkMac& mac) noexcept;

/// Decodes a State datagram against `expect`, its MAC checked with `mac`. On Ok fills `out`
/// (its vectors are resized only when their size differs from dof, so a reused packet does not
/// allocate); on any other result `out` is left unchanged.
LinkDecodeResult decode_state(const std::uint8_t* data, std::size_t size,
                              const LinkExpectation& expect, LinkMac& mac,
                              LinkStatePacket& out) noexcept;
LinkDecodeResult decode_command(const std::uint8_t* data, std::size_t size,
                                const LinkExpectation& expect, LinkMac& mac,
                                LinkCommandPacket& out) noexcept;

/// Checks 1-5 only (size bounds, magic, version, MAC) and reads the header, for a robot that
/// learns the session of a new run from its first authentic command. Type, dof, robot,
/// session and the size implied by type and dof are not checked.
LinkDecodeResult peek_header(const std::uint8_t* data, std::size_t size, LinkMac& mac,
                             LinkHeader& out) noexcept;

// --- Receiver-side bookkeeping -------------------------------------------------------------

/// Counters of one receiving direction, a plain struct (written to the run's JSON later).
/// Invariants: received = accepted + rejected; rejected = sum(rejected_by_reason) + duplicated
/// + late. A cycle is "resolved" once: accepted (a packet with its sequence arrived in time) or
/// lost (skipped by a later sequence, or declared missed by the caller at its deadline).
struct LinkCounters {
  std::uint64_t received = 0;    ///< datagrams handed to the tracker
  std::uint64_t accepted = 0;    ///< in order, or ahead of a gap
  std::uint64_t rejected = 0;    ///< failed decoding, duplicated or late
  std::uint64_t lost = 0;        ///< cycles that got no packet in time (gaps and misses)
  std::uint64_t late = 0;        ///< sequence older than the expected one, not seen before
  std::uint64_t duplicated = 0;  ///< sequence already accepted
  std::uint64_t gaps = 0;        ///< number of forward jumps (each adds its size to `lost`)
  /// Decode failures by LinkDecodeResult (index 0, Ok, stays 0).
  std::array<std::uint64_t, kLinkDecodeResultCount> rejected_by_reason{};
  /// Fraction of the last `window_cycles` (<= kLinkSuccessWindow) resolved cycles that were
  /// accepted, as libfranka's control_command_success_rate. 0 before the first cycle.
  double success_rate = 0.0;
  int window_cycles = 0;
};
inline constexpr int kLinkSuccessWindow = 100;

/// The counters as (name, value) pairs, names as in the run's JSON files: received, accepted,
/// rejected, lost, late, duplicated, gaps, then "rejected_<reason>" for every decode failure.
std::vector<std::pair<std::string, std::uint64_t>> counter_fields(const LinkCounters& counters);

/// How an accepted-by-decoding packet's sequence relates to the expected one.
enum class LinkArrival : std::uint8_t {
  InOrder,    ///< sequence == expected: accepted
  Gap,        ///< sequence > expected: accepted, the cycles in between counted lost
  Duplicate,  ///< sequence accepted before: rejected
  Late,       ///< sequence < expected, never accepted (its cycle was already lost): rejected
};
const char* to_string(LinkArrival arrival) noexcept;

/// Classifies the sequences of one stream (say the states a robot sends, k = 0, 1, 2, ...).
/// Allocation-free; every call is O(1) except a gap, O(min(jump, kLinkSuccessWindow)).
class SequenceTracker {
 public:
  explicit SequenceTracker(std::uint64_t first_expected = 0) { reset(first_expected); }
  void reset(std::uint64_t first_expected);

  /// The sequence of a packet that decoded Ok. Accepted when InOrder or Gap.
  LinkArrival arrive(std::uint64_t sequence) noexcept;
  static bool accepted(LinkArrival arrival) {
    return arrival == LinkArrival::InOrder || arrival == LinkArrival::Gap;
  }
  /// A datagram that failed decoding (`reason` != Ok; Ok is ignored).
  void reject(LinkDecodeResult reason) noexcept;
  /// The caller's deadline for the expected cycle passed without a packet: it is lost, and the
  /// tracker expects the next one (a packet of the missed cycle arriving later is Late).
  void miss() noexcept;

  /// The next sequence in order.
  std::uint64_t expected() const { return expected_; }
  const LinkCounters& counters() const { return counters_; }

 private:
  void resolve(bool accepted) noexcept;

  std::uint64_t expected_ = 0;
  std::uint64_t first_ = 0;
  LinkCounters counters_;
  /// window_[s % kLinkSuccessWindow]: whether resolved cycle s was accepted, for the last
  /// kLinkSuccessWindow cycles before expected_.
  std::array<bool, kLinkSuccessWindow> window_{};
  int window_accepted_ = 0;
};

}  // namespace consensus::plant
