// Sample batches per edge (run::sample_batches): every cycle keeps positive lookahead, and
// a step-by-step replay of the agents' stepping and flushing rules never deadlocks with them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "consensus/run/window.hpp"
#include "consensus/scenario/scenario.hpp"

using consensus::scenario::EdgeSpec;
using consensus::scenario::Scenario;

namespace {

using consensus::run::kMaxSampleBatch;
using consensus::run::sample_batch;
using consensus::run::sample_batches;
using consensus::scenario::EdgeSpec;
using consensus::scenario::Scenario;

Scenario paper(const std::string& name) {
  return consensus::scenario::load_scenario_file(std::string(CONSENSUS_SOURCE_DIR) +
                                                 "/launch/scenarios/" + name + ".yaml");
}

std::int64_t lookahead(const EdgeSpec& e) { return std::max<std::int64_t>(e.delay_steps, 1); }

// Smallest sum of (L + 1 - b) over the directed cycles (Floyd-Warshall over robot indices;
// max() if the graph has none). The replay below shows why >= 1 is what matters: a robot waiting
// over l -> i trails by at least L + 1 - b steps, so around a cycle it would trail itself.
std::int64_t tightest_cycle(const Scenario& s, const std::vector<std::int32_t>& batches) {
  constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::max() / 4;
  const std::size_t n = s.robots.size();
  std::vector<std::vector<std::int64_t>> d(n, std::vector<std::int64_t>(n, kNone));
  for (std::size_t e = 0; e < s.edges.size(); ++e) {
    const auto from = std::size_t(s.robot_index(s.edges[e].from));
    const auto to = std::size_t(s.robot_index(s.edges[e].to));
    d[from][to] = std::min(d[from][to], lookahead(s.edges[e]) + 1 - batches[e]);
  }
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j)
        if (d[i][k] < kNone && d[k][j] < kNone) d[i][j] = std::min(d[i][j], d[i][k] + d[k][j]);
  std::int64_t tightest = kNone;
  for (std::size_t i = 0; i < n; ++i) tightest = std::min(tightest, d[i][i]);
  return tightest == kNone ? std::numeric_limits<std::int64_t>::max() : tightest;
}

double messages_per_step(const std::vector<std::int32_t>& batches) {
  double sum = 0.0;
  for (std::int32_t b : batches) sum += 1.0 / double(b);
  return sum;
}

// The agents' rules (Stepper::advance), without DDS: sample 0 is sent to every edge at
// the start; a robot computes step p when each in-edge has delivered sample p - d + 1 (p for
// d = 0) and p < grant; the sample it then has joins each out-edge's batch, which is sent when
// full; a robot paused by the grant and the one at the horizon send everything they hold. The
// grant is min(p) + window, as if every robot reported at once. Returns the steps reached when
// nothing moves any more.
std::vector<std::int64_t> replay(const Scenario& s, const std::vector<std::int32_t>& batches,
                                 std::int64_t steps, std::int64_t window) {
  const std::size_t n = s.robots.size();
  std::vector<std::int64_t> p(n, 0);
  std::vector<std::int64_t> delivered(s.edges.size(), 1);  // samples < this have arrived
  auto needed = [&](const EdgeSpec& e, std::int64_t k) {
    return std::max<std::int64_t>(e.delay_steps == 0 ? k : k - e.delay_steps + 1, 0);
  };
  for (bool moved = true; moved;) {
    moved = false;
    const std::int64_t grant = *std::min_element(p.begin(), p.end()) + window;
    for (std::size_t r = 0; r < n; ++r) {
      const int id = s.robots[r].id;
      for (;;) {
        if (p[r] >= steps || p[r] >= grant) break;
        bool ready = true;
        for (std::size_t e = 0; e < s.edges.size() && ready; ++e)
          if (s.edges[e].to == id && delivered[e] <= needed(s.edges[e], p[r])) ready = false;
        if (!ready) break;
        ++p[r];
        moved = true;
        for (std::size_t e = 0; e < s.edges.size(); ++e)
          if (s.edges[e].from == id && p[r] + 1 - delivered[e] >= batches[e])
            delivered[e] = p[r] + 1;
      }
      if (p[r] == steps || p[r] == grant)  // paused by the grant or done: everything goes out
        for (std::size_t e = 0; e < s.edges.size(); ++e)
          if (s.edges[e].from == id && delivered[e] != p[r] + 1) {
            delivered[e] = p[r] + 1;
            moved = true;
          }
    }
  }
  return p;
}

