#pragma once
// Network models per edge (docs/networks.md): jitter, time-varying delay and loss on top of an
// edge's constant delay, drawn from a seeded stream per edge, and the one receiver rule that
// turns them into what the controller uses: at step k, the newest sample that has arrived.
//
// A sample s sent at t_s = s h over an edge with base delay n steps arrives at step
// s + n + e(s), where e(s) >= 0 is its extra delay in whole steps (jitter + variation, rounded
// up), or never (lost). Every draw is a function of (network_seed, from, to, s, purpose) only
// (SplitMix64 over those words), so no result depends on draw order, process layout or hosts;
// the one state that runs along an edge, the Gilbert-Elliott chain, is advanced in sample order
// by the one receiver of that edge. The clock's lookahead keeps using the base delay n: e >= 0.
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace consensus::method {

enum class JitterDistribution { None, Uniform, Normal, Pareto };
enum class LossModel { None, Bernoulli, GilbertElliott };

/// Extra delay per sample in [0, max] (tc-netem's distributions, truncated to [0, max]).
struct JitterSpec {
  JitterDistribution distribution = JitterDistribution::None;
  double max = 0.0;   ///< [s]
  double mean = 0.0;  ///< [s], normal and pareto (netem's delay mu)
  double sd = 0.0;    ///< [s], normal and pareto (netem's jitter sigma)
};

/// A deterministic time-varying extra delay: periodic (in [0, amplitude]) or a per-step trace.
struct VariationSpec {
  double amplitude = 0.0;  ///< [s]; periodic when > 0
  double period = 0.0;     ///< [s]
  /// Per sample s: extra delay [s], or a negative value for a lost sample (a measured trace).
  std::shared_ptr<const std::vector<double>> trace;
};

/// tc-netem's loss models: bernoulli p; gemodel p (good -> bad), r (bad -> good), 1 - h loss in
/// the bad state, 1 - k loss in the good state.
struct LossSpec {
  LossModel model = LossModel::None;
  double p = 0.0, r = 1.0, h = 0.0, k = 1.0;
  /// Long-run fraction of lost samples.
  double stationary_loss() const;
};

/// One edge's network; all parts empty = the constant delay of the paper.
struct NetworkSpec {
  JitterSpec jitter;
  VariationSpec variation;
  LossSpec loss;
  /// Replay (docs/networks.md): per step k, the sample the receiver used (from a run's
  /// network.csv); set, it decides alone.
  std::shared_ptr<const std::vector<std::int64_t>> replay;
  bool empty() const {
    return jitter.distribution == JitterDistribution::None && variation.amplitude == 0.0 &&
           !variation.trace && loss.model == LossModel::None && !replay;
  }
  /// Largest extra delay [s] a sample can get (jitter max + variation), lost samples aside.
  double largest_extra_delay() const;
};

/// Uniform numbers in [0, 1) that depend only on (seed, from, to, sample, purpose).
class EdgeStream {
 public:
  EdgeStream(std::uint64_t seed, int from, int to);
  double uniform(std::int64_t sample, std::uint64_t purpose) const {
    return uniform_of(sample_word(sample), purpose);
  }
  /// The part of every draw of `sample` that does not depend on the purpose: computed once, it
  /// serves all of that sample's draws (uniform_of gives uniform()'s very values).
  std::uint64_t sample_word(std::int64_t sample) const;
  static double uniform_of(std::uint64_t sample_word, std::uint64_t purpose);
  /// Jitter draw [s] of `sample` (before rounding), in [0, spec.max].
  double jitter(const JitterSpec& spec, std::int64_t sample) const {
    return jitter_of(spec, sample_word(sample));
  }
  static double jitter_of(const JitterSpec& spec, std::uint64_t sample_word);

 private:
  std::uint64_t key_;
};

/// What one edge does to the samples sent over it and which one the receiver uses at each step.
class EdgeChannel {
 public:
  static constexpr std::int64_t kLost = std::numeric_limits<std::int64_t>::max();

  EdgeChannel(const NetworkSpec& spec, std::uint64_t seed, int from, int to,
              std::int64_t base_steps, double step);

  /// No model: sample k - n is used at step k, as in the paper.
  bool constant() const { return constant_; }
  /// A replayed run: the samples used come from its trace, nothing is drawn.
  bool replay() const { return bool(spec_.replay); }
  std::int64_t base_steps() const { return base_; }

  /// Sample used at step k: the newest s <= k - n with s + n + e(s) <= k, or k - n (the initial
  /// history, below 0) while none has arrived; never below the previous step's. Steps must be
  /// asked in non-decreasing order (repeats are free: the agent asks every step twice, as the
  /// end of one step and the start of the next, so a repeat returns inline).
  std::int64_t used(std::int64_t k) { return k == asked_ ? used_ : advance_to(k); }
  /// Whether sample k - n, due at the step last asked, was lost.
  bool due_lost() const { return due_lost_; }

  /// Extra delay of sample s in whole steps, or kLost. Samples must be asked in ascending
  /// order without gaps from 0 (the Gilbert-Elliott chain runs along them).
  std::int64_t extra_steps(std::int64_t s);

  /// Samples whose fate was decided (0 .. newest due) and how many of them were lost.
  std::int64_t samples() const { return next_sample_; }
  std::int64_t lost() const { return lost_; }
  /// samples() and lost() as they are now, to be put back by rewind_counts.
  struct Counts {
    std::int64_t samples = 0, lost = 0;
  };
  Counts counts() const { return {next_sample_, lost_}; }
  /// Puts back the counts of an earlier counts(), for a reader that asked a step ahead of a run
  /// that then ended before that step (AgentPair): what the run reports is then what it would
  /// report had the step not been asked. The channel must not be asked again.
  void rewind_counts(Counts counts) {
    next_sample_ = counts.samples;
    lost_ = counts.lost;
  }

 private:
  NetworkSpec spec_;
  EdgeStream stream_;
  std::int64_t base_;
  double step_;
  bool constant_;
  bool bad_state_ = false;  ///< Gilbert-Elliott
  std::int64_t next_sample_ = 0;
  std::int64_t lost_ = 0;
  std::int64_t asked_ = std::numeric_limits<std::int64_t>::min();  ///< last step asked
  std::int64_t used_ = 0;
  bool due_lost_ = false;
  /// Samples sent and not yet arrived, by the step they arrive at: slot a mod size holds the
  /// newest sample arriving at step a (kNone if none). Every step's arrivals are taken at that
  /// step, and only the newest of them can be used, so this gives what a scan of every sample
  /// in flight gives, at a constant cost per step. The ring is longer than the largest extra
  /// delay in steps, so two pending arrival steps never share a slot (it grows if one would).
  struct Arrival {
    std::int64_t step, sample;
  };
  static constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::min();
  std::vector<Arrival> arrivals_;
  std::size_t arrival_mask_ = 0;  ///< arrivals_.size() - 1, the size a power of two
  /// used(k) for a step not asked yet.
  std::int64_t advance_to(std::int64_t k);
  void resize_arrivals(std::int64_t at_least);
  void expect_arrival(std::int64_t sample, std::int64_t arrival, std::int64_t now);
};

/// What the controller used on one edge over a run: the age k - used(k) of the sample, per step.
struct EdgeUsage {
  int from = 0;
  std::int64_t samples = 0, lost = 0;
  std::int64_t steps = 0;  ///< steps counted
  std::int64_t age_min = std::numeric_limits<std::int64_t>::max(), age_max = 0;
  double age_sum = 0.0;
  void add(std::int64_t age) {
    ++steps;
    if (age < age_min) age_min = age;
    if (age > age_max) age_max = age;
    age_sum += double(age);
  }
};

}  // namespace consensus::method
