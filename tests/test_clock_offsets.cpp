// The launcher's clock-offset rules for real time over several hosts (launch/launcher/
// clock_offsets.hpp, docs/hardware.md "Several hosts"): the NTP on-wire rule and the shortest
// round trip; every process converts by the measured offset, so only its uncertainty (before
// the start) and its drift (while running) are judged, against the tightest edge between two
// hosts, the start lead and the clock's silence limit.
#include <gtest/gtest.h>

#include "clock_offsets.hpp"

namespace consensus::launcher {
namespace {

constexpr std::int64_t kSecond = 1'000'000'000;

// Robots 1 on "a" (the clock's), 2 on "b", 3 on "c"; edges 1 -> 2 of 20 steps and 2 -> 3 and
// 3 -> 2 of 150 steps, steps of 1 ms.
scenario::Scenario three_hosts() {
  scenario::Scenario s;
  s.step = 0.001;
  s.steps = 1000;
  for (auto [id, host] : {std::pair{1, "a"}, {2, "b"}, {3, "c"}}) {
    scenario::RobotSpec r;
    r.id = id;
    r.host = host;
    s.robots.push_back(r);
    s.hosts.push_back(scenario::HostSpec{host, "10.0.0.1", host, ""});
  }
  s.clock_host = "a";
  auto edge = [&](int from, int to, std::int64_t steps) {
    scenario::EdgeSpec e;
    e.from = from;
    e.to = to;
    e.delay_steps = steps;
    e.delay = double(steps) * s.step;
    s.edges.push_back(e);
  };
  edge(1, 2, 20);
  edge(3, 2, 150);
  edge(2, 3, 150);
  return s;
}

ClockOffset measured(double offset_s, double uncertainty_s) {
  ClockOffset c;
  c.offset_s = offset_s;
  c.uncertainty_s = uncertainty_s;
  c.round_trip_s = 2 * uncertainty_s;
  c.rounds = 8;
  return c;
}

TEST(ClockOffsets, TheOnWireRuleKeepsTheShortestRoundTrip) {
  // b's clock is 1000 s ahead; the first round trip is 10 ms long (8 ms out, 2 ms back), the
  // second 1 ms (symmetric): the second is kept, and its offset is exact.
  ClockOffset c;
  const std::int64_t ahead = 1000 * kSecond;
  c.add(ClockProbe{0, 8'000'000 + ahead, 8'000'000 + ahead, 10'000'000, 0, 0, 0, 0});
  EXPECT_EQ(c.rounds, 1);
  EXPECT_NEAR(c.offset_s, 1000.0 + 0.003, 1e-9);  // (8 ms - 2 ms) / 2 off, within 5 ms
  EXPECT_NEAR(c.uncertainty_s, 0.005, 1e-12);
  c.add(ClockProbe{kSecond, kSecond + 500'000 + ahead, kSecond + 600'000 + ahead,
                   kSecond + 1'100'000, 0, 0, 0, 0});
  EXPECT_EQ(c.rounds, 2);
  EXPECT_NEAR(c.offset_s, 1000.0, 1e-9);
  EXPECT_NEAR(c.uncertainty_s, 0.0005, 1e-12);
  EXPECT_EQ(c.offset_ns(), ahead);
  EXPECT_EQ(c.measured_at_ns, kSecond + 1'100'000);
  // A longer round trip later changes nothing.
  c.add(ClockProbe{2 * kSecond, 2 * kSecond + ahead, 2 * kSecond + ahead, 2 * kSecond + 9'000'000,
                   0, 0, 0, 0});
  EXPECT_EQ(c.rounds, 3);
  EXPECT_NEAR(c.uncertainty_s, 0.0005, 1e-12);
}

// PCs booted at different times: offsets of +1000 s and -300 s, measured to 0.1 ms. Every
// process converts by them, so nothing is refused or warned about.
TEST(ClockOffsets, LargeOffsetsKnownPreciselyAreAdmitted) {
  const OffsetVerdict v = judge_clock_offsets(
      three_hosts(),
      {{"a", ClockOffset{}}, {"b", measured(1000.0, 1e-4)}, {"c", measured(-300.0, 1e-4)}});
  EXPECT_TRUE(v.refusals.empty()) << v.refusals.front();
  EXPECT_TRUE(v.warnings.empty()) << v.warnings.front();
}

TEST(ClockOffsets, AnUncertaintyOfHalfTheTightestEdgeIsWarnedTheWholeRefused) {
  // b known to 12 ms: the 20 ms edge 1 -> 2 (a -> b) loses up to 12 ms: warned.
  OffsetVerdict v = judge_clock_offsets(
      three_hosts(), {{"a", ClockOffset{}}, {"b", measured(5.0, 0.012)}, {"c", measured(0, 1e-4)}});
  EXPECT_TRUE(v.refusals.empty());
  ASSERT_EQ(v.warnings.size(), 1u);
  EXPECT_EQ(v.warnings[0],
            "host b's clock offset against a's (the clock's) is known to ± 12.000 ms: a sample on "
            "edge 1 -> 2 (a -> b, 20 steps of 1.000 ms = 20.000 ms to arrive) may lose up to "
            "12.000 ms of that to the clocks, half or more: the network and the sender's "
            "computation get the rest");
  // 25 ms: refused, and the 150 ms edges between b and c (25.1 ms of 150) are fine.
  v = judge_clock_offsets(
      three_hosts(), {{"a", ClockOffset{}}, {"b", measured(5.0, 0.025)}, {"c", measured(0, 1e-4)}});
  ASSERT_EQ(v.refusals.size(), 1u);
  EXPECT_NE(v.refusals[0].find("edge 1 -> 2 (a -> b, 20 steps"), std::string::npos);
  EXPECT_NE(v.refusals[0].find("so every sample on it may be late by the clocks alone"),
            std::string::npos);
  EXPECT_TRUE(v.warnings.empty());
  // Between two hosts that are not the clock's, both uncertainties count: 40 + 40 of 150 ms.
  v = judge_clock_offsets(
      three_hosts(),
      {{"a", ClockOffset{}}, {"b", measured(-7.0, 0.040)}, {"c", measured(9.0, 0.040)}});
  ASSERT_EQ(v.refusals.size(), 1u);  // 1 -> 2 (40 of 20 ms)
  ASSERT_EQ(v.warnings.size(), 2u);  // 2 -> 3 and 3 -> 2 (80 of 150 ms)
  EXPECT_NE(v.warnings[0].find("host b's clock offset against a's (the clock's) is known to ± "
                               "40.000 ms and host c's"),
            std::string::npos)
      << v.warnings[0];
}

TEST(ClockOffsets, TheStartLeadAndTheSilenceLimitBoundTheUncertaintyToo) {
  // Only robots on "b", with 10 s edges: the start lead (0.5 s) and the silence limit (1.5 s)
  // are what 0.3 s and 1.1 s of uncertainty reach.
  scenario::Scenario s = three_hosts();
  for (auto& e : s.edges) {
    e.delay_steps = 10000;
    e.delay = 10.0;
  }
  OffsetVerdict v = judge_clock_offsets(s, {{"a", ClockOffset{}}, {"b", measured(0, 0.3)}});
  EXPECT_TRUE(v.refusals.empty());
  ASSERT_EQ(v.warnings.size(), 2u);  // half the start lead; 0.8 s of the 1.5 s silence
  EXPECT_NE(v.warnings[0].find("the start instant, which the clock sets 500.000 ms ahead"),
            std::string::npos);
  EXPECT_NE(v.warnings[1].find("their first reports may reach the clock up to 800.000 ms"),
            std::string::npos);
  v = judge_clock_offsets(s, {{"a", ClockOffset{}}, {"b", measured(0, 1.1)}});
  ASSERT_EQ(v.refusals.size(), 2u);
  EXPECT_NE(v.refusals[0].find("so it may have passed there"), std::string::npos);
  EXPECT_NE(v.refusals[1].find("takes a robot silent for 1500.000 ms for dead"), std::string::npos);
}

TEST(ClockOffsets, DriftIsTheOffsetsChangeAndWhileRunningOnlyTheEdgesCount) {
  ClockOffset start = measured(1000.0, 1e-4);
  start.measured_at_ns = 0;
  ClockOffset end = measured(1000.0 + 0.003, 2e-4);  // +3 ms in 100 s: 30 ppm
  end.measured_at_ns = 100 * kSecond;
  const ClockDrift d = drift_between(start, end);
  EXPECT_NEAR(d.change_s, 0.003, 1e-9);
  EXPECT_NEAR(d.uncertainty_s, 3e-4, 1e-12);
  EXPECT_NEAR(d.interval_s, 100.0, 1e-12);
  EXPECT_NEAR(d.ppm(), 30.0, 1e-4);
  EXPECT_NEAR(d.ppm_uncertainty(), 3.0, 1e-6);
  EXPECT_NEAR(d.error_s(end), 0.0032, 1e-9);
  // 15 ms of error while running: half the 20 ms edge (warned), far from the start's rules.
  const OffsetVerdict v =
      judge_clock_errors(three_hosts(), {{"b", 0.015}}, {{"b", "host b's offset moved"}}, true);
  EXPECT_TRUE(v.refusals.empty());
  ASSERT_EQ(v.warnings.size(), 1u);
  EXPECT_EQ(v.warnings[0].rfind("host b's offset moved: a sample on edge 1 -> 2", 0), 0u);
  // 0.6 s: every edge of b is refused, but not the start nor the silence (they have passed).
  const OffsetVerdict late = judge_clock_errors(three_hosts(), {{"b", 0.6}}, {}, true);
  EXPECT_EQ(late.refusals.size(), 3u);
  for (const std::string& r : late.refusals)
    EXPECT_NE(r.find("a sample on edge"), std::string::npos) << r;
}

}  // namespace
}  // namespace consensus::launcher
