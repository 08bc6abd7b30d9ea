#pragma once
// Records on a thread of its own (docs/recording.md, "Cost"): the caller's loop only copies
// each CSV row's text and each edge step into a batch; a thread of the recorder's own turns
// them into JSON messages, the spread and the chunks, in the order they were given, so the file
// is the one the RunRecorder would write called directly. consensus-sim records this way: its
// simulating thread does little more than without run.mcap.
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "consensus/recording/run_recorder.hpp"

namespace consensus::recording {

class RecorderThread {
 public:
  /// Feeds `recorder`, which this thread alone uses until drain() returns (or the destructor).
  explicit RecorderThread(RunRecorder& recorder);
  /// Records what was given, then stops the thread; a failure is lost here (call drain()).
  ~RecorderThread();
  RecorderThread(const RecorderThread&) = delete;
  RecorderThread& operator=(const RecorderThread&) = delete;

  /// RunRecorder::robot_row, later.
  void robot_row(int robot_id, std::string_view csv_row);
  /// RunRecorder::edge_step, later (`edge`: RunRecorder::edge_index, which may be called now).
  void edge_step(std::size_t edge, std::int64_t step, std::int64_t age, bool lost);
  /// `call(recorder)` on the recorder's thread, after everything given so far: e.g. the run's
  /// last events and RunRecorder::finish, while the caller goes on with other work.
  void then(std::function<void(RunRecorder&)> call);
  /// Returns once everything given is recorded: then the caller may use the recorder again.
  /// Throws the recorder's first failure (std::runtime_error with its text).
  void drain();

 private:
  enum class Kind : std::uint8_t { Row, EdgeStep, Call };
  struct Op {
    std::int64_t step = 0, age = 0;  ///< an edge step; a row: step = its text's length
    std::size_t edge = 0;            ///< an edge step; a row: its robot's id; a call: its index
    Kind kind = Kind::Row;
    bool lost = false;
  };
  struct Batch {
    std::vector<Op> ops;
    std::string text;  ///< the rows' text, one after the other
    std::vector<std::function<void(RunRecorder&)>> calls;
  };
  void hand_over();  ///< the open batch to the thread (waits while two are queued)
  void work();
  RunRecorder& recorder_;
  Batch open_;
  std::mutex mutex_;
  std::condition_variable queued_, done_;
  std::deque<Batch> batches_;
  std::vector<Batch> spare_;  ///< recorded batches, their buffers kept for reuse
  bool busy_ = false, stopping_ = false;
  std::string error_;  ///< the first failure
  std::thread thread_;
};

}  // namespace consensus::recording
