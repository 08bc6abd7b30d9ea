// The timing pieces of the real-time loops (consensus/realtime/realtime.hpp): absolute deadlines on
// CLOCK_MONOTONIC, the loop figures and their quantiles, host settings that never fail
// and name what they were refused.
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "consensus/realtime/realtime.hpp"

namespace {

using namespace consensus::realtime;

TEST(Realtime, SleepUntilAnAbsoluteDeadlineNeverReturnsEarly) {
  const std::int64_t start = monotonic_ns();
  for (int k = 1; k <= 5; ++k) {
    const std::int64_t deadline = start + k * 2000000;  // 2 ms periods
    sleep_until_ns(deadline);
    EXPECT_GE(monotonic_ns(), deadline);
  }
  const std::int64_t before = monotonic_ns();
  sleep_until_ns(before - 1000000);  // a past deadline: at once
  EXPECT_LT(monotonic_ns() - before, 50000000);
}

// A PC booted 1000 s after the clock's host (its CLOCK_MONOTONIC 1000 s behind): the start
// instant it is given is 1000 s earlier on its own clock, its stamps 1000 s later on the
// reference, and the two conversions undo each other.
TEST(Realtime, ReferenceTimeConvertsBetweenTheHostClockAndTheReference) {
  const std::int64_t behind = -1000 * std::int64_t(1000000000);
  const ReferenceTime base(behind, 250000);
  EXPECT_EQ(base.offset_ns(), behind);
  EXPECT_EQ(base.uncertainty_ns(), 250000);
  const std::int64_t start_reference = 5000 * std::int64_t(1000000000);
  EXPECT_EQ(base.to_local(start_reference), start_reference + behind);
  EXPECT_EQ(base.to_reference(base.to_local(start_reference)), start_reference);
  const std::int64_t before = monotonic_ns();
  const std::int64_t now = base.now_ns();
  const std::int64_t after = monotonic_ns();
  EXPECT_GE(now, before - behind);
  EXPECT_LE(now, after - behind);
  const ReferenceTime reference;  // the clock's host itself
  EXPECT_EQ(reference.to_local(start_reference), start_reference);
  EXPECT_EQ(reference.to_reference(start_reference), start_reference);
}

TEST(Realtime, QuantilesByNearestRank) {
  Distribution d;
  EXPECT_EQ(d.quantile(0.5), 0);
  for (int v = 100; v >= 1; --v) d.add(v);
  EXPECT_EQ(d.count(), 100u);
  EXPECT_EQ(d.max(), 100);
  EXPECT_EQ(d.quantile(0.0), 1);
  EXPECT_EQ(d.quantile(0.5), 51);  // rank round(0.5 * 99) = 50 of 0..99
  EXPECT_EQ(d.quantile(0.99), 99);
  EXPECT_EQ(d.quantile(1.0), 100);
}

TEST(Realtime, LoopStatsCountMissesAndPeriodJitter) {
  const std::int64_t T = 1000;
  LoopStats stats(T, 8);
  stats.cycle(0, 10, 200);        // on time
  stats.cycle(1000, 1000, 1900);  // on time, period 990: jitter 10
  stats.cycle(2000, 2500, 3100);  // work ends after the next start: a miss; jitter 500
  stats.cycle(3000, 3100, 3200);  // period 600: jitter 400
  EXPECT_EQ(stats.cycles(), 4);
  EXPECT_EQ(stats.deadline_misses(), 1);
  EXPECT_EQ(stats.jitter().count(), 3u);
  EXPECT_EQ(stats.jitter().max(), 500);
  EXPECT_EQ(stats.wake_latency().max(), 500);
}

TEST(Realtime, HostSettingsNeverFailAndSayWhatWasRefused) {
  HostRequest request;
  request.fifo = false;  // a test must not change its own scheduling for the other tests
  request.lock_memory = false;
  request.idle_exit_latency_us = -1;  // tested alone below
  request.cpu = 1000;                 // no such CPU here: refused, named
  const HostGrant grant = apply_host_settings(request);
  EXPECT_FALSE(grant.pinned);
  ASSERT_EQ(grant.refused.size(), 1u);
  EXPECT_NE(grant.refused[0].find("affinity to CPU"), std::string::npos) << grant.refused[0];
  EXPECT_NE(grant.summary().find("normal priority"), std::string::npos);
}

TEST(Realtime, TheIdleStateLimitIsHeldOrItsRefusalNamed) {
  HostRequest request;
  request.fifo = false;
  request.lock_memory = false;
  request.idle_exit_latency_us = 0;
  const bool permitted = access("/dev/cpu_dma_latency", W_OK) == 0;
  const HostGrant grant = apply_host_settings(request);
  if (!permitted) {
    EXPECT_FALSE(grant.idle_limited);
    ASSERT_EQ(grant.refused.size(), 1u);
    EXPECT_NE(grant.refused[0].find("idle-state limit (/dev/cpu_dma_latency) not permitted"),
              std::string::npos)
        << grant.refused[0];
    return;
  }
  ASSERT_TRUE(grant.idle_limited) << grant.refused.at(0);
  EXPECT_TRUE(grant.refused.empty());
  // The machine's limit is the least of the requests held; ours, 0, stays after the call.
  std::ifstream device("/dev/cpu_dma_latency", std::ios::binary);
  std::int32_t limit = -1;
  ASSERT_TRUE(device.read(reinterpret_cast<char*>(&limit), sizeof limit));
  EXPECT_EQ(limit, 0);
  // Where no cpuidle driver chooses the idle states (a VM that halts its vCPUs), it says so.
  ASSERT_FALSE(grant.cpuidle_driver.empty());
  const std::string enforced_by = grant.cpuidle_driver == "none"
                                      ? "no cpuidle driver: not enforced here"
                                      : grant.cpuidle_driver;
  EXPECT_NE(grant.summary().find(", idle exit latency <= 0 us (" + enforced_by + ")"),
            std::string::npos)
      << grant.summary();
}

TEST(Realtime, TheProbeNamesTheIdleStateLimitItWouldBeRefused) {
  HostRequest request;
  request.fifo = false;
  request.lock_memory = false;
  const HostGrant grant = probe_host_settings(request);
  const bool permitted = access("/dev/cpu_dma_latency", W_OK) == 0;
  EXPECT_EQ(grant.idle_limited, permitted);
  EXPECT_EQ(grant.refused.size(), permitted ? 0u : 1u);
}

}  // namespace
