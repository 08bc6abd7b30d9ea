// DelayQueue: the per-edge evaluation rule of SPEC 7.1 and its bounded memory.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <stdexcept>

#include "consensus/method/delay_queue.hpp"

using consensus::method::DelayQueue;
using consensus::method::Sample;
using consensus::method::Stage;

namespace {

using consensus::method::DelayQueue;
using consensus::method::Sample;
using consensus::method::Stage;

constexpr int kSender = 7;

// Every sample carries values that name its step, so a lookup of the wrong sample cannot pass.
double q0_of(std::int64_t k) { return 1000.0 + double(k); }
double q1_of(std::int64_t k) { return -2000.0 - 2.0 * double(k); }
double v0_of(std::int64_t k) { return 0.25 + double(k); }
double v1_of(std::int64_t k) { return 5000.0 + 4.0 * double(k); }

Sample make_sample(std::int64_t k, int robot = kSender) {
  Sample s;
  s.robot = robot;
  s.step = k;
  s.t = double(k) * 1e-3;
  s.q = Eigen::Vector2d(q0_of(k), q1_of(k));
  s.vhat = Eigen::Vector2d(v0_of(k), v1_of(k));
  s.qdot_r = Eigen::Vector2d(-1.0, -1.0);
  return s;
}

// What sample index s yields: the sample itself, or the initial history (q(0), 0) below 0.
void expected_at(std::int64_t s, Eigen::Vector2d& q, Eigen::Vector2d& v) {
  if (s < 0) {
    q << q0_of(0), q1_of(0);
    v.setZero();
  } else {
    q << q0_of(s), q1_of(s);
    v << v0_of(s), v1_of(s);
  }
}

// SPEC 7.1, written independently of the implementation.
void expected_lookup(std::int64_t n, std::int64_t k, Stage stage, Eigen::Vector2d& q,
                     Eigen::Vector2d& v) {
  if (n == 0) return expected_at(k, q, v);
  if (stage == Stage::Start) return expected_at(k - n, q, v);
  if (stage == Stage::End) return expected_at(k - n + 1, q, v);
  Eigen::Vector2d qa, va, qb, vb;
  expected_at(k - n, qa, va);
  expected_at(k - n + 1, qb, vb);
  q = 0.5 * (qa + qb);
  v = 0.5 * (va + vb);
}

// Looks up every stage of step k and compares exactly (all test values are dyadic).
void check_step(const DelayQueue& queue, std::int64_t k) {
  for (Stage stage : {Stage::Start, Stage::Middle, Stage::End}) {
    Eigen::Vector2d q, v, q_want, v_want;
    queue.lookup(k, stage, q, v);
    expected_lookup(queue.delay_steps(), k, stage, q_want, v_want);
    ASSERT_EQ(q, q_want) << "step " << k << " stage " << int(stage);
    ASSERT_EQ(v, v_want) << "step " << k << " stage " << int(stage);
  }
}

void push_through(DelayQueue& queue, std::int64_t last) {
  for (std::int64_t s = queue.newest() + 1; s <= last; ++s) queue.push(make_sample(s));
}

TEST(DelayQueue, PositiveDelayStagesReadTheRightSamples) {
  const std::int64_t n = 3;
  DelayQueue queue(kSender, 2, n);
  push_through(queue, 20);
  // k = 10: Start -> sample 7, Middle -> mean(7, 8), End -> sample 8; spelled out once.
  Eigen::Vector2d q, v;
  queue.lookup(10, Stage::Start, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1007.0, -2014.0));
  EXPECT_EQ(v, Eigen::Vector2d(7.25, 5028.0));
  queue.lookup(10, Stage::Middle, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1007.5, -2015.0));
  EXPECT_EQ(v, Eigen::Vector2d(7.75, 5030.0));
  queue.lookup(10, Stage::End, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1008.0, -2016.0));
  EXPECT_EQ(v, Eigen::Vector2d(8.25, 5032.0));
  for (std::int64_t k = 0; k <= 18; ++k) check_step(queue, k);
}

