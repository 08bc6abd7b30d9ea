#include "consensus/recording/recorder_thread.hpp"

#include <stdexcept>

namespace consensus::recording {

namespace {
/// A batch goes to the thread at this many bytes of rows (or ops): large enough that the
/// handover costs nothing per row, small enough to stay in the caches.
constexpr std::size_t kBatchBytes = 64 * 1024;
constexpr std::size_t kBatchOps = 2048;
/// At most this many batches wait: a recorder slower than the run holds the run up rather than
/// memory growing.
constexpr std::size_t kQueuedBatches = 4;
}  // namespace

RecorderThread::RecorderThread(RunRecorder& recorder) : recorder_(recorder) {
  open_.text.reserve(kBatchBytes + 4096);
  thread_ = std::thread([this] { work(); });
}

RecorderThread::~RecorderThread() {
  try {
    hand_over();
  } catch (...) {  // the failure was the recorder's, already kept for drain()
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  queued_.notify_all();
  thread_.join();
}

void RecorderThread::robot_row(int robot_id, std::string_view csv_row) {
  Op op;
  op.kind = Kind::Row;
  op.edge = std::size_t(robot_id);
  op.step = std::int64_t(csv_row.size());
  open_.ops.push_back(op);
  open_.text.append(csv_row);
  if (open_.text.size() >= kBatchBytes || open_.ops.size() >= kBatchOps) hand_over();
}

void RecorderThread::edge_step(std::size_t edge, std::int64_t step, std::int64_t age, bool lost) {
  Op op;
  op.kind = Kind::EdgeStep;
  op.edge = edge;
  op.step = step;
  op.age = age;
  op.lost = lost;
  open_.ops.push_back(op);
  if (open_.ops.size() >= kBatchOps) hand_over();
}

void RecorderThread::then(std::function<void(RunRecorder&)> call) {
  Op op;
  op.kind = Kind::Call;
  op.edge = open_.calls.size();
  open_.calls.push_back(std::move(call));
  open_.ops.push_back(op);
  hand_over();
}

void RecorderThread::hand_over() {
  if (open_.ops.empty()) return;
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return batches_.size() < kQueuedBatches; });
  batches_.push_back(std::move(open_));
  open_ = Batch{};
  if (!spare_.empty()) {
    open_ = std::move(spare_.back());
    spare_.pop_back();
  }
  queued_.notify_one();
}

void RecorderThread::drain() {
  hand_over();
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return batches_.empty() && !busy_; });
  if (!error_.empty()) throw std::runtime_error(error_);
}

void RecorderThread::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    queued_.wait(lock, [&] { return stopping_ || !batches_.empty(); });
    if (batches_.empty()) return;  // stopping, and everything handed over is recorded
    Batch batch = std::move(batches_.front());
    batches_.pop_front();
    busy_ = true;
    const bool failed = !error_.empty();
    lock.unlock();
    done_.notify_all();  // room in the queue
    std::string failure;
    if (!failed) {  // after a failure the recording is broken: nothing more goes in
      try {
        std::size_t at = 0;
        for (const Op& op : batch.ops)
          if (op.kind == Kind::Row) {
            recorder_.robot_row(int(op.edge),
                                std::string_view(batch.text).substr(at, std::size_t(op.step)));
            at += std::size_t(op.step);
          } else if (op.kind == Kind::EdgeStep) {
            recorder_.edge_step(op.edge, op.step, op.age, op.lost);
          } else {
            batch.calls[op.edge](recorder_);
          }
      } catch (const std::exception& e) {
        failure = e.what();
      }
    }
    batch.ops.clear();
    batch.text.clear();
    batch.calls.clear();
    lock.lock();
    if (!failure.empty() && error_.empty()) error_ = failure;
    spare_.push_back(std::move(batch));
    busy_ = false;
    done_.notify_all();
  }
}

}  // namespace consensus::recording
