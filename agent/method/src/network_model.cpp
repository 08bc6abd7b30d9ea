#include "consensus/method/network_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace consensus::method {

namespace {

/// SplitMix64's finaliser (Steele, Lea, Flood 2014): a bijection of 64-bit words whose output
/// bits each depend on every input bit, so hashing (key, sample, purpose) gives independent
/// uniform words without any state that runs along the draws.
std::uint64_t mix(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// Purposes of the draws of one sample; jitter attempts use kJitter + 2 a and kJitter + 2 a + 1.
constexpr std::uint64_t kLoss = 1, kTransition = 2, kJitter = 16;
constexpr int kJitterAttempts = 64;  // truncation by rejection; then the nearest bound

constexpr double kTwoPi = 6.283185307179586476925286766559;

/// std::int64_t(std::ceil(v)). The x86-64 baseline has no rounding instruction, so std::ceil is
/// a libm call, once per sample and edge here; below 2^52 in magnitude every double's
/// truncation is exact, and one more where it fell below v is the ceiling.
std::int64_t ceil_to_int(double v) {
  if (!(std::abs(v) < 0x1p52)) return std::int64_t(std::ceil(v));
  const std::int64_t truncated = std::int64_t(v);  // toward zero
  return double(truncated) < v ? truncated + 1 : truncated;
}

}  // namespace

double LossSpec::stationary_loss() const {
  switch (model) {
    case LossModel::None:
      return 0.0;
    case LossModel::Bernoulli:
      return p;
    case LossModel::GilbertElliott: {
      if (p + r == 0.0) return 1.0 - k;  // never leaves the good state it starts in
      const double bad = p / (p + r);
      return (1.0 - bad) * (1.0 - k) + bad * (1.0 - h);
    }
  }
  return 0.0;
}

double NetworkSpec::largest_extra_delay() const {
  double extra = jitter.distribution == JitterDistribution::None ? 0.0 : jitter.max;
  extra += variation.amplitude;
  if (variation.trace) {
    double largest = 0.0;
    for (double d : *variation.trace) largest = std::max(largest, d);
    extra += largest;
  }
  return extra;
}

EdgeStream::EdgeStream(std::uint64_t seed, int from, int to)
    : key_(mix(mix(seed ^ 0x6e6574776f726b73ull) ^
               ((std::uint64_t(std::uint32_t(from)) << 32) | std::uint32_t(to)))) {}

std::uint64_t EdgeStream::sample_word(std::int64_t sample) const {
  return mix(key_ ^ std::uint64_t(sample));
}

double EdgeStream::uniform_of(std::uint64_t sample_word, std::uint64_t purpose) {
  const std::uint64_t word = mix(sample_word ^ purpose);
  return double(word >> 11) * 0x1.0p-53;  // 53 random bits: [0, 1)
}

namespace {
/// Normal and pareto jitter of the sample with `sample_word`: truncated to [0, max] by
/// rejection. Apart from jitter_of so that its few lines for uniform jitter inline into
/// EdgeChannel::extra_steps.
[[gnu::noinline]] double truncated_jitter(const JitterSpec& spec, std::uint64_t sample) {
  const auto uniform = [sample](std::uint64_t purpose) {
    return EdgeStream::uniform_of(sample, purpose);
  };
  if (spec.sd == 0.0) return std::clamp(spec.mean, 0.0, spec.max);
  double x = 0.0;
  for (int a = 0; a < kJitterAttempts; ++a) {
    const double u1 = uniform(kJitter + 2 * std::uint64_t(a));
    double z = 0.0;
    if (spec.distribution == JitterDistribution::Normal) {  // Box-Muller
      const double u2 = uniform(kJitter + 2 * std::uint64_t(a) + 1);
      z = std::sqrt(-2.0 * std::log1p(-u1)) * std::cos(kTwoPi * u2);
    } else {
      // netem's pareto table: Pareto with shape 3 (scale 1: mean 3/2, variance 3/4), scaled to
      // mean 0 and standard deviation 1, then x = mu + sigma z.
      const double pareto = std::pow(1.0 - u1, -1.0 / 3.0);
      z = (pareto - 1.5) / std::sqrt(0.75);
    }
    x = spec.mean + spec.sd * z;
    if (x >= 0.0 && x <= spec.max) return x;
  }
  return std::clamp(x, 0.0, spec.max);
}
}  // namespace

double EdgeStream::jitter_of(const JitterSpec& spec, std::uint64_t sample) {
  switch (spec.distribution) {
    case JitterDistribution::None:
      return 0.0;
    case JitterDistribution::Uniform:
      return uniform_of(sample, kJitter) * spec.max;
    case JitterDistribution::Normal:
    case JitterDistribution::Pareto:
      break;
  }
  return truncated_jitter(spec, sample);
}

EdgeChannel::EdgeChannel(const NetworkSpec& spec, std::uint64_t seed, int from, int to,
                         std::int64_t base_steps, double step)
    : spec_(spec),
      stream_(seed, from, to),
      base_(base_steps),
      step_(step),
      constant_(spec.empty()) {
  if (base_steps < 0) throw std::invalid_argument("EdgeChannel: negative delay");
  if (!(step > 0.0)) throw std::invalid_argument("EdgeChannel: step must be positive");
  // Longer than the largest extra delay in steps (rounded up, plus one for the rounding's
  // tolerance): expect_arrival grows it only if a draw goes beyond (it cannot, by this bound).
  // A power of two, so that a slot is a mask, not a division, away.
  const double largest = spec.largest_extra_delay() / step;
  resize_arrivals(std::int64_t(std::ceil(std::min(largest, 1e6))) + 2);
}

void EdgeChannel::resize_arrivals(std::int64_t at_least) {
  std::size_t size = 2;
  while (size < std::size_t(at_least)) size *= 2;
  std::vector<Arrival> ring(size, {kNone, kNone});
  for (const Arrival& a : arrivals_)  // the same arrivals, in their slots of the new ring
    if (a.step != kNone) ring[std::size_t(a.step) & (size - 1)] = a;
  arrivals_.swap(ring);
  arrival_mask_ = size - 1;
}

void EdgeChannel::expect_arrival(std::int64_t sample, std::int64_t arrival, std::int64_t now) {
  if (arrival - now > std::int64_t(arrival_mask_)) resize_arrivals(arrival - now + 1);
  Arrival& slot = arrivals_[std::size_t(arrival) & arrival_mask_];
  if (slot.step != arrival) slot = {arrival, sample};  // the first sample arriving then
  slot.sample = std::max(slot.sample, sample);
}

std::int64_t EdgeChannel::extra_steps(std::int64_t s) {
  if (s != next_sample_)
    throw std::logic_error("edge channel: sample " + std::to_string(s) + " asked, expected " +
                           std::to_string(next_sample_));
  ++next_sample_;
  bool lost = false;
  const LossSpec& loss = spec_.loss;
  const std::uint64_t word = stream_.sample_word(s);  // shared by this sample's draws
  if (loss.model == LossModel::Bernoulli) {
    lost = EdgeStream::uniform_of(word, kLoss) < loss.p;
  } else if (loss.model == LossModel::GilbertElliott) {
    // As netem's loss_gilbert_elliott: the state the sample meets decides its loss, then the
    // chain moves on.
    lost = EdgeStream::uniform_of(word, kLoss) < (bad_state_ ? 1.0 - loss.h : 1.0 - loss.k);
    if (EdgeStream::uniform_of(word, kTransition) < (bad_state_ ? loss.r : loss.p))
      bad_state_ = !bad_state_;
  }
  double extra = EdgeStream::jitter_of(spec_.jitter, word);
  if (spec_.variation.amplitude > 0.0) {
    const double t = double(s) * step_;
    extra +=
        spec_.variation.amplitude * 0.5 * (1.0 - std::cos(kTwoPi * t / spec_.variation.period));
  }
  if (spec_.variation.trace) {
    const std::vector<double>& trace = *spec_.variation.trace;
    if (std::size_t(s) >= trace.size())
      throw std::runtime_error("edge channel: the variation trace ends at sample " +
                               std::to_string(trace.size()) + ", sample " + std::to_string(s) +
                               " was sent");
    if (trace[std::size_t(s)] < 0.0)
      lost = true;
    else
      extra += trace[std::size_t(s)];
  }
  if (lost) {
    ++lost_;
    return kLost;
  }
  // Rounded up to whole steps; the tolerance keeps an exact multiple of h (0.02 / 0.001) from
  // becoming one step more through rounding of the division.
  return std::max<std::int64_t>(0, ceil_to_int(extra / step_ - 1e-9));
}

std::int64_t EdgeChannel::advance_to(std::int64_t k) {
  if (k < asked_)
    throw std::logic_error("edge channel: step " + std::to_string(k) + " asked after step " +
                           std::to_string(asked_));
  if (spec_.replay) {
    const std::vector<std::int64_t>& replay = *spec_.replay;
    if (k < 0 || std::size_t(k) >= replay.size())
      throw std::runtime_error("edge channel: the replayed trace has no step " + std::to_string(k));
    asked_ = k;
    return used_ = replay[std::size_t(k)];
  }
  for (std::int64_t step = std::max<std::int64_t>(asked_ + 1, 0); step <= k; ++step) {
    const std::int64_t due = step - base_;
    if (step == 0) used_ = due;  // the initial history, while nothing has arrived
    due_lost_ = false;
    if (due < 0) {
      used_ = due;  // the initial history arrives on time
    } else {
      const std::int64_t extra = extra_steps(due);
      if (extra == kLost)
        due_lost_ = true;
      else
        expect_arrival(due, step + extra, step);  // sent at due, arrives at due + n + extra
    }
    // The newest arrived sample is used; older ones still on their way are never needed.
    Arrival& now = arrivals_[std::size_t(step) & arrival_mask_];
    if (now.step == step) {
      used_ = std::max(used_, now.sample);
      now = {kNone, kNone};
    }
  }
  asked_ = k;
  return used_;
}

}  // namespace consensus::method