TEST(DelayQueue, UnitDelayEndStageIsTheCurrentSample) {
  DelayQueue queue(kSender, 2, 1);
  push_through(queue, 5);
  Eigen::Vector2d q, v;
  queue.lookup(5, Stage::Start, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1004.0, -2008.0));
  queue.lookup(5, Stage::End, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1005.0, -2010.0));
  EXPECT_EQ(v, Eigen::Vector2d(5.25, 5020.0));
  // Step 0 with n = 1: Start is the initial history (vhat = 0), End sample 0, Middle between.
  queue.lookup(0, Stage::Middle, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1000.0, -2000.0));
  EXPECT_EQ(v, Eigen::Vector2d(0.125, 2500.0));
  for (std::int64_t k = 0; k <= 5; ++k) check_step(queue, k);
}

TEST(DelayQueue, ZeroDelayHoldsSampleKOverTheStep) {
  DelayQueue queue(kSender, 2, 0);
  push_through(queue, 6);
  for (Stage stage : {Stage::Start, Stage::Middle, Stage::End}) {
    Eigen::Vector2d q, v;
    queue.lookup(4, stage, q, v);
    EXPECT_EQ(q, Eigen::Vector2d(1004.0, -2008.0));
    EXPECT_EQ(v, Eigen::Vector2d(4.25, 5016.0));
  }
  for (std::int64_t k = 0; k <= 6; ++k) check_step(queue, k);
}

TEST(DelayQueue, NegativeIndicesGiveTheInitialHistory) {
  DelayQueue queue(kSender, 2, 5);
  queue.push(make_sample(0));
  // Steps 0..3 read indices -5..-1 only: q(0) and vhat = 0, though sample 0 has vhat != 0.
  for (std::int64_t k = 0; k <= 3; ++k)
    for (Stage stage : {Stage::Start, Stage::Middle, Stage::End}) {
      Eigen::Vector2d q, v;
      queue.lookup(k, stage, q, v);
      EXPECT_EQ(q, Eigen::Vector2d(1000.0, -2000.0));
      EXPECT_EQ(v, Eigen::Vector2d::Zero());
    }
  // Step 4: Start is history, End sample 0 with its own vhat.
  Eigen::Vector2d q, v;
  queue.lookup(4, Stage::End, q, v);
  EXPECT_EQ(v, Eigen::Vector2d(0.25, 5000.0));
}

TEST(DelayQueue, NewestNeededAndReadiness) {
  DelayQueue zero(kSender, 2, 0), three(kSender, 2, 3);
  EXPECT_EQ(zero.newest_needed(0), 0);
  EXPECT_EQ(zero.newest_needed(9), 9);
  EXPECT_EQ(three.newest_needed(0), 0);  // q_j(0) is needed for the history
  EXPECT_EQ(three.newest_needed(2), 0);
  EXPECT_EQ(three.newest_needed(3), 1);
  EXPECT_EQ(three.newest_needed(10), 8);
  EXPECT_EQ(zero.newest(), -1);

  // Nothing is ready before sample 0, even with a delay.
  EXPECT_FALSE(three.ready_for(0));
  Eigen::Vector2d q, v;
  EXPECT_THROW(three.lookup(0, Stage::Start, q, v), std::logic_error);
  three.push(make_sample(0));
  for (std::int64_t k = 0; k <= 2; ++k) EXPECT_TRUE(three.ready_for(k));
  EXPECT_FALSE(three.ready_for(3));
  for (std::int64_t s = 1; s <= 8; ++s) {
    three.push(make_sample(s));
    EXPECT_TRUE(three.ready_for(s + 2)) << s;
    EXPECT_FALSE(three.ready_for(s + 3)) << s;
  }
  EXPECT_THROW(three.lookup(12, Stage::Start, q, v), std::logic_error);

  EXPECT_FALSE(zero.ready_for(0));
  zero.push(make_sample(0));
  EXPECT_TRUE(zero.ready_for(0));
  EXPECT_FALSE(zero.ready_for(1));
}

