#pragma once
// What every process of a distributed run shares that needs no DDS: messages, stop signals,
// scenario loading, the run's discovery tag. The launcher uses only this (and the config
// generator), so it does not load the DDS library at all.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

#include "consensus/scenario/scenario.hpp"

namespace consensus::run {

/// Discovery tag of a run: "consensus-<run id in hex>".
std::string run_tag(std::uint64_t run_id);

/// "1.5 s": a duration for messages.
std::string seconds_text(std::chrono::milliseconds duration);

/// Writes `line` and a newline to stderr in one write(2), so that the lines of processes
/// sharing the launcher's terminal never interleave mid-line.
void log_line(const std::string& line);

/// With CONSENSUS_TRACE set, logs "trace: <event> at <steady-clock seconds>" (`at`, default
/// now): the processes of a run share the steady clock, so their lines order a run's events.
void trace(const std::string& event,
           std::chrono::steady_clock::time_point at = std::chrono::steady_clock::now());

/// Loads a scenario for `program` ("consensus-agent", ...); on error logs
/// "program: file:line:column: field: problem" and returns nothing.
std::optional<scenario::Scenario> load_scenario_or_log(
    const std::string& file, const std::string& program,
    std::int64_t max_steps = scenario::kDefaultMaxSteps);

/// SIGINT/SIGTERM set this flag (installed by install_stop_signals); loops poll it.
extern std::atomic<bool> stop_requested;
/// Also ignores SIGXFSZ, so that a file over the size limit fails with EFBIG and a message.
void install_stop_signals();

/// A lockstep agent is throughput work, not latency work: asks for SCHED_BATCH (no privilege
/// needed, not a real-time class) for the calling thread and the threads it creates from now
/// on, so Cyclone's threads inherit it. A woken batch thread does not preempt the running one:
/// a sender finishes its step and its writes before a receiver runs, instead of being switched
/// out after each datagram (64 robots: 30 % fewer context switches, 15 % less CPU,
/// docs/scaling.md). False if the kernel refused; the run is then merely slower.
bool use_batch_scheduling();

/// Freed heap memory up to this much stays with the process (M_TRIM_THRESHOLD).
inline constexpr int kKeptFreeMemory = 256 << 20;
/// Allocations up to this size come from the heap, not from their own mmap (M_MMAP_THRESHOLD).
inline constexpr int kLargestHeapAllocation = 16 << 20;

/// Keeps freed memory in the process instead of giving it back to the kernel at once. glibc
/// trims the heap whenever more than 128 kB is free at its top, and Cyclone's receive thread
/// frees and allocates buffers at each burst: every trim is a brk(2) that unmaps pages (a TLB
/// shootdown, an inter-processor interrupt, which traps to the hypervisor on this kind of VM)
/// and every regrowth page-faults them back in: 5-7 % of the CPU in a profile of paper case 2,
/// and secure runs, whose crypto plugin allocates per message, used 15 % less CPU with this
/// (docs/security.md). Real-time code does the same for determinism: no page fault in a cycle.
void keep_freed_memory();

/// For a process started by consensus-launch with --parent-pid `parent` (> 0): asks for
/// SIGTERM when the launcher dies (prctl PR_SET_PDEATHSIG), so that no process of a run
/// outlives it. False if the launcher is already gone; true for parent <= 0 (started by hand).
bool follow_parent(long parent);
/// False once the launcher given as --parent-pid `parent` (> 0) has died.
bool parent_alive(long parent);

}  // namespace consensus::run
