#pragma once
// Real time over several hosts (docs/hardware.md, "Several hosts"): each host's CLOCK_MONOTONIC
// against the clock host's, measured over ssh as NTP does, and what the error left after
// every process converts its times by it (realtime::ReferenceTime) does to a run: judged
// before the start (the measurement's uncertainty) and while it runs (the offset's drift).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "consensus/scenario/scenario.hpp"

namespace consensus::launcher {

/// One round trip of a probe (RFC 5905's on-wire rule): the launcher stamps t1 and sends it,
/// the host stamps its arrival t2 and its answer's departure t3, the launcher stamps the
/// answer's arrival t4 (each on its own CLOCK_MONOTONIC; w* the same on CLOCK_REALTIME).
struct ClockProbe {
  std::int64_t t1 = 0, t2 = 0, t3 = 0, t4 = 0;
  std::int64_t w1 = 0, w2 = 0, w3 = 0, w4 = 0;
};

/// A host's CLOCK_MONOTONIC against this one's: offset = ((t2 - t1) + (t3 - t4)) / 2 and,
/// whatever the split of the round trip between the two directions, the true offset lies
/// within half the round trip (t4 - t1) - (t3 - t2) of it; of several rounds the shortest
/// round trip is kept.
struct ClockOffset {
  double offset_s = 0.0;       ///< the host's clock minus this one's (positive: it is ahead)
  double uncertainty_s = 0.0;  ///< half the kept round trip: |true offset - offset_s| <= this
  double round_trip_s = 0.0;
  int rounds = 0;
  /// The same for CLOCK_REALTIME, from the same round: what chrony or PTP keep together
  /// across machines, reported for the lab's information (the run does not use it).
  double wall_offset_s = 0.0;
  std::int64_t measured_at_ns = 0;  ///< t4 of the kept round, this host's CLOCK_MONOTONIC

  /// Takes `probe` if it is the first or its round trip is the shortest so far.
  void add(const ClockProbe& probe);
  std::int64_t offset_ns() const;
  std::int64_t uncertainty_ns() const;
};

/// The offset's change over a run: the start's measurement against the end's.
struct ClockDrift {
  double change_s = 0.0;       ///< end offset - start offset
  double uncertainty_s = 0.0;  ///< the two measurements' uncertainties together
  double interval_s = 0.0;     ///< between the two measurements
  double ppm() const { return interval_s > 0 ? change_s / interval_s * 1e6 : 0.0; }
  double ppm_uncertainty() const { return interval_s > 0 ? uncertainty_s / interval_s * 1e6 : 0.0; }
  /// The worst error of a conversion by the start's offset at the end: |change| + the end
  /// measurement's uncertainty.
  double error_s(const ClockOffset& end) const {
    return (change_s < 0 ? -change_s : change_s) + end.uncertainty_s;
  }
};
ClockDrift drift_between(const ClockOffset& start, const ClockOffset& end);

struct OffsetVerdict {
  std::vector<std::string> refusals, warnings;
};

/// What errors of the hosts' time conversions do to a real-time run of `scenario`: `error_s`
/// bounds, per host, how far its processes' reference clock may be from the clock host's
/// (0 for the clock's host), `described` says where each bound comes from ("host h2's offset
/// is known to +- 0.070 ms"). Refused when an error takes a whole margin, warned about at half
/// or more (the network and the computation get the rest):
/// - edges: a receiver whose reference clock runs e_r ahead of a sender's e_s behind begins its
///   cycle k e_r + e_s early in true time, so a sample on an edge of n steps, due n T after it
///   was sent, may have only n T - e_r - e_s left. Per pair of hosts the tightest edge counts
///   (the smallest n T > 0; zero-delay edges are late in real time anyway). Refused: every
///   sample on it may be late by the clocks alone.
/// - the start: the clock sets the start instant its start lead ahead of its own clock; a host
///   whose conversion errs ahead by that much finds it passed.
/// - silence: a host whose conversion errs behind by e begins e late, so its robots' first
///   reports reach the clock the start lead + e after their admission; the clock takes a robot
///   that long silent (its silence limit) for dead.
/// `running`: the start has passed, only the edges are judged.
OffsetVerdict judge_clock_errors(const scenario::Scenario& scenario,
                                 const std::map<std::string, double>& error_s,
                                 const std::map<std::string, std::string>& described,
                                 bool running = false);

/// Before the start: the errors are the measurements' uncertainties.
OffsetVerdict judge_clock_offsets(const scenario::Scenario& scenario,
                                  const std::map<std::string, ClockOffset>& offsets);

std::string milliseconds_text(double seconds);

}  // namespace consensus::launcher