TEST(DelayQueue, PushValidatesOrderSenderAndDimension) {
  DelayQueue queue(kSender, 2, 2);
  EXPECT_THROW(queue.push(make_sample(1)), std::runtime_error);  // gap before the first sample
  queue.push(make_sample(0));
  queue.push(make_sample(1));
  EXPECT_THROW(queue.push(make_sample(3)), std::runtime_error);  // gap
  EXPECT_THROW(queue.push(make_sample(0)), std::runtime_error);  // older than the last
  EXPECT_EQ(queue.newest(), 1);

  // A repeat of the last step is ignored: the stored values stay those of the first copy.
  Sample repeat = make_sample(1);
  repeat.q.setConstant(-1.0);
  repeat.vhat.setConstant(-1.0);
  queue.push(repeat);
  EXPECT_EQ(queue.newest(), 1);
  Eigen::Vector2d q, v;
  queue.lookup(2, Stage::End, q, v);
  EXPECT_EQ(q, Eigen::Vector2d(1001.0, -2002.0));
  EXPECT_EQ(v, Eigen::Vector2d(1.25, 5004.0));

  EXPECT_THROW(queue.push(make_sample(2, kSender + 1)), std::runtime_error);
  Sample wide = make_sample(2);
  wide.q = Eigen::Vector3d(1.0, 2.0, 3.0);
  EXPECT_THROW(queue.push(wide), std::runtime_error);
  Sample narrow = make_sample(2);
  narrow.vhat = Eigen::VectorXd::Constant(1, 0.0);
  EXPECT_THROW(queue.push(narrow), std::runtime_error);
  EXPECT_EQ(queue.newest(), 1);  // rejected samples leave no trace
  queue.push(make_sample(2));
  EXPECT_EQ(queue.newest(), 2);
  check_step(queue, 3);
}

TEST(DelayQueue, ReleasedSamplesThrowButTheHistoryStays) {
  const std::int64_t n = 3;
  DelayQueue queue(kSender, 2, n);
  push_through(queue, 10);
  EXPECT_EQ(queue.held(), 11u);
  queue.release_before_step(8);  // step 8 reads samples 5 and 6 at the earliest
  EXPECT_EQ(queue.held(), 6u);   // 5..10
  check_step(queue, 8);
  check_step(queue, 9);
  Eigen::Vector2d q, v;
  EXPECT_THROW(queue.lookup(7, Stage::Start, q, v), std::logic_error);  // sample 4
  EXPECT_THROW(queue.lookup(3, Stage::End, q, v), std::logic_error);    // sample 1
  // Indices below 0 do not touch the ring: sample 0's position is kept as the history.
  check_step(queue, 0);
  check_step(queue, 1);
  // Released steps cannot be pushed again; the stream continues normally.
  EXPECT_THROW(queue.push(make_sample(4)), std::runtime_error);
  queue.push(make_sample(11));
  check_step(queue, 12);
}

// An agent's order of calls: before its step k the sender has published up to sample
// newest_needed(k) + lead; the receiver reads every stage of step k (exact values), then
// releases what step k + 1 cannot read. Returns the largest held() seen.
std::size_t run_receiver(std::int64_t n, std::int64_t lead, std::int64_t steps) {
  DelayQueue queue(kSender, 2, n);
  std::size_t max_held = 0;
  for (std::int64_t k = 0; k < steps; ++k) {
    push_through(queue, queue.newest_needed(k) + lead);
    max_held = std::max(max_held, queue.held());
    EXPECT_TRUE(queue.ready_for(k));
    check_step(queue, k);
    if (::testing::Test::HasFatalFailure()) return max_held;
    queue.release_before_step(k + 1);
  }
  return max_held;
}

