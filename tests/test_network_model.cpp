// Network models per edge (docs/networks.md): the distributions' moments, the loss models'
// rates, streams that depend only on (seed, edge, sample), and the receiver's rule "the newest
// sample that has arrived".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "consensus/method/network_model.hpp"

using consensus::method::EdgeChannel;
using consensus::method::EdgeStream;
using consensus::method::JitterDistribution;
using consensus::method::JitterSpec;
using consensus::method::LossModel;
using consensus::method::NetworkSpec;

namespace {

using consensus::method::EdgeChannel;
using consensus::method::EdgeStream;
using consensus::method::JitterDistribution;
using consensus::method::JitterSpec;
using consensus::method::LossModel;
using consensus::method::NetworkSpec;

constexpr int kDraws = 200000;

struct Moments {
  double mean = 0.0, sd = 0.0, lo = 1e300, hi = -1e300;
};

Moments jitter_moments(const JitterSpec& spec, std::uint64_t seed = 3) {
  const EdgeStream stream(seed, 1, 2);
  double sum = 0.0, sum2 = 0.0;
  Moments m;
  for (int s = 0; s < kDraws; ++s) {
    const double x = stream.jitter(spec, s);
    sum += x;
    sum2 += x * x;
    m.lo = std::min(m.lo, x);
    m.hi = std::max(m.hi, x);
  }
  m.mean = sum / kDraws;
  m.sd = std::sqrt(sum2 / kDraws - m.mean * m.mean);
  return m;
}

TEST(NetworkModel, UniformJitterHasTheMomentsOfUniformOnZeroToMax) {
  const JitterSpec spec{JitterDistribution::Uniform, 0.05, 0.0, 0.0};
  const Moments m = jitter_moments(spec);
  const double sd = 0.05 / std::sqrt(12.0);
  // Mean within 4 standard errors; the standard deviation within 1 % (its standard error for a
  // uniform is about 0.2 % at this many draws).
  EXPECT_NEAR(m.mean, 0.025, 4 * sd / std::sqrt(double(kDraws)));
  EXPECT_NEAR(m.sd, sd, 0.01 * sd);
  EXPECT_GE(m.lo, 0.0);
  EXPECT_LT(m.hi, 0.05);
}

TEST(NetworkModel, NormalJitterHasNetemsMeanAndSd) {
  // 5 sd inside [0, max]: truncation changes the moments by less than 1e-5 relative.
  const JitterSpec spec{JitterDistribution::Normal, 0.05, 0.025, 0.004};
  const Moments m = jitter_moments(spec);
  EXPECT_NEAR(m.mean, 0.025, 4 * 0.004 / std::sqrt(double(kDraws)));
  EXPECT_NEAR(m.sd, 0.004, 0.01 * 0.004);
}

TEST(NetworkModel, ParetoJitterHasNetemsMeanAndItsMedian) {
  // netem's pareto: shape 3 scaled to mean mu and sd sigma. With a far bound the mean is mu;
  // the heavy tail (no fourth moment) makes the sample sd converge slowly, so the median, mu +
  // sigma (2^(1/3) - 3/2) / sqrt(3/4), is checked instead: the fraction of draws below it must
  // be 1/2 within 4 binomial standard errors.
  const JitterSpec spec{JitterDistribution::Pareto, 1000.0, 0.01, 0.002};
  const Moments m = jitter_moments(spec);
  EXPECT_NEAR(m.mean, 0.01, 5 * 0.002 / std::sqrt(double(kDraws)));
  const double median = 0.01 + 0.002 * (std::cbrt(2.0) - 1.5) / std::sqrt(0.75);
  const EdgeStream stream(3, 1, 2);
  int below = 0;
  for (int s = 0; s < kDraws; ++s) below += stream.jitter(spec, s) < median;
  EXPECT_NEAR(double(below) / kDraws, 0.5, 4 * 0.5 / std::sqrt(double(kDraws)));
  // The smallest value a shape-3 Pareto takes, mu - sigma 0.5 / sqrt(3/4).
  EXPECT_GE(m.lo, 0.01 - 0.002 * 0.5 / std::sqrt(0.75) - 1e-12);
}

TEST(NetworkModel, JitterIsTruncatedToZeroToMax) {
  for (JitterDistribution d : {JitterDistribution::Normal, JitterDistribution::Pareto}) {
    const JitterSpec spec{d, 0.01, 0.009, 0.01};  // much of the mass beyond max
    const Moments m = jitter_moments(spec);
    EXPECT_GE(m.lo, 0.0);
    EXPECT_LE(m.hi, 0.01);
    EXPECT_GT(m.mean, 0.0);
    EXPECT_LT(m.mean, 0.01);
  }
}

double loss_rate(const NetworkSpec& spec, int samples, std::uint64_t seed = 5) {
  EdgeChannel channel(spec, seed, 4, 9, 1, 0.001);
  for (int s = 0; s < samples; ++s) channel.extra_steps(s);
  return double(channel.lost()) / samples;
}

TEST(NetworkModel, BernoulliLossRateIsP) {
  NetworkSpec spec;
  spec.loss.model = LossModel::Bernoulli;
  spec.loss.p = 0.2;
  const double rate = loss_rate(spec, kDraws);
  EXPECT_NEAR(rate, 0.2, 4 * std::sqrt(0.2 * 0.8 / kDraws));
}

TEST(NetworkModel, GilbertElliottLossRateIsTheStationaryRate) {
  NetworkSpec spec;
  spec.loss.model = LossModel::GilbertElliott;
  spec.loss.p = 0.05;
  spec.loss.r = 0.3;
  spec.loss.h = 0.2;
  spec.loss.k = 0.99;
  // pi_bad = p / (p + r) = 1/7: loss = 6/7 * 0.01 + 1/7 * 0.8.
  const double expected = 6.0 / 7.0 * 0.01 + 1.0 / 7.0 * 0.8;
  EXPECT_NEAR(spec.loss.stationary_loss(), expected, 1e-15);
  // Bursts correlate the losses: the standard error is that of independent draws times
  // sqrt((1 + lambda) / (1 - lambda)) with lambda = 1 - p - r = 0.65 (a factor 2.2); 5 of those.
  const int samples = 1000000;
  const double iid = std::sqrt(expected * (1 - expected) / samples);
  EXPECT_NEAR(loss_rate(spec, samples), expected, 5 * 2.2 * iid);
}

TEST(NetworkModel, GilbertElliottLosesInBurstsOfMeanLengthOneOverR) {
  // Simple Gilbert (h = 0, k = 1): every bad sample is lost, so a burst is a stay in bad,
  // geometric with mean 1 / r.
  NetworkSpec spec;
  spec.loss.model = LossModel::GilbertElliott;
  spec.loss.p = 0.02;
  spec.loss.r = 0.25;
  EdgeChannel channel(spec, 11, 1, 2, 0, 0.001);
  std::int64_t bursts = 0, lost = 0;
  bool previous = false;
  for (int s = 0; s < kDraws; ++s) {
    const bool is_lost = channel.extra_steps(s) == EdgeChannel::kLost;
    lost += is_lost;
    bursts += is_lost && !previous;
    previous = is_lost;
  }
  const double mean_burst = double(lost) / double(bursts);
  // About 3600 bursts of sd sqrt(1 - r)/r = 3.5: standard error 0.06; 5 of them.
  EXPECT_NEAR(mean_burst, 4.0, 0.3);
}

TEST(NetworkModel, StreamsDependOnlyOnSeedEdgeAndSample) {
  const EdgeStream a(7, 1, 2), again(7, 1, 2), other_edge(7, 2, 1), other_seed(8, 1, 2);
  std::vector<double> forward, backward;
  for (int s = 0; s < 1000; ++s) forward.push_back(a.uniform(s, 1));
  for (int s = 999; s >= 0; --s) backward.push_back(again.uniform(s, 1));
  std::reverse(backward.begin(), backward.end());
  EXPECT_EQ(forward, backward);
  int same_edge = 0, same_seed = 0;
  for (int s = 0; s < 1000; ++s) {
    same_edge += other_edge.uniform(s, 1) == forward[std::size_t(s)];
    same_seed += other_seed.uniform(s, 1) == forward[std::size_t(s)];
  }
  EXPECT_EQ(same_edge, 0);
  EXPECT_EQ(same_seed, 0);

  // Two channels advanced interleaved or one after the other draw the same.
  NetworkSpec spec;
  spec.jitter = {JitterDistribution::Uniform, 0.01, 0.0, 0.0};
  spec.loss.model = LossModel::GilbertElliott;
  spec.loss.p = 0.1;
  spec.loss.r = 0.5;
  auto run = [&](bool interleaved) {
    EdgeChannel x(spec, 7, 1, 2, 3, 0.001), y(spec, 7, 3, 2, 3, 0.001);
    std::vector<std::int64_t> xs, ys;
    if (interleaved) {
      for (int s = 0; s < 500; ++s) xs.push_back(x.extra_steps(s)), ys.push_back(y.extra_steps(s));
    } else {
      for (int s = 0; s < 500; ++s) ys.push_back(y.extra_steps(s));
      for (int s = 0; s < 500; ++s) xs.push_back(x.extra_steps(s));
    }
    return std::make_pair(xs, ys);
  };
  EXPECT_EQ(run(true), run(false));
  EXPECT_NE(run(true).first, run(true).second);  // the two edges have their own streams
}

NetworkSpec trace_spec(std::vector<double> delays) {
  NetworkSpec spec;
  spec.variation.trace = std::make_shared<const std::vector<double>>(std::move(delays));
  return spec;
}

TEST(NetworkModel, TheNewestArrivedSampleIsUsed) {
  // Base delay 2 steps, h = 1 ms. Extra delays per sample: 0, 3 ms, 0, lost, 0, 1 ms, 0, 0 ...
  // arrivals (s + 2 + e): 0 -> 2, 1 -> 6, 2 -> 4, 3 -> never, 4 -> 6, 5 -> 8, 6 -> 8, 7 -> 9.
  EdgeChannel channel(trace_spec({0, 0.003, 0, -1, 0, 0.001, 0, 0, 0, 0, 0, 0}), 1, 1, 2, 2, 0.001);
  const std::vector<std::int64_t> expected = {-2, -1, 0, 0, 2, 2, 4, 4, 6, 7};
  for (std::int64_t k = 0; k < std::int64_t(expected.size()); ++k)
    EXPECT_EQ(channel.used(k), expected[std::size_t(k)]) << "step " << k;
  // Sample 1 arrived at step 6 after sample 2 (reordered): never used. Sample 3 lost.
  EXPECT_EQ(channel.lost(), 1);
  EXPECT_EQ(channel.used(9), 7);  // asking again changes nothing
  EXPECT_FALSE(channel.constant());
}

TEST(NetworkModel, UsedIsTheNewestArrivedOfEverySampleInFlight) {
  // used() keeps the samples in flight by arrival step; here against the rule written out: at
  // step k, the newest s <= k - n whose arrival s + n + e(s) <= k, never older than step k-1's
  // (the initial history k - n while k < n), with e(s) from a second channel of the same spec.
  NetworkSpec uniform_bernoulli;
  uniform_bernoulli.jitter = {JitterDistribution::Uniform, 0.05, 0.0, 0.0};
  uniform_bernoulli.loss.model = LossModel::Bernoulli;
  uniform_bernoulli.loss.p = 0.25;
  NetworkSpec bursts = uniform_bernoulli;
  bursts.jitter = {JitterDistribution::Normal, 0.03, 0.01, 0.01};
  bursts.loss = {LossModel::GilbertElliott, 0.1, 0.5, 0.2, 0.95};
  bursts.variation.amplitude = 0.01;
  bursts.variation.period = 0.5;
  for (const NetworkSpec& spec : {uniform_bernoulli, bursts})
    for (const std::int64_t base : {0, 1, 20}) {
      EdgeChannel channel(spec, 7, 3, 4, base, 0.001), fates(spec, 7, 3, 4, base, 0.001);
      std::vector<std::int64_t> arrival;  // per sample, kLost for a lost one
      std::int64_t expected = 0;
      for (std::int64_t k = 0; k < 5000; ++k) {
        if (k - base < 0) {
          expected = k - base;
        } else {
          const std::int64_t e = fates.extra_steps(k - base);
          arrival.push_back(e == EdgeChannel::kLost ? e : k + e);
          for (std::int64_t s = 0; s <= k - base; ++s)
            if (arrival[std::size_t(s)] <= k) expected = std::max(expected, s);
        }
        ASSERT_EQ(channel.used(k), expected) << "step " << k << ", base delay " << base;
      }
      EXPECT_EQ(channel.lost(), fates.lost());
    }
}

TEST(NetworkModel, ExactMultiplesOfTheStepAreNotRoundedUp) {
  EdgeChannel channel(trace_spec({0.02, 0.0201, 0.0199}), 1, 1, 2, 0, 0.001);
  EXPECT_EQ(channel.extra_steps(0), 20);
  EXPECT_EQ(channel.extra_steps(1), 21);
  EXPECT_EQ(channel.extra_steps(2), 20);
}

TEST(NetworkModel, PeriodicVariationStaysInZeroToAmplitude) {
  NetworkSpec spec;
  spec.variation.amplitude = 0.01;
  spec.variation.period = 0.5;
  EdgeChannel channel(spec, 1, 1, 2, 1, 0.001);
  std::int64_t lo = 1000, hi = -1;
  for (int s = 0; s < 1000; ++s) {
    const std::int64_t e = channel.extra_steps(s);
    lo = std::min(lo, e);
    hi = std::max(hi, e);
  }
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 10);
}

TEST(NetworkModel, NoModelIsTheConstantDelay) {
  EdgeChannel channel(NetworkSpec{}, 1, 1, 2, 3, 0.001);
  EXPECT_TRUE(channel.constant());
  EXPECT_EQ(channel.used(10), 7);
}

TEST(NetworkModel, ReplayGivesTheRecordedSamples) {
  NetworkSpec spec;
  spec.replay =
      std::make_shared<const std::vector<std::int64_t>>(std::vector<std::int64_t>{-1, 0, 0, 2});
  EdgeChannel channel(spec, 1, 1, 2, 1, 0.001);
  EXPECT_EQ(channel.used(0), -1);
  EXPECT_EQ(channel.used(2), 0);
  EXPECT_EQ(channel.used(3), 2);
  EXPECT_THROW(channel.used(4), std::runtime_error);
}

}  // namespace
