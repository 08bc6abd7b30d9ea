#include "consensus/method/delay_queue.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace consensus::method {

DelayQueue::DelayQueue(int sender, int dof, std::int64_t delay_steps)
    : sender_(sender),
      dof_(dof),
      delay_steps_(delay_steps),
      capacity_(std::size_t(delay_steps) + 2),
      ring_(capacity_ * 2 * std::size_t(dof)),
      initial_q_(Eigen::VectorXd::Zero(dof)) {
  if (dof < 1) throw std::invalid_argument("DelayQueue: dof must be >= 1");
  if (delay_steps < 0) throw std::invalid_argument("DelayQueue: negative delay");
}

std::int64_t DelayQueue::newest_needed(std::int64_t k) const {
  const std::int64_t needed = delay_steps_ == 0 ? k : k - delay_steps_ + 1;
  return std::max<std::int64_t>(needed, 0);
}

void DelayQueue::grow() {
  // Rehash into a ring twice as large; happens only while a sender runs ahead further than
  // before, so memory stays proportional to delay + lookahead.
  const std::size_t bigger = capacity_ * 2;
  std::vector<double> ring(bigger * 2 * std::size_t(dof_));
  for (std::int64_t s = oldest_; s <= newest_; ++s)
    std::copy_n(slot(s), 2 * dof_, ring.data() + (std::size_t(s) % bigger) * 2 * dof_);
  ring_.swap(ring);
  capacity_ = bigger;
}

const double* DelayQueue::slot(std::int64_t step) const {
  return ring_.data() + (std::size_t(step) % capacity_) * 2 * std::size_t(dof_);
}

void DelayQueue::push(const Sample& sample) {
  // Built only on an error: a heap string per sample was a tenth of the simulator's step cost.
  const auto who = [this] { return "delay queue for robot " + std::to_string(sender_); };
  if (sample.robot != sender_)
    throw std::runtime_error(who() + ": got a sample from robot " + std::to_string(sample.robot));
  if (sample.q.size() != dof_ || sample.vhat.size() != dof_)
    throw std::runtime_error(who() + ": sample of step " + std::to_string(sample.step) +
                             " has dimension " + std::to_string(sample.q.size()) + "/" +
                             std::to_string(sample.vhat.size()) + ", expected " +
                             std::to_string(dof_));
  if (sample.step == newest_) return;  // a retransmission of the last sample
  if (sample.step != newest_ + 1)
    throw std::runtime_error(who() + ": expected step " + std::to_string(newest_ + 1) + ", got " +
                             std::to_string(sample.step));
  if (std::size_t(sample.step - oldest_ + 1) > capacity_) grow();
  double* target = ring_.data() + (std::size_t(sample.step) % capacity_) * 2 * std::size_t(dof_);
  copy_doubles(sample.q.data(), dof_, target);
  copy_doubles(sample.vhat.data(), dof_, target + dof_);
  if (sample.step == 0) initial_q_ = sample.q;
  newest_ = sample.step;
}

void DelayQueue::fetch_sample(std::int64_t s, double* q, double* vhat) const {
  // Plain copies: this runs for every edge at every step (lookup_stages), where Eigen's
  // dynamic-size assignments cost more than the copy.
  const int n = dof_;
  if (s < 0) {  // initial history: at rest at the first transmitted position
    copy_doubles(initial_q_.data(), n, q);
    std::fill_n(vhat, n, 0.0);
    return;
  }
  const double* p = grid_sample(s);
  copy_doubles(p, n, q);
  copy_doubles(p + n, n, vhat);
}

void DelayQueue::lookup(std::int64_t k, Stage stage, Eigen::Ref<Eigen::VectorXd> q,
                        Eigen::Ref<Eigen::VectorXd> vhat) const {
  if (!ready_for(k))
    throw std::logic_error("delay queue for robot " + std::to_string(sender_) + ": step " +
                           std::to_string(k) + " needs sample " + std::to_string(newest_needed(k)) +
                           ", newest is " + std::to_string(newest_));
  if (delay_steps_ == 0) {
    fetch_sample(k, q.data(), vhat.data());
    return;
  }
  const std::int64_t first = k - delay_steps_;
  switch (stage) {
    case Stage::Start:
      fetch_sample(first, q.data(), vhat.data());
      break;
    case Stage::End:
      fetch_sample(first + 1, q.data(), vhat.data());
      break;
    case Stage::Middle: {
      // Linear interpolation at the half step: the mean of the two grid samples.
      double buffer[2][64];
      if (dof_ > 64) throw std::logic_error("delay queue: dof above 64");
      Eigen::Map<Eigen::VectorXd> q_next(buffer[0], dof_), v_next(buffer[1], dof_);
      fetch_sample(first, q.data(), vhat.data());
      fetch_sample(first + 1, q_next.data(), v_next.data());
      q = 0.5 * (q + q_next);
      vhat = 0.5 * (vhat + v_next);
      break;
    }
  }
}

