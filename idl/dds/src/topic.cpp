#include "consensus/dds/topic.hpp"

#include <algorithm>
#include <utility>

#include "check.hpp"

namespace consensus::dds::detail {

namespace {

InstanceState to_instance_state(dds_instance_state_t s) {
  switch (s) {
    case DDS_IST_NOT_ALIVE_DISPOSED:
      return InstanceState::kDisposed;
    case DDS_IST_NOT_ALIVE_NO_WRITERS:
      return InstanceState::kNoWriters;
    default:
      return InstanceState::kAlive;
  }
}

// Returns a loan exactly once: explicitly (errors reported) or, if the sample callback threw,
// from the destructor (errors swallowed, the callback's exception wins).
class Loan {
 public:
  Loan(dds_entity_t reader, void** samples, dds_return_t count)
      : reader_(reader), samples_(samples), count_(count) {}
  ~Loan() {
    if (count_ > 0) (void)dds_return_loan(reader_, samples_, count_);
  }
  Loan(const Loan&) = delete;
  Loan& operator=(const Loan&) = delete;
  void give_back() {
    const dds_return_t n = std::exchange(count_, 0);
    check(dds_return_loan(reader_, samples_, n), "dds_return_loan");
  }

 private:
  dds_entity_t reader_;
  void** samples_;
  dds_return_t count_;
};

}  // namespace

TopicBase::TopicBase(const Participant& participant, const dds_topic_descriptor* descriptor,
                     const std::string& name)
    : Entity(
          check(dds_create_topic(participant.handle(), descriptor, name.c_str(), nullptr, nullptr),
                "dds_create_topic(\"" + name + "\")")),
      name_(name) {}

WriterBase::WriterBase(const Participant& participant, const TopicBase& topic, const Qos& qos)
    : Entity(check(dds_create_writer(participant.handle(), topic.handle(), qos.get(), nullptr),
                   "dds_create_writer(\"" + topic.name() + "\")")) {}

void WriterBase::write_erased(const void* sample) {
  check(dds_write(handle(), sample), "dds_write");
}

ReaderBase::ReaderBase(const Participant& participant, const TopicBase& topic, const Qos& qos)
    : Entity(check(dds_create_reader(participant.handle(), topic.handle(), qos.get(), nullptr),
                   "dds_create_reader(\"" + topic.name() + "\")")) {}

std::size_t ReaderBase::take_erased(std::size_t max_samples, SampleFn fn, void* context) {
  constexpr std::size_t kBatch = 32;
  std::size_t taken = 0;
  std::size_t valid = 0;
  while (taken < max_samples) {
    const std::size_t want = std::min(kBatch, max_samples - taken);
    // Null entries ask Cyclone to loan its own buffers (no copy, no allocation by us).
    void* samples[kBatch] = {nullptr};
    dds_sample_info_t infos[kBatch];
    const dds_return_t n =
        check(dds_take(handle(), samples, infos, want, static_cast<uint32_t>(want)), "dds_take");
    if (n == 0) break;
    Loan loan(handle(), samples, n);
    for (dds_return_t i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;  // instance state change only, no payload
      SampleInfo info;
      info.valid_data = true;
      info.instance_state = to_instance_state(infos[i].instance_state);
      info.source_timestamp_ns = infos[i].source_timestamp;
      info.instance_handle = infos[i].instance_handle;
      info.publication_handle = infos[i].publication_handle;
      fn(context, samples[i], info);
      ++valid;
    }
    loan.give_back();
    taken += static_cast<std::size_t>(n);
    if (static_cast<std::size_t>(n) < want) break;  // reader drained
  }
  return valid;
}

}  // namespace consensus::dds::detail
