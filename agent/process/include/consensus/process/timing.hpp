#pragma once
// Every fixed time of the agent's stepping and pacing, in one place: what each is and why it
// has its value. The times a user sets (discovery, stall, heartbeat) are Timeouts, not here.
#include <chrono>

namespace consensus::process::timing {

using std::chrono::milliseconds;

/// Discovery: how often the agent looks again whether every stream of its edges is matched.
/// Matching takes milliseconds; a look costs microseconds, so a short poll only shortens the
/// start of a run.
inline constexpr milliseconds kDiscoveryPoll{2};

/// A full writer history: the longest single wait for an out-neighbour's acks. Between two,
/// the main thread checks the stop, the clock and the stall timeout, so a dead neighbour is
/// still named within one slice; acks normally come in well under a millisecond.
inline constexpr milliseconds kAckWaitSlice{20};

/// After the horizon: the longest single wait for the clock's stop, between which the agent
/// keeps draining its in-edges (a neighbour still finishing must never block on it) and looks
/// whether the clock is still there.
inline constexpr milliseconds kHorizonStopPoll{20};

/// After a failure: how long the agent still tries to deliver its pending samples, and then
/// its failure report, before it exits. Long enough for a busy host's acks, short enough that
/// a failed run ends promptly (the clock names the cause from the report it did get).
inline constexpr milliseconds kFailureFlushLimit{2000};
inline constexpr milliseconds kFailureReportDelivery{2000};

/// A secure run: Cyclone may drop the clock's endpoints and match them again while it redoes
/// an authentication handshake (seen on a starved host). A clock missing for less than this is
/// that, not a dead clock; grants are transient-local, so nothing of it is lost meanwhile. Plain
/// runs keep the immediate verdict. The price is that a secure run names a clock that really
/// died up to 3 s later.
inline constexpr milliseconds kSecureClockGrace{3000};

// ---- Real time (docs/hardware.md, "Real-time mode")

/// Waiting for the clock's start instant: how often the agent looks for the grant.
inline constexpr milliseconds kStartPoll{5};
/// Waiting for the start instant, a link robot hears from its agent at least this often: its
/// watchdog (no command for 2 x link_timeout) must not take a waiting agent for a dead one,
/// which holds for every link_timeout above 50 ms.
inline constexpr milliseconds kLinkKeepAliveEvery{100};
/// Before the start instant: how often the agent looks whether every in-neighbour's initial
/// sample (sample 0) has arrived. One millisecond: the start is at most this late to notice.
inline constexpr milliseconds kInitialSamplePoll{1};
/// The periodic loop checks the stop and the clock at most this often: a check costs tens of
/// microseconds and a cycle may be one millisecond long. A stopped clock is still named well
/// inside the clock's own silence timeout.
inline constexpr milliseconds kRealtimeCheckEvery{20};
/// The periodic loop reports its progress (and timing figures) this often: the clock's live
/// view and its silence timeout (1.5 s by default) need reports, every cycle would be load.
inline constexpr milliseconds kRealtimeReportEvery{100};

}  // namespace consensus::process::timing
