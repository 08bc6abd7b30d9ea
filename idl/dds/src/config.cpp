#include "consensus/dds/config.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <sstream>
#include <stdexcept>

#include "consensus/net/ipv4.hpp"

namespace consensus::dds {

namespace {

// Run tags ("consensus-" and 16 hex digits) need 27; the bound keeps the XML line short.
constexpr std::size_t kMaxTagLength = 64;

[[noreturn]] void reject(const std::string& what) {
  throw std::invalid_argument("consensus::dds::NetworkConfig: " + what);
}

bool valid_interface_name(const std::string& s) {
  // Linux interface names: at most 15 bytes, no '/', no whitespace. Restrict further to
  // characters that need no XML escaping.
  if (s.empty() || s.size() > 15) return false;
  for (char c : s) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' ||
                    c == '.' || c == ':' || c == '@';
    if (!ok) return false;
  }
  return true;
}

}  // namespace

int participant_index_for(int processes, int headroom) {
  if (processes < 1 || headroom < 0) {
    throw std::invalid_argument("participant_index_for: processes >= 1, headroom >= 0");
  }
  // 0.10.2 admits MaxAutoParticipantIndex processes, not one more as documented.
  return processes + headroom;
}

void validate(const NetworkConfig& c) {
  if (c.network_interface.empty()) reject("network_interface is empty");
  if (const auto o = net::parse_ipv4(c.network_interface)) {
    if (net::is_multicast(*o)) reject("network_interface " + c.network_interface + " is multicast");
    if (*o == std::array<int, 4>{0, 0, 0, 0}) reject("network_interface 0.0.0.0");
  } else if (!valid_interface_name(c.network_interface)) {
    reject("network_interface '" + c.network_interface + "' is neither a name nor an IPv4 address");
  }

  if (c.peers.empty()) reject("no peers: without multicast, discovery needs unicast peers");
  for (const std::string& p : c.peers) {
    const std::size_t colon = p.find(':');
    if (colon != std::string::npos) {
      const std::string port = p.substr(colon + 1);
      const bool digits =
          !port.empty() && port.size() <= 5 && std::all_of(port.begin(), port.end(), [](char ch) {
            return std::isdigit(static_cast<unsigned char>(ch));
          });
      if (!digits || std::stoi(port) < 1 || std::stoi(port) > 65535)
        reject("peer '" + p + "': the port must be in 1..65535");
    }
    const auto peer = net::parse_ipv4(p.substr(0, colon));
    if (!peer) reject("peer '" + p + "' is not an IPv4 dotted quad");
    const std::array<int, 4>& o = *peer;
    if (net::is_multicast(o)) reject("peer " + p + " is multicast (224.0.0.0/4)");
    if (o == std::array<int, 4>{0, 0, 0, 0} || o == std::array<int, 4>{255, 255, 255, 255}) {
      reject("peer " + p + " is not a unicast address");
    }
  }

  if (c.max_participant_index < 1 || c.max_participant_index > kMaxParticipantIndexLimit) {
    reject("max_participant_index must be in 1.." + std::to_string(kMaxParticipantIndexLimit));
  }

  if (c.participant_index &&
      (*c.participant_index < 0 || *c.participant_index > kMaxFixedParticipantIndex)) {
    reject("participant_index must be in 0.." + std::to_string(kMaxFixedParticipantIndex));
  }

  if (c.own_port && (*c.own_port < 1024 || *c.own_port > 65534))
    reject("own_port must be in 1024..65534 (it and the next port)");
  if (int(c.participant_index.has_value()) + int(c.own_port.has_value()) + int(c.ephemeral_ports) >
      1)
    reject("participant_index, own_port and ephemeral_ports exclude each other");

  if (c.trace_file.find_first_of("<>&\"'") != std::string::npos)
    reject("trace_file '" + c.trace_file + "' has a character XML would need escaped");

  if (c.tag.size() > kMaxTagLength) reject("tag longer than 64 characters");
  for (char ch : c.tag) {
    const bool ok = std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-';
    if (!ok) reject("tag '" + c.tag + "' may only contain [A-Za-z0-9_-]");
  }

  // Below ~10 ms the lease is shorter than Cyclone's own scheduling jitter on a busy host.
  if (c.lease_duration < std::chrono::milliseconds(10) ||
      c.lease_duration > std::chrono::hours(1)) {
    reject("lease_duration must be in [10 ms, 1 h]");
  }
  for (const auto& [value, name] : {std::pair{c.max_message_size, "max_message_size"},
                                    std::pair{c.fragment_size, "fragment_size"}})
    if (value && (*value < kMinUdpPayload || *value > kMaxUdpPayload))
      reject(std::string(name) + " must be in [" + std::to_string(kMinUdpPayload) + ", " +
             std::to_string(kMaxUdpPayload) + "] bytes");
  if (c.max_message_size && c.fragment_size && *c.fragment_size > *c.max_message_size)
    reject("fragment_size must not exceed max_message_size");
  if (c.writer_history_watermark < (64u << 10) || c.writer_history_watermark > (1u << 30))
    reject("writer_history_watermark must be in [64 KiB, 1 GiB]");
  if (c.external_domain_id && *c.external_domain_id > kMaxDomainId) {
    reject("external_domain_id must be <= " + std::to_string(kMaxDomainId) + " (UDP port range)");
  }
}

