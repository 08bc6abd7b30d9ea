#include "consensus/recording/mcap_writer.hpp"

#include <fcntl.h>
#include <isa-l/crc.h>
#include <unistd.h>
#include <zstd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include "consensus/run/run_output.hpp"

using consensus::run::write_all;

namespace consensus::recording {

namespace {

// Record opcodes (mcap.dev/spec, "Records").
enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

constexpr char kMagic[] = "\x89MCAP0\r\n";
constexpr std::size_t kMagicSize = 8;

// Little-endian serialisation ("Serialization" in the spec).
// The hosts this builds on are little-endian, so the bytes of a value are its serialisation.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "MCAP integers are little-endian");
template <class T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}
void put_string(std::string& out, std::string_view s) {
  put<std::uint32_t>(out, std::uint32_t(s.size()));
  out.append(s);
}
void put_string_map(std::string& out, const std::map<std::string, std::string>& map) {
  std::string body;
  for (const auto& [key, value] : map) {
    put_string(body, key);
    put_string(body, value);
  }
  put_string(out, body);  // a map is its uint32 byte length and its entries
}
/// <opcode><uint64 content length><content>
std::string record(Opcode op, const std::string& content) {
  std::string r;
  r.reserve(9 + content.size());
  r.push_back(char(op));
  put<std::uint64_t>(r, content.size());
  r += content;
  return r;
}
/// The CRC32 of MCAP (zlib's crc32: reflected IEEE 802.3, pre- and post-inverted), continued
/// from `running` (0 to start).
std::uint32_t crc(std::uint32_t running, const std::string& bytes) {
  return crc32_gzip_refl(running, reinterpret_cast<const unsigned char*>(bytes.data()),
                         bytes.size());
}
}  // namespace

McapWriter::McapWriter(const std::string& path, McapOptions options)
    : path_(path), options_(std::move(options)) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "cannot create " + path);
  zstd_ = ZSTD_createCCtx();
  chunk_.reserve(options_.chunk_size + 4096);
  std::string header;
  put_string(header, "");  // no well-known profile: plain JSON channels
  put_string(header, options_.library);
  write_out(std::string(kMagic, kMagicSize) + record(kHeader, header));
  thread_ = std::thread([this] { work(); });
}

McapWriter::~McapWriter() {
  stop_thread();
  if (fd_ >= 0) ::close(fd_);
  ZSTD_freeCCtx(static_cast<ZSTD_CCtx*>(zstd_));
}

namespace {
constexpr std::size_t kQueuedChunks = 2;
}

void McapWriter::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    queued_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
    if (jobs_.empty()) return;  // stopping, and everything handed over is written
    ChunkJob job = std::move(jobs_.front());
    jobs_.pop_front();
    busy_ = true;
    done_.notify_all();  // room in the queue
    lock.unlock();
    std::string failure;
    if (error_.empty()) {  // after a failure the file is broken: write nothing more
      try {
        write_chunk(job);
      } catch (const std::exception& e) {
        failure = e.what();
      }
    }
    lock.lock();
    if (!failure.empty() && error_.empty()) error_ = failure;
    busy_ = false;
    done_.notify_all();
  }
}

void McapWriter::drain() {
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return jobs_.empty() && !busy_; });
  if (!error_.empty()) throw std::runtime_error(error_);
}

void McapWriter::stop_thread() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  queued_.notify_all();
  thread_.join();
}

void McapWriter::write_out(const std::string& bytes) {
  if (fd_ < 0 || finished_)
    throw std::runtime_error("cannot write " + path_ + ": already finished");
  write_all(fd_, bytes.data(), bytes.size(), path_);
  data_crc_ = crc(data_crc_, bytes);
  offset_ += bytes.size();
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding,
                                     const std::string& data) {
  const auto id = std::uint16_t(schema_records_.size() + 1);
  std::string content;
  put<std::uint16_t>(content, id);
  put_string(content, name);
  put_string(content, encoding);
  put_string(content, data);
  schema_records_.push_back(record(kSchema, content));
  drain();  // records outside chunks keep their place in the file
  write_out(schema_records_.back());
  return id;
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, const std::string& topic,
                                      const std::string& message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  const auto id = std::uint16_t(channel_records_.size() + 1);
  std::string content;
  put<std::uint16_t>(content, id);
  put<std::uint16_t>(content, schema_id);
  put_string(content, topic);
  put_string(content, message_encoding);
  put_string_map(content, metadata);
  channel_records_.push_back(record(kChannel, content));
  drain();
  write_out(channel_records_.back());
  channel_counts_.resize(id + 1, 0);
  sequences_.resize(id + 1, 0);
  chunk_messages_.resize(id + 1);
  return id;
}