bool finishes(const Scenario& s, const std::vector<std::int32_t>& batches, std::int64_t steps,
              std::int64_t window) {
  const std::vector<std::int64_t> p = replay(s, batches, steps, window);
  return std::all_of(p.begin(), p.end(), [&](std::int64_t k) { return k == steps; });
}

struct Edge {
  int from, to;
  std::int64_t delay_steps;
};

// Robots 1..n, one-joint arms (only the graph matters here), 1 ms steps.
Scenario one_joint_robots(int robots, const std::vector<Edge>& edges) {
  std::string yaml =
      "name: batches\ntime: {step: 0.001, horizon: 1}\n"
      "controller: {alpha: 1, K: 1, Gamma: 0, lambda1: 1, lambda2: 10}\nrobots:\n";
  for (int r = 1; r <= robots; ++r)
    yaml += "  - {id: " + std::to_string(r) + ", links: [{mass: 1, length: 1}], q0: [0.1], " +
            "ahat0: [0.5]}\n";
  yaml += "graph:\n  edges:\n";
  for (const Edge& e : edges)
    yaml += "    - {from: " + std::to_string(e.from) + ", to: " + std::to_string(e.to) +
            ", delay: " + std::to_string(double(e.delay_steps) / 1000.0) + "}\n";
  return consensus::scenario::load_scenario_string(yaml);
}

// A random graph: a directed ring over three quarters of the robots, random chords, and the
// last quarter fed from the ring (edges that leave the ring's component).
Scenario random_graph(std::mt19937& rng, int robots) {
  const std::int64_t delays[] = {0, 0, 0, 1, 2, 3, 5, 13, 40, 300};
  std::set<std::pair<int, int>> pairs;
  const int ring = robots - robots / 4;
  for (int r = 1; r <= ring; ++r) pairs.insert({r, r % ring + 1});
  std::uniform_int_distribution<int> any(1, robots), on_ring(1, ring);
  for (int c = 0; c < robots; ++c) {
    const int from = c % 3 == 0 ? on_ring(rng) : any(rng), to = any(rng);
    if (from != to) pairs.insert({from, to});
  }
  for (int r = ring + 1; r <= robots; ++r) pairs.insert({on_ring(rng), r});
  std::uniform_int_distribution<std::size_t> pick(0, std::size(delays) - 1);
  std::vector<Edge> edges;
  for (auto [from, to] : pairs) edges.push_back({from, to, delays[pick(rng)]});
  return one_joint_robots(robots, edges);
}

TEST(SampleBatches, PaperCases) {
  // Case 1: 2 -> 3 -> 6 -> 2 is a zero-delay cycle, one step of lookahead per edge: one message
  // per step each. The edges of 5, 1 and 4 leave their components: nothing held there can hold
  // the sender up.
  const auto case1 = paper("paper-case1");
  for (auto [from, to] : {std::pair{2, 3}, {3, 6}, {6, 2}})
    EXPECT_EQ(sample_batch(case1, from, to), 1) << from << " -> " << to;
  for (auto [from, to] : {std::pair{5, 1}, {5, 4}, {1, 2}, {4, 3}})
    EXPECT_EQ(sample_batch(case1, from, to), kMaxSampleBatch) << from << " -> " << to;
  // Case 2 is strongly connected with uniform delays; each cycle's lookahead is shared out.
  for (const auto& name : {"paper-case1", "paper-case2-T0.02", "paper-case2-T1"}) {
    const auto s = paper(name);
    const auto batches = sample_batches(s);
    EXPECT_GE(tightest_cycle(s, batches), 1) << name;
    EXPECT_TRUE(finishes(s, batches, 3000, 1000)) << name;
  }
}

