#include "consensus/dds/wire.hpp"

#include <cmath>
#include <limits>
#include <optional>
#include <utility>

#include "consensus/dds/sample_stream.hpp"

namespace consensus::dds::wire {

namespace {

std::string robot_text(std::int32_t robot) { return "robot " + std::to_string(robot); }

// "NaN" or "infinite" for the first non-finite value of `n` at `data`, with its index.
std::optional<std::pair<std::size_t, const char*>> first_non_finite(const double* data,
                                                                    std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(data[i])) return std::pair{i, std::isnan(data[i]) ? "NaN" : "infinite"};
  return std::nullopt;
}

// step + offset as text; a forged step near 2^63 must not overflow (undefined behaviour).
std::string step_text(std::int64_t step, std::size_t offset) {
  std::int64_t sum = 0;
  if (offset > std::size_t(std::numeric_limits<std::int64_t>::max()) ||
      __builtin_add_overflow(step, std::int64_t(offset), &sum))
    return std::to_string(step) + " + " + std::to_string(offset);
  return std::to_string(sum);
}

void check_run(std::uint64_t got, std::uint64_t expected, const std::string& where) {
  if (got != expected)
    throw Malformed(where + ": run id " + std::to_string(got) + ", this run is " +
                    std::to_string(expected));
}

}  // namespace

void check_agent_sample(const AgentSample& m, std::size_t dof) {
  const std::string where = "malformed sample message from robot " + std::to_string(m.robot) +
                            " at step " + std::to_string(m.step);
  if (m.count < 1) throw Malformed(where + ": count " + std::to_string(m.count) + " (at least 1)");
  // 64 bits: count < 2^31 and dof is small, the product cannot wrap (in 32 bits it could, and
  // a wrapped length would let q[count * dof] read far beyond the message).
  const std::uint64_t expected = std::uint64_t(std::uint32_t(m.count)) * std::uint64_t(dof);
  struct Field {
    const dds_sequence_double* values;
    const char* name;
    const char* meaning;
  };
  const Field fields[] = {{&m.q, "q", "positions (q)"},
                          {&m.vhat, "vhat", "velocity estimates (vhat)"},
                          {&m.qdot_r, "qdot_r", "reference velocities (qdot_r)"}};
  for (const auto& [field, name, meaning] : fields)
    if (std::uint64_t(field->_length) != expected || (expected > 0 && field->_buffer == nullptr))
      throw Malformed(where + ": " + name + " holds " + std::to_string(field->_length) +
                      " values, not count " + std::to_string(m.count) + " x dof " +
                      std::to_string(dof) + " = " + std::to_string(expected));
  for (const auto& [field, name, meaning] : fields)
    if (const auto bad = first_non_finite(field->_buffer, field->_length))
      throw Malformed(robot_text(m.robot) + " sent " + bad->second + " " + meaning + " at step " +
                      step_text(m.step, bad->first / (dof ? dof : 1)));
}

void check_protocol(std::int32_t robot, std::uint32_t version, const std::string& self) {
  if (version != kProtocolVersion)
    throw Malformed(robot_text(robot) + " speaks protocol " + std::to_string(version) + ", " +
                    self + " " + std::to_string(kProtocolVersion));
}

// The form here; the stream (sender, order, horizon) by the one rule of sample_stream.hpp.
void check_agent_sample(const AgentSample& m, const SampleExpectation& e) {
  const std::string where = "malformed sample message from robot " + std::to_string(m.robot) +
                            " at step " + std::to_string(m.step);
  check_protocol(m.robot, m.protocol_version, "this agent");
  check_run(m.run_id, e.run_id, where);
  check_agent_sample(m, e.dof);
  const std::string broken =
      stream_break(m.robot, m.step, m.count, StreamPosition{e.robot, e.next_step, e.last_step});
  if (!broken.empty()) throw Malformed(broken);
}

void check_hello(const Hello& h, std::uint64_t run_id, std::size_t dof) {
  const std::string where = "malformed hello from " + robot_text(h.robot);
  check_run(h.run_id, run_id, where);
  check_protocol(h.robot, h.protocol_version, "this process");
  if (h.dof < 0 || std::size_t(h.dof) != dof)
    throw Malformed(where + ": dof " + std::to_string(h.dof) + ", the scenario has " +
                    std::to_string(dof));
  if (!h.scenario_hash) throw Malformed(where + ": no scenario hash");
}

void check_grant(const Grant& g, std::uint64_t run_id, std::int64_t last_step) {
  const std::string where = "malformed grant";
  check_run(g.run_id, run_id, where);
  if (g.until_step < 0 || g.until_step > last_step)
    throw Malformed(where + ": until step " + std::to_string(g.until_step) + ", outside 0.." +
                    std::to_string(last_step));
  if (g.start_ns < 0)
    throw Malformed(where + ": negative start instant " + std::to_string(g.start_ns));
}

void check_progress(const Progress& p, std::uint64_t run_id, std::size_t dof,
                    std::int64_t last_step) {
  const std::string where = "malformed progress report from " + robot_text(p.robot);
  check_run(p.run_id, run_id, where);
  if (p.status != kProgressRunning && p.status != kProgressDone && p.status != kProgressFailed)
    throw Malformed(where + ": status " + std::to_string(p.status));
  if (p.completed_step < 0 || p.completed_step > last_step)
    throw Malformed(where + ": completed step " + std::to_string(p.completed_step) +
                    ", outside 0.." + std::to_string(last_step));
  if (p.q._length != 0 && (std::uint64_t(p.q._length) != dof || p.q._buffer == nullptr))
    throw Malformed(where + ": " + std::to_string(p.q._length) + " positions, dof " +
                    std::to_string(dof));
  if (first_non_finite(p.q._buffer, p.q._length))
    throw Malformed(where + ": non-finite positions at step " + std::to_string(p.completed_step));
  if (!p.message) throw Malformed(where + ": no message");
}

void check_stop(const Stop& s, std::uint64_t run_id) {
  const std::string where = "malformed stop";
  check_run(s.run_id, run_id, where);
  if (s.reason != kStopHorizon && s.reason != kStopFailure && s.reason != kStopInterrupted)
    throw Malformed(where + ": reason " + std::to_string(s.reason));
  if (!s.reason_text) throw Malformed(where + ": no reason text");
}

std::string quoted(const char* text, std::size_t max_chars) {
  if (!text) return "(none)";
  static const char digits[] = "0123456789abcdef";
  std::string out = "\"";
  std::size_t i = 0;
  for (; text[i] && i < max_chars; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    switch (c) {
      case '\\':
        out += "\\\\";
        break;
      case '"':
        out += "\\\"";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (c < 0x20 || c >= 0x7f) {
          out += "\\x";
          out += digits[c >> 4];
          out += digits[c & 15];
        } else {
          out += char(c);
        }
    }
  }
  out += '"';
  if (text[i]) out += "...";
  return out;
}

}  // namespace consensus::dds::wire