void McapWriter::add_metadata(const std::string& name,
                              const std::map<std::string, std::string>& values) {
  std::string content;
  put_string(content, name);
  put_string_map(content, values);
  const std::string r = record(kMetadata, content);
  drain();
  metadata_.push_back({offset_, r.size(), name});
  write_out(r);
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint64_t log_time,
                               std::uint64_t publish_time, std::string_view data) {
  if (channel_id == 0 || channel_id >= chunk_messages_.size())
    throw std::logic_error("MCAP message on unknown channel " + std::to_string(channel_id));
  const bool first_in_chunk = chunk_.empty();
  chunk_messages_[channel_id].emplace_back(log_time, chunk_.size());
  // The record's 31 bytes before its data in one append: this runs once per message.
  char head[1 + 8 + 2 + 4 + 8 + 8];
  const std::uint64_t length = 2 + 4 + 8 + 8 + data.size();
  const std::uint32_t sequence = ++sequences_[channel_id];
  head[0] = char(kMessage);
  std::memcpy(head + 1, &length, 8);
  std::memcpy(head + 9, &channel_id, 2);
  std::memcpy(head + 11, &sequence, 4);
  std::memcpy(head + 15, &log_time, 8);
  std::memcpy(head + 23, &publish_time, 8);
  chunk_.append(head, sizeof head);
  chunk_.append(data);
  if (first_in_chunk || log_time < chunk_start_) chunk_start_ = log_time;
  if (first_in_chunk || log_time > chunk_end_) chunk_end_ = log_time;
  if (message_count_ == 0 || log_time < start_time_) start_time_ = log_time;
  if (message_count_ == 0 || log_time > end_time_) end_time_ = log_time;
  ++message_count_;
  ++channel_counts_[channel_id];
  if (chunk_.size() >= options_.chunk_size) flush_chunk();
}

void McapWriter::flush_chunk() {
  if (chunk_.empty()) return;
  ChunkJob job;
  job.start = chunk_start_;
  job.end = chunk_end_;
  for (std::size_t id = 1; id < chunk_messages_.size(); ++id)
    if (!chunk_messages_[id].empty())
      job.indexes.emplace_back(std::uint16_t(id), std::move(chunk_messages_[id]));
  for (MessageIndex& index : chunk_messages_) index.clear();
  job.records.swap(chunk_);
  chunk_.reserve(options_.chunk_size + 4096);
  std::unique_lock<std::mutex> lock(mutex_);
  if (!error_.empty()) throw std::runtime_error(error_);
  done_.wait(lock, [&] { return jobs_.size() < kQueuedChunks; });
  jobs_.push_back(std::move(job));
  queued_.notify_one();
}

void McapWriter::write_chunk(const ChunkJob& job) {
  auto* context = static_cast<ZSTD_CCtx*>(zstd_);
  compressed_.resize(ZSTD_compressBound(job.records.size()));
  const std::size_t size =
      ZSTD_compressCCtx(context, compressed_.data(), compressed_.size(), job.records.data(),
                        job.records.size(), options_.zstd_level);
  if (ZSTD_isError(size))
    throw std::runtime_error("cannot compress a chunk of " + path_ + ": " +
                             ZSTD_getErrorName(size));
  std::string content;
  content.reserve(64 + size);
  put<std::uint64_t>(content, job.start);
  put<std::uint64_t>(content, job.end);
  put<std::uint64_t>(content, job.records.size());
  put<std::uint32_t>(content, crc(0, job.records));
  put_string(content, "zstd");
  put<std::uint64_t>(content, size);
  content.append(compressed_.data(), size);

  ChunkIndex index;
  index.start = job.start;
  index.end = job.end;
  index.offset = offset_;
  std::string bytes = record(kChunk, content);
  index.length = bytes.size();
  index.compressed_size = size;
  index.uncompressed_size = job.records.size();
  // One message index per channel in the chunk, right after it, in channel order.
  for (const auto& [id, entries] : job.indexes) {
    std::string mi;
    put<std::uint16_t>(mi, id);
    put<std::uint32_t>(mi, std::uint32_t(entries.size() * 16));
    for (const auto& [time, position] : entries) {
      put<std::uint64_t>(mi, time);
      put<std::uint64_t>(mi, position);
    }
    index.message_index_offsets.emplace_back(id, offset_ + bytes.size());
    const std::string r = record(kMessageIndex, mi);
    index.message_index_length += r.size();
    bytes += r;
  }
  write_out(bytes);  // the chunk and its indexes in one write: a crash leaves all or a tail
  chunk_indexes_.push_back(std::move(index));
}