TEST(SampleBatches, AZeroDelayEdgeOnACycleWithLookaheadBatchesSeveralSteps) {
  // {1, 2, 3} is strongly connected (delays 5, 8, 0, 2 steps) and feeds 4 over a zero-delay
  // edge. With b = max(delay, 1) the zero-delay edge 2 -> 3 would need a message per step;
  // the cycle 1 -> 2 -> 3 -> 1 has 8 steps of lookahead to share.
  const auto s = one_joint_robots(4, {{1, 2, 5}, {2, 1, 8}, {2, 3, 0}, {3, 1, 2}, {2, 4, 0}});
  const auto batches = sample_batches(s);
  EXPECT_GE(sample_batch(s, 2, 3), 2);
  EXPECT_EQ(sample_batch(s, 2, 4), kMaxSampleBatch);  // leaves the component
  EXPECT_GE(tightest_cycle(s, batches), 1);
  // Fewer messages than one batch of max(delay, 1) per edge: 1/5 + 1/8 + 1 + 1/2 on the cycle.
  EXPECT_LT(messages_per_step(batches) - 1.0 / kMaxSampleBatch, 1.0 / 5 + 1.0 / 8 + 1 + 1.0 / 2);
  EXPECT_TRUE(finishes(s, batches, 500, 1000));
  EXPECT_TRUE(finishes(s, batches, 500, 1));  // a one-step window flushes at every grant
  EXPECT_THROW(sample_batch(s, 4, 2), std::invalid_argument);  // no such edge
  EXPECT_THROW(sample_batch(s, 1, 9), std::invalid_argument);
}

TEST(SampleBatches, TheReplayCatchesADeadlock) {
  // Two robots on a zero-delay cycle, each holding back two samples: each waits for the
  // sample the other holds (the cycle's L + 1 - b add up to 0). The replay must see it, or the
  // test below proves nothing.
  const auto s = one_joint_robots(2, {{1, 2, 0}, {2, 1, 0}});
  EXPECT_EQ(sample_batches(s), (std::vector<std::int32_t>{1, 1}));
  EXPECT_TRUE(finishes(s, {1, 1}, 100, 1000));
  EXPECT_TRUE(finishes(s, {2, 1}, 100, 1000));  // sum of L + 1 - b is 1: still fine
  EXPECT_EQ(tightest_cycle(s, {2, 2}), 0);
  EXPECT_FALSE(finishes(s, {2, 2}, 100, 1000));
}

TEST(SampleBatches, RandomGraphsKeepLookaheadAndNeverDeadlock) {
  std::mt19937 rng(2026);
  double before = 0.0, after = 0.0;
  for (int trial = 0; trial < 40; ++trial) {
    const Scenario s = random_graph(rng, 4 + trial % 20);
    const std::vector<std::int32_t> batches = sample_batches(s);
    ASSERT_EQ(batches.size(), s.edges.size());
    const std::vector<int> component = s.graph().strong_components();
    for (std::size_t e = 0; e < s.edges.size(); ++e) {
      EXPECT_GE(batches[e], 1);
      EXPECT_LE(batches[e], kMaxSampleBatch);
      const bool leaves = component[std::size_t(s.robot_index(s.edges[e].from))] !=
                          component[std::size_t(s.robot_index(s.edges[e].to))];
      if (leaves) {
        EXPECT_EQ(batches[e], kMaxSampleBatch);
      }
      // The rule before the potentials: b = min(L, kMaxSampleBatch) inside a component.
      before += leaves
                    ? 1.0 / kMaxSampleBatch
                    : 1.0 / double(std::min<std::int64_t>(lookahead(s.edges[e]), kMaxSampleBatch));
    }
    after += messages_per_step(batches);
    EXPECT_GE(tightest_cycle(s, batches), 1) << "trial " << trial;
    EXPECT_TRUE(finishes(s, batches, 400, 1000)) << "trial " << trial;
    EXPECT_TRUE(finishes(s, batches, 400, 7)) << "trial " << trial;
    EXPECT_EQ(sample_batches(s), batches);  // the same batches in every process
  }
  // The potentials lower the messages per step (edges leaving components aside).
  EXPECT_LT(after, before);
}

}  // namespace