int discovery_port(std::uint32_t domain, int index) {
  if (domain > kMaxDomainId || index < 0 || index > kMaxFixedParticipantIndex)
    throw std::invalid_argument("discovery_port: domain <= " + std::to_string(kMaxDomainId) +
                                ", index 0.." + std::to_string(kMaxFixedParticipantIndex));
  return 7400 + 250 * int(domain) + 10 + 2 * index;
}

NetworkConfig graph_discovery_config(NetworkConfig base, const std::vector<DiscoveryPeer>& peers) {
  base.peers.clear();
  for (const DiscoveryPeer& p : peers)
    base.peers.push_back(p.address + ":" + std::to_string(p.port));
  return base;
}

std::string cyclone_xml(const NetworkConfig& c) {
  validate(c);
  const char* attribute = net::parse_ipv4(c.network_interface) ? "address" : "name";
  std::ostringstream x;
  x << "<CycloneDDS xmlns=\"https://cdds.io/config\">\n"
    << "  <Domain id=\"any\">\n"
    << "    <General>\n"
    << "      <Interfaces>\n"
    << "        <NetworkInterface " << attribute << "=\"" << c.network_interface
    << "\" multicast=\"false\"/>\n"
    << "      </Interfaces>\n"
    << "      <AllowMulticast>false</AllowMulticast>\n";
  if (c.max_message_size)
    x << "      <MaxMessageSize>" << *c.max_message_size << "B</MaxMessageSize>\n";
  if (c.fragment_size) x << "      <FragmentSize>" << *c.fragment_size << "B</FragmentSize>\n";
  x << "    </General>\n"
    << "    <Discovery>\n"
    << "      <ParticipantIndex>"
    << (c.participant_index ? std::to_string(*c.participant_index)
        : c.own_port        ? std::string("0")
        : c.ephemeral_ports ? std::string("none")
                            : std::string("auto"))
    << "</ParticipantIndex>\n"
    << "      <MaxAutoParticipantIndex>" << c.max_participant_index
    << "</MaxAutoParticipantIndex>\n"
    << "      <Peers>\n";
  for (const std::string& p : c.peers) x << "        <Peer address=\"" << p << "\"/>\n";
  x << "      </Peers>\n";
  if (c.own_port) {
    // Index 0 at Base own_port: discovery on own_port, data on own_port + 1, whatever the
    // domain. The multicast offsets are unused (multicast is off).
    x << "      <Ports>\n"
      << "        <Base>" << *c.own_port << "</Base>\n"
      << "        <DomainGain>0</DomainGain>\n"
      << "        <ParticipantGain>2</ParticipantGain>\n"
      << "        <MulticastMetaOffset>0</MulticastMetaOffset>\n"
      << "        <MulticastDataOffset>1</MulticastDataOffset>\n"
      << "        <UnicastMetaOffset>0</UnicastMetaOffset>\n"
      << "        <UnicastDataOffset>1</UnicastDataOffset>\n"
      << "      </Ports>\n";
  }
  if (!c.tag.empty()) x << "      <Tag>" << c.tag << "</Tag>\n";
  if (c.external_domain_id) {
    x << "      <ExternalDomainId>" << *c.external_domain_id << "</ExternalDomainId>\n";
  }
  x << "      <LeaseDuration>" << c.lease_duration.count() << "ms</LeaseDuration>\n"
    << "    </Discovery>\n"
    << "    <Internal>\n"
    // Why the interval is a field and not Cyclone's 100 ms everywhere: see heartbeat_interval.
    << "      <HeartbeatInterval>" << c.heartbeat_interval.count() << "ms</HeartbeatInterval>\n"
    << "      <WriterLingerDuration>" << c.writer_linger.count() << "ms</WriterLingerDuration>\n"
    << "      <Watermarks>\n"
    << "        <WhcHigh>" << c.writer_history_watermark << "B</WhcHigh>\n"
    << "        <WhcHighInit>" << c.writer_history_watermark << "B</WhcHighInit>\n"
    << "        <WhcAdaptive>false</WhcAdaptive>\n"
    << "      </Watermarks>\n"
    << "    </Internal>\n";
  if (!c.trace_file.empty())
    x << "    <Tracing>\n"
      << "      <Category>discovery</Category>\n"
      << "      <OutputFile>" << c.trace_file << "</OutputFile>\n"
      << "    </Tracing>\n";
  x << "  </Domain>\n"
    << "</CycloneDDS>\n";
  return x.str();
}

}  // namespace consensus::dds
