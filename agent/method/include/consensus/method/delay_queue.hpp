#pragma once
// Per-edge delay queue (docs/method.md §4.1, §6.1). Holds one in-neighbour's transmitted samples,
// indexed by the sample's own step index (never by arrival order), and answers what agent i may use
// of them at each RK4 stage of its step k under the evaluation rule of docs/method.md §6.1:
//   delay n = T_ij / h >= 1: c = 0 -> sample k-n, c = 1/2 -> mean(k-n, k-n+1), c = 1 -> k-n+1;
//   delay n = 0: every stage uses sample k (zero-order hold over the step);
//   an index below 0 gives the initial history (q_j(0), vhat_j = 0).
// Memory is bounded: samples older than what step k can still need are released.
#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <vector>

namespace consensus::method {

/// What an agent transmits after each step (docs/method.md §3.4).
struct Sample {
  int robot = 0;           ///< sender's robot id
  std::int64_t step = 0;   ///< k: the sample describes time t_k = k h
  double t = 0.0;          ///< k h, computed from the integer step
  Eigen::VectorXd q;       ///< measured position q_j(t_k)
  Eigen::VectorXd vhat;    ///< observed velocity vhat_j(t_k)
  Eigen::VectorXd qdot_r;  ///< reference velocity (monitoring only; neighbours do not use it)
};

/// Copies n doubles (a joint vector or a parameter vector). For the paper's two-joint arms
/// (n = 2, 3 parameters) an inline copy: std::copy_n of a count known only at run time is a
/// call to memmove, which costs more than the copy (docs/scaling.md, "The reference
/// simulator").
inline void copy_doubles(const double* from, Eigen::Index n, double* to) {
  if (n == 2) {
    to[0] = from[0];
    to[1] = from[1];
  } else if (n == 3) {
    to[0] = from[0];
    to[1] = from[1];
    to[2] = from[2];
  } else {
    std::copy_n(from, n, to);
  }
}

/// RK4 stage of a step: c = 0, 1/2, 1 (stages 2 and 3 of classic RK4 share c = 1/2).
enum class Stage { Start, Middle, End };

class DelayQueue {
 public:
  DelayQueue(int sender, int dof, std::int64_t delay_steps);

  int sender() const { return sender_; }
  std::int64_t delay_steps() const { return delay_steps_; }

  /// Stores a sample. Samples must arrive in step order (a reliable, ordered stream);
  /// a repeat of the last step is ignored. Throws std::runtime_error on a gap, a sample from
  /// another sender, a wrong dimension, or a step already released.
  void push(const Sample& sample);

  /// Highest step index that computing step k reads (k - n + 1, or k for n = 0; at least 0,
  /// because the initial history needs q_j(0)).
  std::int64_t newest_needed(std::int64_t k) const;
  /// Whether everything step k reads has arrived.
  bool ready_for(std::int64_t k) const { return newest_ >= newest_needed(k); }
  /// Newest step stored, -1 before any.
  std::int64_t newest() const { return newest_; }

  /// Position and observed velocity to use at `stage` of step k. Requires ready_for(k).
  void lookup(std::int64_t k, Stage stage, Eigen::Ref<Eigen::VectorXd> q,
              Eigen::Ref<Eigen::VectorXd> vhat) const;

  /// The inputs of all three stages of step k at once, each exactly what lookup() gives
  /// for it (the two grid samples are fetched once), into dof entries at each pointer (the
  /// agent's per-step call: raw columns, no Eigen::Ref built per edge and step).
  /// Requires ready_for(k).
  void lookup_stages(std::int64_t k, double* q_start, double* vhat_start, double* q_middle,
                     double* vhat_middle, double* q_end, double* vhat_end) const;

  /// Network models (docs/networks.md): the inputs of step k when the start stage uses sample
  /// `start` and the end stage sample `end` (the newest arrived at t_k and at t_k+1); the middle
  /// stage is their mean, as lookup_stages() computes it. With `hold` (delay 0: zero-order hold)
  /// every stage uses `start`. Below 0: the initial history. Requires end <= newest().
  void lookup_used(std::int64_t start, std::int64_t end, bool hold, double* q_start,
                   double* vhat_start, double* q_middle, double* vhat_middle, double* q_end,
                   double* vhat_end) const;
  /// Sample s (below 0: the initial history). Requires s <= newest().
  void lookup_sample(std::int64_t s, Eigen::Ref<Eigen::VectorXd> q,
                     Eigen::Ref<Eigen::VectorXd> vhat) const;

  /// Real time, sampled mode (docs/hardware.md, "Real-time mode"): the one input of step k is
  /// sample k - n (k for n = 0), as in lockstep. If it has not arrived, the newest earlier one
  /// stands in for it and the call returns false (the sample is late). An index below 0 gives
  /// the initial history. Requires sample 0 (the initial history) to have arrived.
  bool lookup_held(std::int64_t k, Eigen::Ref<Eigen::VectorXd> q,
                   Eigen::Ref<Eigen::VectorXd> vhat) const;

  /// Releases the samples that no step >= k can read. Never releases sample 0's position,
  /// which is the initial history, nor the newest sample (what stands in for a late one).
  void release_before_step(std::int64_t k);

  /// Releases the samples older than s (network models: the oldest sample still in use), with
  /// the same exceptions as release_before_step().
  void release_before_sample(std::int64_t s);

  /// Number of samples currently held (bounded by the delay plus how far the sender runs ahead).
  std::size_t held() const { return std::size_t(newest_ - oldest_ + 1); }

 private:
  /// Sample s (below 0: the initial history, at rest at the first position); throws if it was
  /// released.
  void fetch_sample(std::int64_t s, double* q, double* vhat) const;
  /// [q, vhat] of stored sample s >= 0; throws if it was released.
  const double* grid_sample(std::int64_t s) const;
  void grow();
  const double* slot(std::int64_t step) const;

  int sender_;
  int dof_;
  std::int64_t delay_steps_;
  std::int64_t oldest_ = 0;   ///< oldest step still held
  std::int64_t newest_ = -1;  ///< newest step held
  std::size_t capacity_;      ///< ring capacity in samples
  std::vector<double> ring_;  ///< [q, vhat] per slot, slot = step % capacity
  Eigen::VectorXd initial_q_;
};

}  // namespace consensus::method
