#pragma once
// Two agents stepped together by the in-process simulator, their RK4 stages evaluated in the
// two lanes of one register (consensus/plant/lanes.hpp; docs/scaling.md, "Two robots per
// register"): the same IEEE operations per lane as each agent's own step(), so the same bits,
// with half the arithmetic instructions and two independent dependency chains to overlap.
#include <cstdint>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/plant/lanes.hpp"

namespace consensus::method {

class AgentPair {
 public:
  /// Whether a and b can be stepped as a pair: both in continuous mode, simulated by the
  /// analytic plant of a two-joint arm, with the same gravity setting.
  static bool can_pair(const Agent& a, const Agent& b);

  /// Requires can_pair(a, b). Both agents must outlive the pair.
  AgentPair(Agent& a, Agent& b);

  /// Computes step k of both agents; neither changes until it takes it with take_step.
  void compute();
  /// Agent `which` (0: a, 1: b) takes the step compute() computed, with exactly the effects of
  /// its own step(): record, metrics, state, exceptions. Take 0, then 1. If a lane's inertia
  /// was not positive definite or an input was missing, this is the agent's own step() (which
  /// then throws what it throws alone). If taking 0 throws, b reports what it would have had
  /// it not read its inputs yet (the draws of its channels' look-ahead step are not counted).
  const AgentRecord& take_step(int which);

 private:
  using T = plant::DoublePair;
  static constexpr int kMaxState = 4 * 2 + 5;  ///< [q, v, xhat, vhat, ahat], ahat of 3 or 5

  /// take_step of `agent`, lane `which`, without the rewind.
  const AgentRecord& take(Agent& agent, int which);
  /// One RK4 stage of both agents at state x with the inputs of agent a and b: the derivative
  /// into dx and each lane's torque into tau0, tau1. Returns false if an inertia matrix (the
  /// plant's or the observer's) was not positive definite in a lane.
  bool stage(const T* x, const NeighbourInputs& in_a, const NeighbourInputs& in_b, T* dx, T& tau0,
             T& tau1);

  Agent* agents_[2];
  int size_;        ///< state size
  int parameters_;  ///< 3, or 5 in gravity
  bool gravity_;
  T true_a_[5], K_[2], Gamma_[5];
  T lambda1_, lambda2_, eigen_floor_, plant_gravity_, model_gravity_, h_;
  plant::LaneMask sliding_corrected_;
  double alpha_[2], sign_slope_[2];
  SignFunction sign_[2];
  // compute()'s RK4 state and stage derivatives (members: zero beyond the state's size).
  T x_[kMaxState] = {}, k1_[kMaxState] = {}, k2_[kMaxState] = {}, k3_[kMaxState] = {},
    k4_[kMaxState] = {}, at_[kMaxState] = {};
  // compute()'s results: the new state, the record's torque and the floor's count per lane.
  bool loaded_ = false;                        ///< both agents' inputs of step k are loaded
  bool computed_ = false;                      ///< and their step computed
  std::vector<EdgeChannel::Counts> b_counts_;  ///< b's channels before its inputs were loaded
  T x_next_[kMaxState];
  double tau_[2][2];
  std::int64_t floors_[2] = {0, 0};
};

}  // namespace consensus::method
