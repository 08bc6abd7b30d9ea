#pragma once
// Lockstep: the agent steps by step index as far as the clock's grant and its in-neighbours'
// samples allow, batching what it sends per out-edge. Results depend on neither timing nor
// layout: every step waits for exactly the samples the method reads (docs/method.md).
//
// Threads: the transport's events run where they arrive (DDS: the receive thread) and step
// the agent as far as inputs and grant allow, publishing as they go; the main thread (run())
// handles the stop, heartbeats and timeouts, and catches up on anything left over. One mutex
// guards the agent and everything it writes. Waking a thread blocked in a wait for every
// sample cost more than the step itself on a busy 2-core host.
#include "consensus/process/agent_run.hpp"

namespace consensus::process {

class Stepper final : public AgentRun {
 public:
  /// Robot `robot` of `scenario` as `agent` (its link robot `link`, or null); out-edge i
  /// batches sample_batches(scenario)'s size of that edge.
  Stepper(const scenario::Scenario& scenario, int robot, method::Agent& agent,
          plant::LinkRobot* link, Transport& transport, const RunSettings& settings);

  /// Why no step is possible now ("no progress for 2 s at step 40: waiting for sample 12 of
  /// robot 3 (newest 10)"), for the stall timeout's message (the failure adds this robot).
  std::string stall_reason() const;

 private:
  void compute() override;
  void on_samples(std::size_t in_edge) noexcept override;
  void on_grants() noexcept override;
  /// Takes what arrived (one in-edge, or the grants: in_edge < 0) and advances. Callers hold
  /// mutex_.
  void on_input(std::ptrdiff_t in_edge) noexcept;
  void take_samples(std::size_t in_edge);
  /// Steps while inputs and grant allow. Callers hold mutex_.
  void advance();

  std::int64_t report_every_ = 1;
};

}  // namespace consensus::process
