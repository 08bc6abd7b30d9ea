#pragma once
// Typed topics, writers and readers over the generated C types. The templates only add type
// safety; the C calls live in topic.cpp behind type-erased bases.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>

#include "consensus/dds/domain.hpp"
#include "consensus/dds/entity.hpp"
#include "consensus/dds/qos.hpp"

namespace consensus::dds {

/// Maps a generated C type to its topic descriptor. Specialise as
///   template <> struct TopicTraits<T> { static const dds_topic_descriptor* descriptor(); };
/// (wire.hpp does it for the project's types).
template <class T>
struct TopicTraits;

enum class InstanceState { kAlive, kDisposed, kNoWriters };

/// The parts of dds_sample_info_t the project uses.
struct SampleInfo {
  bool valid_data = false;
  InstanceState instance_state = InstanceState::kAlive;
  std::int64_t source_timestamp_ns = 0;  // writer's wall clock at write time
  std::uint64_t instance_handle = 0;     // one per key value (robot)
  std::uint64_t publication_handle = 0;  // identifies the writer
};

namespace detail {

class TopicBase : public Entity {
 public:
  const std::string& name() const noexcept { return name_; }

 protected:
  TopicBase(const Participant& participant, const dds_topic_descriptor* descriptor,
            const std::string& name);

 private:
  std::string name_;
};

class WriterBase : public Entity {
 protected:
  WriterBase(const Participant& participant, const TopicBase& topic, const Qos& qos);
  void write_erased(const void* sample);
};

class ReaderBase : public Entity {
 public:
  using SampleFn = void (*)(void* context, const void* sample, const SampleInfo& info);

 protected:
  ReaderBase(const Participant& participant, const TopicBase& topic, const Qos& qos);
  std::size_t take_erased(std::size_t max_samples, SampleFn fn, void* context);
};

}  // namespace detail

/// A topic of the generated type T. Topic QoS is left at its defaults: every writer and
/// reader is given a complete profile from qos.hpp.
template <class T>
class Topic : public detail::TopicBase {
 public:
  Topic(const Participant& participant, const std::string& name)
      : TopicBase(participant, TopicTraits<T>::descriptor(), name) {}
};

template <class T>
class Writer : public detail::WriterBase {
 public:
  Writer(const Participant& participant, const Topic<T>& topic, const Qos& qos)
      : WriterBase(participant, topic, qos) {}

  /// Serialises and sends `sample`; sequences and strings may borrow caller memory
  /// (_release = false, see wire.hpp), which only has to outlive this call. Throws Error,
  /// e.g. kTimeout when a KEEP_ALL history stayed full for the profile's max blocking time.
  void write(const T& sample) { write_erased(&sample); }
};

template <class T>
class Reader : public detail::ReaderBase {
 public:
  static constexpr std::size_t kAll = std::numeric_limits<std::size_t>::max();

  Reader(const Participant& participant, const Topic<T>& topic, const Qos& qos)
      : ReaderBase(participant, topic, qos) {}

  /// Takes up to `max_samples` samples (valid or not) and calls f(sample) or f(sample, info)
  /// for each one with valid data. The sample is loaned from Cyclone and only valid during the
  /// call: copy what you keep. The loan is returned even if f throws; the exception then
  /// propagates and the rest of that batch (at most 32 samples already taken) is dropped.
  /// Returns the number of valid samples passed to f; samples without data (instance disposed
  /// / no writers) are consumed silently.
  template <class F>
  std::size_t take(F&& f, std::size_t max_samples = kAll) {
    using Fn = std::remove_reference_t<F>;
    static_assert(
        std::is_invocable_v<Fn&, const T&, const SampleInfo&> || std::is_invocable_v<Fn&, const T&>,
        "take() needs f(const T&) or f(const T&, const SampleInfo&)");
    SampleFn trampoline = [](void* context, const void* sample, const SampleInfo& info) {
      Fn& fn = *static_cast<Fn*>(context);
      const T& typed = *static_cast<const T*>(sample);
      if constexpr (std::is_invocable_v<Fn&, const T&, const SampleInfo&>) {
        fn(typed, info);
      } else {
        fn(typed);
      }
    };
    return take_erased(max_samples, trampoline, const_cast<void*>(static_cast<const void*>(&f)));
  }
};

}  // namespace consensus::dds
