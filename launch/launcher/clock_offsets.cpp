#include "clock_offsets.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "consensus/run/discovery.hpp"
#include "consensus/run/timeouts.hpp"

namespace consensus::launcher {

using scenario::EdgeSpec;
using scenario::RobotSpec;
using scenario::Scenario;

void ClockOffset::add(const ClockProbe& p) {
  const double round_trip = double((p.t4 - p.t1) - (p.t3 - p.t2)) * 1e-9;
  if (rounds++ > 0 && round_trip >= round_trip_s) return;
  offset_s = (double(p.t2 - p.t1) + double(p.t3 - p.t4)) * 0.5e-9;
  round_trip_s = round_trip;
  uncertainty_s = round_trip / 2;
  wall_offset_s = (double(p.w2 - p.w1) + double(p.w3 - p.w4)) * 0.5e-9;
  measured_at_ns = p.t4;
}

std::int64_t ClockOffset::offset_ns() const { return std::llround(offset_s * 1e9); }
std::int64_t ClockOffset::uncertainty_ns() const {
  return std::int64_t(std::ceil(uncertainty_s * 1e9));
}

ClockDrift drift_between(const ClockOffset& start, const ClockOffset& end) {
  ClockDrift d;
  d.change_s = end.offset_s - start.offset_s;
  d.uncertainty_s = start.uncertainty_s + end.uncertainty_s;
  d.interval_s = double(end.measured_at_ns - start.measured_at_ns) * 1e-9;
  return d;
}

std::string milliseconds_text(double seconds) {
  char text[32];
  std::snprintf(text, sizeof text, "%.3f ms", seconds * 1e3);
  return text;
}

namespace {

constexpr const char* kAdvice =
    "; the offsets must be measured over a faster connection or the hosts' clocks kept in step "
    "(docs/hardware.md, \"Several hosts\")";

}  // namespace

OffsetVerdict judge_clock_errors(const Scenario& scenario,
                                 const std::map<std::string, double>& error_s,
                                 const std::map<std::string, std::string>& described,
                                 bool running) {
  OffsetVerdict verdict;
  const double lead = std::chrono::duration<double>(run::kDefaultStartLead).count();
  const double silence =
      std::chrono::duration<double>(
          std::max(run::Timeouts{}.silence, run::scaled_silence_limit(int(scenario.robots.size()))))
          .count();
  auto error_of = [&](const std::string& host) {
    const auto found = error_s.find(host);
    return found == error_s.end() ? 0.0 : found->second;
  };
  auto description = [&](const std::string& host) {
    const auto found = described.find(host);
    return found == described.end() ? "host " + host : found->second;
  };
  for (const auto& [name, error] : error_s) {
    const bool has_robots = std::any_of(scenario.robots.begin(), scenario.robots.end(),
                                        [&](const RobotSpec& r) { return r.host == name; });
    if (name == scenario.clock_host || !has_robots || running) continue;
    std::ostringstream text;
    text << description(name) << ": ";
    if (error >= lead / 2) {
      text << "the start instant, which the clock sets " << milliseconds_text(lead)
           << " ahead of its own clock, may be up to " << milliseconds_text(error) << " nearer on "
           << name;
      if (error >= lead) {
        text << ", so it may have passed there before the grant arrives";
        verdict.refusals.push_back(text.str() + kAdvice);
      } else {
        text << ", half or more of that lead";
        verdict.warnings.push_back(text.str());
      }
      text.str("");
      text << description(name) << ": ";
    }
    if (error + lead >= silence / 2) {
      text << "its robots may begin their cycles up to " << milliseconds_text(error)
           << " late, so their first reports may reach the clock up to "
           << milliseconds_text(error + lead) << " after it admitted them (with the "
           << milliseconds_text(lead) << " start lead)";
      if (error + lead >= silence) {
        text << ", and the clock takes a robot silent for " << milliseconds_text(silence)
             << " for dead";
        verdict.refusals.push_back(text.str() + kAdvice);
      } else {
        text << ", half or more of the " << milliseconds_text(silence)
             << " after which the clock takes a silent robot for dead";
        verdict.warnings.push_back(text.str());
      }
    }
  }
  std::map<int, std::string> host_of;
  for (const RobotSpec& r : scenario.robots) host_of[r.id] = r.host;
  std::map<std::pair<std::string, std::string>, const EdgeSpec*> tightest;
  for (const EdgeSpec& e : scenario.edges) {
    const std::string& from = host_of[e.from];
    const std::string& to = host_of[e.to];
    if (from == to || e.delay_steps == 0) continue;
    const EdgeSpec*& kept = tightest[{from, to}];
    if (!kept || e.delay < kept->delay) kept = &e;
  }
  for (const auto& [hosts, edge] : tightest) {
    const auto& [sender, receiver] = hosts;
    const double taken = error_of(sender) + error_of(receiver);
    if (taken <= 0 || taken < edge->delay / 2) continue;
    std::ostringstream text;
    if (error_of(sender) > 0) text << description(sender);
    if (error_of(sender) > 0 && error_of(receiver) > 0) text << " and ";
    if (error_of(receiver) > 0) text << description(receiver);
    text << ": a sample on edge " << edge->from << " -> " << edge->to << " (" << sender << " -> "
         << receiver << ", " << edge->delay_steps << " steps of "
         << milliseconds_text(scenario.step) << " = " << milliseconds_text(edge->delay)
         << " to arrive) may lose up to " << milliseconds_text(taken) << " of that to the clocks";
    if (taken >= edge->delay) {
      text << ", so every sample on it may be late by the clocks alone";
      verdict.refusals.push_back(text.str() + kAdvice);
    } else {
      text << ", half or more: the network and the sender's computation get the rest";
      verdict.warnings.push_back(text.str());
    }
  }
  return verdict;
}

OffsetVerdict judge_clock_offsets(const Scenario& scenario,
                                  const std::map<std::string, ClockOffset>& offsets) {
  std::map<std::string, double> error;
  std::map<std::string, std::string> described;
  for (const auto& [name, c] : offsets) {
    if (name == scenario.clock_host) continue;
    error[name] = c.uncertainty_s;
    described[name] = "host " + name + "'s clock offset against " + scenario.clock_host +
                      "'s (the clock's) is known to ± " + milliseconds_text(c.uncertainty_s);
  }
  return judge_clock_errors(scenario, error, described);
}

}  // namespace consensus::launcher
