#include "consensus/recording/mcap_reader.hpp"

#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string_view>

namespace consensus::recording {

namespace {

/// Little-endian fields of a record's content (mcap.dev/spec, "Serialization"); a field that
/// runs past the end throws.
class Fields {
 public:
  Fields(std::string_view bytes, const std::string& path) : bytes_(bytes), path_(path) {}
  template <class T>
  T get() {
    need(sizeof(T));
    T value;
    std::memcpy(&value, bytes_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return value;
  }
  std::string_view bytes(std::uint64_t n) {
    need(n);
    const std::string_view b = bytes_.substr(at_, n);
    at_ += n;
    return b;
  }
  std::string_view string() { return bytes(get<std::uint32_t>()); }
  std::string_view rest() { return bytes(bytes_.size() - at_); }
  bool done() const { return at_ == bytes_.size(); }

 private:
  void need(std::uint64_t n) const {
    if (n > bytes_.size() - at_) throw std::runtime_error(path_ + ": a record ends early");
  }
  std::string_view bytes_;
  std::size_t at_ = 0;
  const std::string& path_;
};

constexpr std::uint8_t kChannel = 0x04, kMessage = 0x05, kChunk = 0x06, kMetadata = 0x0C,
                       kDataEnd = 0x0F;

struct Reader {
  const std::string& path;
  const std::vector<std::string>& topics;
  RecordedFile file;
  std::map<std::uint16_t, std::string> wanted;  ///< channel id -> topic, of the topics asked for

  /// The records in `bytes`; false once a record is incomplete (the rest of a cut file) or the
  /// data section ends.
  bool records(std::string_view bytes) {
    for (std::size_t at = 0; at < bytes.size();) {
      if (bytes.size() - at < 9) return false;
      const auto op = std::uint8_t(bytes[at]);
      std::uint64_t length;
      std::memcpy(&length, bytes.data() + at + 1, 8);
      if (length > bytes.size() - at - 9) return false;
      Fields content(bytes.substr(at + 9, length), path);
      at += 9 + length;
      if (op == kDataEnd) return false;
      if (op == kChannel) {
        const auto id = content.get<std::uint16_t>();
        content.get<std::uint16_t>();  // schema
        const std::string topic(content.string());
        if (std::find(topics.begin(), topics.end(), topic) != topics.end()) wanted[id] = topic;
      } else if (op == kMessage) {
        const auto channel = content.get<std::uint16_t>();
        content.get<std::uint32_t>();  // sequence
        const auto log_time = content.get<std::uint64_t>();
        const auto publish_time = content.get<std::uint64_t>();
        const auto found = wanted.find(channel);
        if (found != wanted.end())
          file.messages.push_back(
              {found->second, log_time, publish_time, std::string(content.rest())});
      } else if (op == kMetadata) {
        const std::string name(content.string());
        Fields map(content.string(), path);
        auto& values = file.metadata[name];
        while (!map.done()) {
          const std::string key(map.string());
          values[key] = std::string(map.string());
        }
      } else if (op == kChunk) {
        content.get<std::uint64_t>();  // start
        content.get<std::uint64_t>();  // end
        const auto size = content.get<std::uint64_t>();
        content.get<std::uint32_t>();  // CRC: the reference readers check it
        const std::string_view compression = content.string();
        const std::string_view data = content.bytes(content.get<std::uint64_t>());
        if (compression != "zstd" && !compression.empty())
          throw std::runtime_error(path + ": a chunk compressed with " + std::string(compression));
        std::string records_bytes;
        if (compression.empty()) {
          records_bytes = std::string(data);
        } else {
          records_bytes.resize(size);
          const std::size_t n =
              ZSTD_decompress(records_bytes.data(), size, data.data(), data.size());
          if (ZSTD_isError(n) || n != size)
            throw std::runtime_error(path + ": a chunk does not decompress");
        }
        records(records_bytes);
      }
    }
    return true;
  }
};

}  // namespace

RecordedFile read_recorded_file(const std::string& path, const std::vector<std::string>& topics) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  constexpr std::string_view kMagic("\x89MCAP0\r\n", 8);
  if (bytes.compare(0, kMagic.size(), kMagic) != 0)
    throw std::runtime_error(path + ": not an MCAP file");
  Reader reader{path, topics, {}, {}};
  reader.records(std::string_view(bytes).substr(kMagic.size()));
  return std::move(reader.file);
}

}  // namespace consensus::recording