TEST(DelayQueue, MemoryStaysBoundedOverLongRuns) {
  const std::int64_t n = 20;
  // Lock step (the sender has published sample k, or k + 1, when the receiver computes k).
  for (std::int64_t ahead : {0, 1}) {
    const std::size_t held = run_receiver(n, n - 1 + ahead, 10000);
    EXPECT_LE(held, std::size_t(n + 2)) << "ahead " << ahead;
    EXPECT_EQ(held, std::size_t(n + 1 + ahead)) << "ahead " << ahead;
  }
  // The receiver waiting for exactly the samples it needs holds even less.
  EXPECT_LE(run_receiver(n, 0, 10000), std::size_t(n + 2));
  // A sender W steps ahead of lock step costs W more samples, no more.
  for (std::int64_t W : {5, 50}) {
    const std::size_t held = run_receiver(n, n - 1 + W, 10000);
    EXPECT_LE(held, std::size_t(n + 2 + W)) << "W " << W;
  }
  // Zero delay: sample k only.
  EXPECT_LE(run_receiver(0, 1, 10000), 2u);
}

TEST(DelayQueue, GrowthWhenTheSenderRunsFarAheadKeepsValues) {
  const std::int64_t n = 20, W = 500;
  DelayQueue queue(kSender, 2, n);
  // First run in lock step long enough for the ring to wrap, so growth rehashes wrapped slots.
  std::int64_t k = 0;
  for (; k < 100; ++k) {
    push_through(queue, k);
    check_step(queue, k);
    queue.release_before_step(k + 1);
  }
  // The sender jumps 500 steps ahead; the receiver then catches up while it stays ahead.
  push_through(queue, k + W);
  EXPECT_GE(queue.held(), std::size_t(W));
  for (; k < 2000; ++k) {
    push_through(queue, k + W);
    EXPECT_LE(queue.held(), std::size_t(n + 2 + W));
    check_step(queue, k);
    ASSERT_FALSE(HasFatalFailure()) << "step " << k;
    queue.release_before_step(k + 1);
  }
  // Every value from the oldest still held to the newest is intact.
  for (std::int64_t s = k; s <= queue.newest() + n - 1; ++s) check_step(queue, s);
}

}  // namespace

// Real time: lookup_held reads sample k - n when it is there, else the newest earlier one,
// and says which; the newest sample survives release so that it can stand in.
TEST(DelayQueue, HeldLookupUsesTheNewestEarlierSampleWhenLate) {
  DelayQueue queue(kSender, 2, 3);
  Eigen::Vector2d q, v, eq, ev;
  EXPECT_THROW(queue.lookup_held(0, q, v), std::logic_error);  // not even the initial sample
  queue.push(make_sample(0));
  EXPECT_TRUE(queue.lookup_held(2, q, v));  // k - n < 0: the initial history
  expected_at(-1, eq, ev);
  EXPECT_EQ(q, eq);
  EXPECT_EQ(v, ev);
  for (std::int64_t s = 1; s <= 4; ++s) queue.push(make_sample(s));
  EXPECT_TRUE(queue.lookup_held(7, q, v));  // sample 4 is there
  expected_at(4, eq, ev);
  EXPECT_EQ(q, eq);
  EXPECT_EQ(v, ev);
  queue.release_before_step(9);              // step 9 would read 6, which has not arrived
  EXPECT_FALSE(queue.lookup_held(9, q, v));  // late: sample 4 stands in
  EXPECT_EQ(q, eq);
  EXPECT_EQ(v, ev);
  queue.push(make_sample(5));  // the late ones still arrive in order and are used later
  queue.push(make_sample(6));
  EXPECT_TRUE(queue.lookup_held(9, q, v));
  expected_at(6, eq, ev);
  EXPECT_EQ(q, eq);
}

TEST(DelayQueue, HeldLookupOfAZeroDelayEdgeIsLateUntilSampleKArrives) {
  DelayQueue queue(kSender, 2, 0);
  Eigen::Vector2d q, v, eq, ev;
  queue.push(make_sample(0));
  EXPECT_TRUE(queue.lookup_held(0, q, v));
  EXPECT_FALSE(queue.lookup_held(1, q, v));  // sample 1 is sent at the sender's cycle 1
  expected_at(0, eq, ev);
  EXPECT_EQ(q, eq);
  EXPECT_EQ(v, ev);
}
