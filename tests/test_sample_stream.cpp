// SampleStream: what an agent accepts on one in-edge (one sender, every step once, in order,
// within the run), and how it names a message that breaks it.
#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "consensus/process/sample_stream.hpp"

namespace consensus::process {
namespace {

SampleBatch batch(int robot, std::int64_t first, std::int32_t count) {
  SampleBatch b;
  b.robot = robot;
  b.first_step = first;
  b.count = count;
  return b;
}

// The text of the rejection of `b` by a stream at its current step, "" if it was accepted.
std::string rejection(SampleStream& stream, const SampleBatch& b) {
  try {
    stream.accept(b);
    return "";
  } catch (const MalformedSample& e) {
    return e.what();
  }
}

TEST(SampleStream, AcceptsConsecutiveMessagesOfAnyBatchSize) {
  SampleStream stream(3, 100);
  EXPECT_EQ(rejection(stream, batch(3, 0, 1)), "");
  EXPECT_EQ(stream.next_step(), 1);
  EXPECT_EQ(rejection(stream, batch(3, 1, 20)), "");
  EXPECT_EQ(rejection(stream, batch(3, 21, 80)), "");  // the last one ends at the horizon
  EXPECT_EQ(stream.next_step(), 101);
}

TEST(SampleStream, NamesAForgedSender) {
  SampleStream stream(3, 100);
  EXPECT_EQ(rejection(stream, batch(5, 0, 1)),
            "malformed sample message from robot 5 at step 0 on the stream of robot 3");
  EXPECT_EQ(stream.next_step(), 0);  // nothing of it was taken
}

TEST(SampleStream, NamesADuplicateAndAGap) {
  SampleStream stream(3, 100);
  ASSERT_EQ(rejection(stream, batch(3, 0, 4)), "");
  EXPECT_EQ(rejection(stream, batch(3, 3, 1)),
            "malformed sample message from robot 3 at step 3: the stream is at step 4 (a "
            "repeated or forged sample)");
  EXPECT_EQ(rejection(stream, batch(3, 6, 1)),
            "malformed sample message from robot 3 at step 6: the stream is at step 4 (samples "
            "missing, or forged ahead)");
  EXPECT_EQ(rejection(stream, batch(3, 4, 1)), "");  // the stream goes on where it was
}

TEST(SampleStream, NamesSamplesBeyondTheRun) {
  SampleStream stream(3, 10);
  ASSERT_EQ(rejection(stream, batch(3, 0, 10)), "");
  EXPECT_EQ(rejection(stream, batch(3, 10, 2)),
            "malformed sample message from robot 3 at step 10: 2 samples reach beyond the "
            "horizon 10");
  EXPECT_EQ(rejection(stream, batch(3, 10, 0)),
            "malformed sample message from robot 3 at step 10: count 0 (at least 1)");
  EXPECT_EQ(rejection(stream, batch(3, 10, 1)), "");
  EXPECT_EQ(rejection(stream, batch(3, 11, 1)),
            "malformed sample message from robot 3 at step 11: outside the run's steps 0..10");
  // Past the horizon nothing is in range; a step near 2^63 must not overflow the check.
  const std::int64_t huge = std::numeric_limits<std::int64_t>::max();
  EXPECT_NE(rejection(stream, batch(3, huge, std::numeric_limits<std::int32_t>::max())), "");
  SampleStream fresh(3, 10);
  EXPECT_NE(rejection(fresh, batch(3, -1, 1)).find("the stream is at step 0"), std::string::npos);
}

}  // namespace
}  // namespace consensus::process
