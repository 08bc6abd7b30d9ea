#include "consensus/realtime/realtime.hpp"

#include <fcntl.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>

namespace consensus::realtime {

std::int64_t monotonic_ns() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return std::int64_t(now.tv_sec) * 1000000000 + now.tv_nsec;
}

std::int64_t ReferenceTime::now_ns() const { return to_reference(monotonic_ns()); }

void sleep_until_ns(std::int64_t deadline_ns, const volatile int* stop) {
  timespec when{};
  when.tv_sec = time_t(deadline_ns / 1000000000);
  when.tv_nsec = long(deadline_ns % 1000000000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &when, nullptr) == EINTR)
    if (stop && *stop) return;
}

void Distribution::add(std::int64_t ns) {
  values_.push_back(ns);
  max_ = std::max(max_, ns);
}

std::int64_t Distribution::quantile(double q) const {
  if (values_.empty()) return 0;
  std::vector<std::int64_t> sorted = values_;
  const std::size_t rank =
      std::min(sorted.size() - 1, std::size_t(q * double(sorted.size() - 1) + 0.5));
  std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(rank), sorted.end());
  return sorted[rank];
}

LoopStats::LoopStats(std::int64_t period_ns, std::size_t expected_cycles) : period_ns_(period_ns) {
  jitter_.reserve(expected_cycles);
  wake_latency_.reserve(expected_cycles);
}

void LoopStats::cycle(std::int64_t start_ns, std::int64_t wake_ns, std::int64_t done_ns) {
  ++cycles_;
  if (done_ns > start_ns + period_ns_) ++misses_;
  wake_latency_.add(std::max<std::int64_t>(0, wake_ns - start_ns));
  if (previous_wake_ >= 0) jitter_.add(std::llabs(wake_ns - previous_wake_ - period_ns_));
  previous_wake_ = wake_ns;
}

std::string HostGrant::summary() const {
  std::string text = fifo ? "SCHED_FIFO" : "normal priority";
  text += locked ? ", memory locked" : ", memory not locked";
  if (pinned) text += ", pinned to a CPU";
  if (idle_limited)
    text += ", idle exit latency <= " + std::to_string(idle_exit_latency_us) + " us (" +
            (cpuidle_driver == "none" ? "no cpuidle driver: not enforced here" : cpuidle_driver) +
            ")";
  return text;
}

namespace {

// With a finite RLIMIT_MEMLOCK, MCL_FUTURE would make later allocations (Cyclone's, the CSV's)
// fail once the limit is reached: memory is locked only where it cannot run out. "" = allowed.
std::string memlock_refusal() {
  rlimit limit{};
  getrlimit(RLIMIT_MEMLOCK, &limit);
  if (geteuid() == 0 || limit.rlim_cur == RLIM_INFINITY) return "";
  return "mlockall not permitted (memlock limit " + std::to_string(limit.rlim_cur / 1024) +
         " kB, see ulimit -l)";
}

constexpr const char* kIdleLatencyDevice = "/dev/cpu_dma_latency";

// The PM QoS request lasts while its file is open, so the descriptor is kept to the process's
// end: an agent's loop needs it for as long as it runs.
int idle_limit_fd = -1;

std::string cpuidle_driver() {
  std::ifstream in("/sys/devices/system/cpu/cpuidle/current_driver");
  std::string name;
  if (!(in >> name)) return "none";
  return name;
}

void grant_idle_limit(HostGrant& grant, int limit_us) {
  grant.idle_limited = true;
  grant.idle_exit_latency_us = limit_us;
  grant.cpuidle_driver = cpuidle_driver();
}

std::string idle_limit_refusal() {
  return std::string("idle-state limit (") + kIdleLatencyDevice + ") not permitted (" +
         std::strerror(errno) + ")";
}

}  // namespace

HostGrant apply_host_settings(const HostRequest& request) {
  HostGrant grant;
  auto refused = [&](const std::string& what) {
    grant.refused.push_back(what + " not permitted (" + std::strerror(errno) + ")");
  };
  if (request.fifo) {
    sched_param param{};
    param.sched_priority = std::clamp(request.priority, 1, 99);
    if (sched_setscheduler(0, SCHED_FIFO, &param) == 0)
      grant.fifo = true;
    else
      refused("SCHED_FIFO " + std::to_string(param.sched_priority));
  }
  if (request.lock_memory) {
    if (std::string why = memlock_refusal(); !why.empty())
      grant.refused.push_back(why);
    else if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0)
      grant.locked = true;
    else
      refused("mlockall");
  }
  if (request.cpu >= CPU_SETSIZE) {
    errno = EINVAL;
    refused("affinity to CPU " + std::to_string(request.cpu));
  } else if (request.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(request.cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) == 0)
      grant.pinned = true;
    else
      refused("affinity to CPU " + std::to_string(request.cpu));
  }
  if (request.idle_exit_latency_us >= 0) {
    if (idle_limit_fd < 0) idle_limit_fd = open(kIdleLatencyDevice, O_WRONLY | O_CLOEXEC);
    const std::int32_t limit = request.idle_exit_latency_us;  // the device takes a binary s32
    if (idle_limit_fd >= 0 && write(idle_limit_fd, &limit, sizeof limit) == sizeof limit)
      grant_idle_limit(grant, limit);
    else
      grant.refused.push_back(idle_limit_refusal());
  }
  return grant;
}

HostGrant probe_host_settings(const HostRequest& request) {
  HostRequest probe = request;
  probe.lock_memory = false;        // mlockall cannot be undone cheaply: judged from the limits
  probe.idle_exit_latency_us = -1;  // a held limit would stay: judged from the device's access
  HostGrant grant = apply_host_settings(probe);
  if (request.idle_exit_latency_us >= 0) {
    if (const int fd = open(kIdleLatencyDevice, O_WRONLY | O_CLOEXEC); fd >= 0) {
      close(fd);  // no value written: no request was made
      grant_idle_limit(grant, request.idle_exit_latency_us);
    } else {
      grant.refused.push_back(idle_limit_refusal());
    }
  }
  if (grant.fifo) {
    sched_param param{};
    sched_setscheduler(0, SCHED_OTHER, &param);
  }
  if (request.lock_memory) {
    if (std::string why = memlock_refusal(); !why.empty())
      grant.refused.push_back(why);
    else
      grant.locked = true;
  }
  return grant;
}

}  // namespace consensus::realtime