void DelayQueue::lookup_stages(std::int64_t k, double* q_start, double* vhat_start,
                               double* q_middle, double* vhat_middle, double* q_end,
                               double* vhat_end) const {
  // Called for every edge at every step: the two grid samples fetched once for the three
  // stages. The values are exactly lookup()'s for each stage.
  const int n = dof_;
  if (!ready_for(k)) {  // throws, naming the missing sample
    lookup(k, Stage::Start, Eigen::Map<Eigen::VectorXd>(q_start, n),
           Eigen::Map<Eigen::VectorXd>(vhat_start, n));
    return;
  }
  const std::int64_t first = delay_steps_ == 0 ? k : k - delay_steps_;
  fetch_sample(first, q_start, vhat_start);
  if (delay_steps_ == 0) {  // zero-order hold: one sample for every stage
    for (int i = 0; i < n; ++i) {
      q_middle[i] = q_end[i] = q_start[i];
      vhat_middle[i] = vhat_end[i] = vhat_start[i];
    }
    return;
  }
  fetch_sample(first + 1, q_end, vhat_end);
  for (int i = 0; i < n; ++i) {  // the same expression as lookup(Middle): the mean
    q_middle[i] = 0.5 * (q_start[i] + q_end[i]);
    vhat_middle[i] = 0.5 * (vhat_start[i] + vhat_end[i]);
  }
}

void DelayQueue::lookup_used(std::int64_t start, std::int64_t end, bool hold, double* q_start,
                             double* vhat_start, double* q_middle, double* vhat_middle,
                             double* q_end, double* vhat_end) const {
  const int n = dof_;
  lookup_sample(start, Eigen::Map<Eigen::VectorXd>(q_start, n),
                Eigen::Map<Eigen::VectorXd>(vhat_start, n));
  if (hold) {
    for (int i = 0; i < n; ++i) {
      q_middle[i] = q_end[i] = q_start[i];
      vhat_middle[i] = vhat_end[i] = vhat_start[i];
    }
    return;
  }
  lookup_sample(end, Eigen::Map<Eigen::VectorXd>(q_end, n),
                Eigen::Map<Eigen::VectorXd>(vhat_end, n));
  for (int i = 0; i < n; ++i) {  // the same expression as lookup_stages()
    q_middle[i] = 0.5 * (q_start[i] + q_end[i]);
    vhat_middle[i] = 0.5 * (vhat_start[i] + vhat_end[i]);
  }
}

void DelayQueue::lookup_sample(std::int64_t s, Eigen::Ref<Eigen::VectorXd> q,
                               Eigen::Ref<Eigen::VectorXd> vhat) const {
  if (s > newest_)
    throw std::logic_error("delay queue for robot " + std::to_string(sender_) + ": sample " +
                           std::to_string(s) + " asked, newest is " + std::to_string(newest_));
  fetch_sample(s, q.data(), vhat.data());
}

void DelayQueue::release_before_sample(std::int64_t s) {
  const std::int64_t keep_from =
      std::min(std::max<std::int64_t>(s, 0), std::max<std::int64_t>(newest_, 0));
  if (keep_from > oldest_) oldest_ = keep_from;
}

const double* DelayQueue::grid_sample(std::int64_t s) const {
  if (s < oldest_)
    throw std::logic_error("delay queue for robot " + std::to_string(sender_) + ": sample " +
                           std::to_string(s) + " was already released");
  return slot(s);
}

bool DelayQueue::lookup_held(std::int64_t k, Eigen::Ref<Eigen::VectorXd> q,
                             Eigen::Ref<Eigen::VectorXd> vhat) const {
  if (newest_ < 0)
    throw std::logic_error("delay queue for robot " + std::to_string(sender_) +
                           ": no sample yet, not even the initial one (step " + std::to_string(k) +
                           ")");
  const std::int64_t wanted = k - delay_steps_;
  const bool on_time = wanted < 0 || newest_ >= wanted;
  fetch_sample(on_time ? wanted : newest_, q.data(), vhat.data());
  return on_time;
}

void DelayQueue::release_before_step(std::int64_t k) {
  // Step k reads nothing older than k - n; the newest sample stays (it may stand in for a late
  // one in real time).
  const std::int64_t keep_from =
      std::min(std::max<std::int64_t>(k - delay_steps_, 0), std::max<std::int64_t>(newest_, 0));
  if (keep_from > oldest_) oldest_ = keep_from;
}

}  // namespace consensus::method
