#include "consensus/dds/trust.hpp"

#include <algorithm>
#include <cstring>
#include <utility>

#include "check.hpp"
#include "consensus/dds/status.hpp"
#include "consensus/dds/topic_names.hpp"

namespace consensus::dds {

namespace {

std::string hex(const dds_guid_t& guid) {
  static const char digits[] = "0123456789abcdef";
  std::string text;
  for (unsigned char byte : guid.v) {
    text += digits[byte >> 4];
    text += digits[byte & 15];
  }
  return text;
}

}  // namespace

PeerDirectory::PeerDirectory(const Participant& participant)
    : Entity(detail::check(dds_create_reader(participant.handle(),
                                             DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, nullptr, nullptr),
                           "dds_create_reader(DCPSParticipant)")) {}

// From the properties Cyclone puts into a participant's QoS, as far as the participant
// announced them. Reads (never takes) the built-in topic, so every lookup sees every peer.
std::string PeerDirectory::process(const std::string& guid) const {
  constexpr int kMax = 256;
  std::vector<void*> samples(kMax, nullptr);
  std::vector<dds_sample_info_t> infos(kMax);
  const dds_return_t n = dds_read(handle(), samples.data(), infos.data(), kMax, kMax);
  std::string text;
  for (dds_return_t i = 0; i < n && text.empty(); ++i) {
    if (!infos[std::size_t(i)].valid_data) continue;
    const auto* p = static_cast<const dds_builtintopic_participant_t*>(samples[std::size_t(i)]);
    if (hex(p->key) != guid || !p->qos) continue;
    auto prop = [&](const char* name) {
      char* value = nullptr;
      std::string s;
      if (dds_qget_prop(p->qos, name, &value) && value) s = value;
      dds_free(value);
      return s;
    };
    const std::string name = prop("__ProcessName"), pid = prop("__Pid"), host = prop("__Hostname");
    if (!name.empty()) text = "process " + name;
    if (!pid.empty()) text += (text.empty() ? "pid " : " pid ") + pid;
    if (!host.empty()) text += (text.empty() ? "host " : " on host ") + host;
    if (text.empty()) text = "process unknown";
  }
  if (n > 0) (void)dds_return_loan(handle(), samples.data(), n);
  return text == "process unknown" ? std::string() : text;
}

std::string WriterIdentity::describe() const {
  std::string text = "writer " + guid + " (participant " + participant;
  if (!process.empty()) text += ", " + process;
  return text + ")";
}

std::vector<std::uint64_t> matched_publications(const detail::ReaderBase& reader) {
  std::vector<dds_instance_handle_t> handles(8);
  for (;;) {
    const dds_return_t n =
        detail::check(dds_get_matched_publications(reader.handle(), handles.data(), handles.size()),
                      "dds_get_matched_publications");
    if (std::size_t(n) <= handles.size()) {
      handles.resize(std::size_t(n));
      return {handles.begin(), handles.end()};
    }
    handles.resize(std::size_t(n));
  }
}

std::optional<WriterIdentity> matched_publication(const detail::ReaderBase& reader,
                                                  std::uint64_t handle,
                                                  const PeerDirectory* peers) {
  dds_builtintopic_endpoint_t* data = dds_get_matched_publication_data(reader.handle(), handle);
  if (!data) return std::nullopt;
  WriterIdentity id;
  id.handle = handle;
  id.guid = hex(data->key);
  id.participant = hex(data->participant_key);
  std::uint32_t n = 0;
  char** names = nullptr;
  if (data->qos && dds_qget_partition(data->qos, &n, &names)) {
    for (std::uint32_t i = 0; i < n; ++i) {
      id.partitions.emplace_back(names[i]);
      dds_free(names[i]);
    }
    dds_free(names);
  }
  dds_builtintopic_free_endpoint(data);
  if (peers) id.process = peers->process(id.participant);
  return id;
}

void SoleWriter::intruder(const detail::ReaderBase& reader, std::uint64_t handle,
                          const std::string& how) const {
  const std::optional<WriterIdentity> other = matched_publication(reader, handle, peers_);
  std::string text =
      "another process is publishing as " + claimed_ + ": " +
      (other ? other->describe()
             : "a writer that has left already (handle " + std::to_string(handle) + ")") +
      " " + how;
  if (pinned_) text += " besides the " + pinned_->describe() + " matched at discovery";
  throw Intruder(text);
}

bool SoleWriter::check(const detail::ReaderBase& reader) {
  const std::vector<std::uint64_t> handles = matched_publications(reader);
  for (std::uint64_t h : handles) {
    if (pinned_ && h == pinned_->handle) continue;
    if (std::optional<WriterIdentity> id = matched_publication(reader, h, peers_)) {
      if (!pinned_) {
        pinned_ = std::move(id);
        continue;
      }
      if (id->guid == pinned_->guid) {  // the same writer, matched again under a new handle
        pinned_before_.push_back(pinned_->handle);
        pinned_->handle = h;
        continue;
      }
    }
    intruder(reader, h, "matched the same topic");
  }
  // A writer that matched and left since: the total count counts every match, of the pinned
  // writer's re-matches too.
  if (pinned_ && subscription_matched(reader).total_count > 1 + pinned_before_.size()) {
    std::string text =
        "another process is publishing as " + claimed_ + ": a second writer matched this topic";
    throw Intruder(text + " besides the " + pinned_->describe() + " matched at discovery");
  }
  return pinned_.has_value();
}

void SoleWriter::check(const detail::ReaderBase& reader, const SampleInfo& info) {
  if (pinned_ && info.publication_handle == pinned_->handle) return;
  check(reader);
  if (pinned_ && info.publication_handle == pinned_->handle) return;
  if (std::find(pinned_before_.begin(), pinned_before_.end(), info.publication_handle) !=
      pinned_before_.end())
    return;  // sent by the pinned writer before it was matched again
  intruder(reader, info.publication_handle, "sent a sample");
}

void ParticipantPins::check(const detail::ReaderBase& reader, const SampleInfo& info,
                            std::int32_t robot) {
  auto known = known_.find(info.publication_handle);
  std::optional<WriterIdentity> identity;
  if (known == known_.end()) {
    identity = matched_publication(reader, info.publication_handle, peers_);
    if (!identity)
      throw Intruder("another process may be publishing as robot " + std::to_string(robot) +
                     ": a sample came from a writer that left before it could be identified "
                     "(handle " +
                     std::to_string(info.publication_handle) + ")");
    known =
        known_.emplace(info.publication_handle, Known{identity->participant, identity->partitions})
            .first;
  }
  const Known& writer = known->second;
  auto describe = [&] {
    if (!identity) identity = matched_publication(reader, info.publication_handle, peers_);
    WriterIdentity id = identity ? *identity : WriterIdentity{};
    id.participant = writer.participant;
    return id.describe();
  };
  // A robot's writers write in its partition only: anything else is someone else's claim
  // (in a secure run access control refuses such a writer before it can send anything).
  const std::string own = wire::robot_partition(robot);
  if (writer.partitions.size() != 1 || writer.partitions[0] != own) {
    std::string where;
    for (const std::string& p : writer.partitions) where += (where.empty() ? "" : ", ") + p;
    throw Intruder("another process is publishing as robot " + std::to_string(robot) + ": " +
                   describe() + " writes in partition(s) '" + where + "', not '" + own + "'");
  }
  const auto pin = pins_.find(robot);
  if (pin == pins_.end()) {
    if (!identity) identity = matched_publication(reader, info.publication_handle, peers_);
    WriterIdentity& first = pins_[robot] = identity ? *identity : WriterIdentity{};
    first.participant = writer.participant;
    return;
  }
  if (pin->second.participant == writer.participant) return;
  throw Intruder("another process is publishing as robot " + std::to_string(robot) + ": " +
                 describe() + " besides the " + pin->second.describe() +
                 " that spoke for it first");
}

}  // namespace consensus::dds