void McapWriter::finish() {
  flush_chunk();
  drain();
  stop_thread();
  std::string data_end;
  put<std::uint32_t>(data_end, data_crc_);  // every byte from the magic up to Data End
  write_out(record(kDataEnd, data_end));

  // The summary, grouped by opcode, and one Summary Offset per group.
  const std::uint64_t summary_start = offset_;
  std::string summary, offsets;
  auto group = [&](Opcode op, const std::string& records) {
    if (records.empty()) return;
    std::string so;
    put<std::uint8_t>(so, op);
    put<std::uint64_t>(so, summary_start + summary.size());
    put<std::uint64_t>(so, records.size());
    offsets += record(kSummaryOffset, so);
    summary += records;
  };
  std::string schemas, channels, statistics, metadata, chunks;
  for (const std::string& r : schema_records_) schemas += r;
  for (const std::string& r : channel_records_) channels += r;
  {
    std::string s;
    put<std::uint64_t>(s, message_count_);
    put<std::uint16_t>(s, std::uint16_t(schema_records_.size()));
    put<std::uint32_t>(s, std::uint32_t(channel_records_.size()));
    put<std::uint32_t>(s, 0);  // attachments
    put<std::uint32_t>(s, std::uint32_t(metadata_.size()));
    put<std::uint32_t>(s, std::uint32_t(chunk_indexes_.size()));
    put<std::uint64_t>(s, start_time_);
    put<std::uint64_t>(s, end_time_);
    std::string counts;
    for (std::size_t id = 1; id < channel_counts_.size(); ++id) {
      put<std::uint16_t>(counts, std::uint16_t(id));
      put<std::uint64_t>(counts, channel_counts_[id]);
    }
    put_string(s, counts);
    statistics = record(kStatistics, s);
  }
  for (const MetadataIndex& m : metadata_) {
    std::string s;
    put<std::uint64_t>(s, m.offset);
    put<std::uint64_t>(s, m.length);
    put_string(s, m.name);
    metadata += record(kMetadataIndex, s);
  }
  for (const ChunkIndex& c : chunk_indexes_) {
    std::string s;
    put<std::uint64_t>(s, c.start);
    put<std::uint64_t>(s, c.end);
    put<std::uint64_t>(s, c.offset);
    put<std::uint64_t>(s, c.length);
    std::string map;
    for (const auto& [id, at] : c.message_index_offsets) {
      put<std::uint16_t>(map, id);
      put<std::uint64_t>(map, at);
    }
    put_string(s, map);
    put<std::uint64_t>(s, c.message_index_length);
    put_string(s, "zstd");
    put<std::uint64_t>(s, c.compressed_size);
    put<std::uint64_t>(s, c.uncompressed_size);
    chunks += record(kChunkIndex, s);
  }
  group(kSchema, schemas);
  group(kChannel, channels);
  group(kStatistics, statistics);
  group(kMetadataIndex, metadata);
  group(kChunkIndex, chunks);
  const std::uint64_t summary_offset_start = summary_start + summary.size();
  std::string footer;
  footer.push_back(char(kFooter));
  put<std::uint64_t>(footer, 8 + 8 + 4);
  put<std::uint64_t>(footer, summary_start);
  put<std::uint64_t>(footer, summary_offset_start);
  // The summary CRC covers the summary, the offsets and the footer up to this field.
  const std::uint32_t summary_crc = crc(crc(crc(0, summary), offsets), footer);
  put<std::uint32_t>(footer, summary_crc);
  write_out(summary + offsets + footer + std::string(kMagic, kMagicSize));
  finished_ = true;
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0 && errno != EINTR)
    throw std::system_error(errno, std::generic_category(), "cannot write " + path_);
}

}  // namespace consensus::recording
