#include "consensus/method/agent_pair.hpp"

#include <stdexcept>

#include "consensus/plant/analytic_plant.hpp"
#include "consensus/plant/two_joint_lanes.hpp"

namespace consensus::method {

using plant::DoublePair;
using plant::LaneMask;
using plant::make_pair;

namespace {

const plant::AnalyticPlant* analytic_plant(const plant::ContinuousPlant* plant) {
  return dynamic_cast<const plant::AnalyticPlant*>(plant);
}

// weighted_disagreement (controller.cpp) for one two-joint robot:
// out = -alpha sum_j w_ij (own - others_j), in column order.
void disagreement(double alpha, double own0, double own1, const Eigen::VectorXd& weights,
                  const Eigen::MatrixXd& others, double& out0, double& out1) {
  out0 = 0.0;
  out1 = 0.0;
  const double* other = others.data();
  for (Eigen::Index j = 0; j < weights.size(); ++j, other += 2) {
    const double scale = alpha * weights[j];
    out0 = out0 - scale * (own0 - other[0]);
    out1 = out1 - scale * (own1 - other[1]);
  }
}

LaneMask lane_mask(bool first, bool second) { return LaneMask{first ? -1 : 0, second ? -1 : 0}; }

}  // namespace

bool AgentPair::can_pair(const Agent& a, const Agent& b) {
  bool gravity[2];
  const Agent* agents[2] = {&a, &b};
  for (int l = 0; l < 2; ++l) {
    const Agent& agent = *agents[l];
    if (agent.sampled() || agent.hold_late_ || agent.dof_ != 2) return false;
    const plant::AnalyticPlant* plant = analytic_plant(std::get<Agent::Plant>(agent.plant_).get());
    const plant::PlanarArmModel& model = agent.controller_.model();
    if (!plant || plant->dof() != 2 || model.dof() != 2 ||
        plant->model().has_gravity() != model.has_gravity())
      return false;
    gravity[l] = model.has_gravity();
  }
  return gravity[0] == gravity[1] && a.x_.size() == b.x_.size();
}

AgentPair::AgentPair(Agent& a, Agent& b) : agents_{&a, &b} {
  if (!can_pair(a, b))
    throw std::invalid_argument("robots " + std::to_string(a.id()) + " and " +
                                std::to_string(b.id()) + " cannot be stepped as a pair");
  size_ = int(a.x_.size());
  parameters_ = a.num_parameters_;
  gravity_ = a.controller_.model().has_gravity();
  // Each constant of the two robots as one lane pair (a parameter beyond the count: 0).
  const auto both = [&](const auto& of) { return make_pair(of(a), of(b)); };
  const auto plant_of = [](const Agent& agent) -> const plant::AnalyticPlant& {
    return *analytic_plant(std::get<Agent::Plant>(agent.plant_).get());
  };
  for (int c = 0; c < 5; ++c) {
    const bool used = c < parameters_;
    true_a_[c] =
        both([&](const Agent& agent) { return used ? plant_of(agent).parameters()[c] : 0.0; });
    Gamma_[c] =
        both([&](const Agent& agent) { return used ? agent.controller_.gains().Gamma[c] : 0.0; });
  }
  for (int j = 0; j < 2; ++j)
    K_[j] = both([&](const Agent& agent) { return agent.controller_.gains().K[j]; });
  lambda1_ = both([](const Agent& agent) { return agent.controller_.gains().lambda1; });
  lambda2_ = both([](const Agent& agent) { return agent.controller_.gains().lambda2; });
  eigen_floor_ = both([](const Agent& agent) { return agent.controller_.gains().eigen_floor; });
  plant_gravity_ = both([&](const Agent& agent) { return plant_of(agent).model().gravity(); });
  model_gravity_ = both([](const Agent& agent) { return agent.controller_.model().gravity(); });
  h_ = both([](const Agent& agent) { return agent.h_; });
  for (int l = 0; l < 2; ++l) {
    const ControllerGains& gains = agents_[l]->controller_.gains();
    alpha_[l] = gains.alpha;
    sign_slope_[l] = gains.sign_slope;
    sign_[l] = gains.sign;
  }
  sliding_corrected_ = lane_mask(a.controller_.gains().update_law == UpdateLaw::SlidingCorrected,
                                 b.controller_.gains().update_law == UpdateLaw::SlidingCorrected);
}

bool AgentPair::stage(const T* x, const NeighbourInputs& in_a, const NeighbourInputs& in_b, T* dx,
                      T& tau0, T& tau1) {
  // The state [q, v, xhat, vhat, ahat] of both robots, lane by lane; Agent::derivative, the
  // analytic plant's stage and ObserverController's evaluate for two joints, in their order.
  const T q0 = x[0], q1 = x[1], v0 = x[2], v1 = x[3], xhat0 = x[4], xhat1 = x[5], vhat0 = x[6],
          vhat1 = x[7];
  const T* ahat = x + 8;
  // The trigonometry at q (the plant's and the observer's) and the plant's factorised inertia.
  const plant::TwoJointTrig<T> trig = plant::two_joint_configuration(q0, q1, gravity_);
  plant::TwoJointMatrix<T> H = plant::two_joint_inertia(true_a_, trig);
  const LaneMask plant_positive = plant::two_joint_factor(H);

  // The observer's estimated inertia, floored (docs/method.md §5.1) and factorised.
  plant::TwoJointMatrix<T> H_hat = plant::two_joint_inertia(ahat, trig);
  const T mean = 0.5 * (H_hat.m00 + H_hat.m11), half_diff = 0.5 * (H_hat.m00 - H_hat.m11);
  const T radius = plant::lane_sqrt(half_diff * half_diff + H_hat.m01 * H_hat.m01);
  const T lowest = mean - radius;
  const LaneMask floor_active = lowest < eigen_floor_;
  const T shift = eigen_floor_ - lowest;
  H_hat.m00 = plant::select(floor_active, H_hat.m00 + shift, H_hat.m00);
  H_hat.m11 = plant::select(floor_active, H_hat.m11 + shift, H_hat.m11);
  const LaneMask observer_positive = plant::two_joint_factor(H_hat);
  for (int l = 0; l < 2; ++l) floors_[l] += plant::lane(floor_active, l);

  // (31) and (33): the reference velocity and its estimated derivative, robot by robot (their
  // in-degrees differ).
  double qdot_r[2][2], qddot_r[2][2];
  const NeighbourInputs* inputs[2] = {&in_a, &in_b};
  for (int l = 0; l < 2; ++l) {
    const NeighbourInputs& in = *inputs[l];
    disagreement(alpha_[l], q0[l], q1[l], in.weights, in.q, qdot_r[l][0], qdot_r[l][1]);
    disagreement(alpha_[l], vhat0[l], vhat1[l], in.weights, in.vhat, qddot_r[l][0], qddot_r[l][1]);
  }
  const T qdot_r0 = make_pair(qdot_r[0][0], qdot_r[1][0]),
          qdot_r1 = make_pair(qdot_r[0][1], qdot_r[1][1]);
  const T qddot_r0 = make_pair(qddot_r[0][0], qddot_r[1][0]),
          qddot_r1 = make_pair(qddot_r[0][1], qddot_r[1][1]);

  // (9), (8): the sliding terms, s_hat, s_update and the observer's dxhat (12).
  const T error0 = xhat0 - q0, error1 = xhat1 - q1;
  const T sign0 = make_pair(sign_function(sign_[0], sign_slope_[0], error0[0]),
                            sign_function(sign_[1], sign_slope_[1], error0[1]));
  const T sign1 = make_pair(sign_function(sign_[0], sign_slope_[0], error1[0]),
                            sign_function(sign_[1], sign_slope_[1], error1[1]));
  const T s_hat0 = vhat0 - qdot_r0, s_hat1 = vhat1 - qdot_r1;
  const T s_update0 = plant::select(sliding_corrected_, s_hat0 - lambda1_ * sign0, s_hat0);
  const T s_update1 = plant::select(sliding_corrected_, s_hat1 - lambda1_ * sign1, s_hat1);
  dx[4] = vhat0 - lambda1_ * sign0;
  dx[5] = vhat1 - lambda1_ * sign1;

  // (13) the regressor, (14) tau = Y ahat - K s_hat, (15) the update law.
  T Y[5][2];
  plant::two_joint_regressor(trig, gravity_, model_gravity_, vhat0, vhat1, qdot_r0, qdot_r1,
                             qddot_r0, qddot_r1, Y);
  tau0 = T{} + 0.0;
  tau1 = T{} + 0.0;
  for (int c = 0; c < parameters_; ++c) {
    tau0 = tau0 + Y[c][0] * ahat[c];
    tau1 = tau1 + Y[c][1] * ahat[c];
  }
  tau0 = tau0 - K_[0] * s_hat0;
  tau1 = tau1 - K_[1] * s_hat1;
  for (int c = 0; c < parameters_; ++c)
    dx[8 + c] = -Gamma_[c] * ((0.0 + Y[c][0] * s_update0) + Y[c][1] * s_update1);

  // (12) the observer, tau-form: dvhat = Hs^{-1}(tau - C(q, vhat) vhat - g) - Lambda2 sgn.
  T coriolis0, coriolis1, gravity0, gravity1, dvhat0, dvhat1;
  plant::two_joint_coriolis(ahat, trig, vhat0, vhat1, vhat0, vhat1, coriolis0, coriolis1);
  plant::two_joint_gravity(ahat, trig, gravity_, model_gravity_, gravity0, gravity1);
  plant::two_joint_solve(H_hat, (tau0 - coriolis0) - gravity0, (tau1 - coriolis1) - gravity1,
                         dvhat0, dvhat1);
  dx[6] = dvhat0 - lambda2_ * sign0;
  dx[7] = dvhat1 - lambda2_ * sign1;

  // The plant under tau: H qdd = tau - C(q, v) v - g; and dq = v.
  T bias0, bias1, pull0, pull1;
  plant::two_joint_coriolis(true_a_, trig, v0, v1, v0, v1, bias0, bias1);
  plant::two_joint_gravity(true_a_, trig, gravity_, plant_gravity_, pull0, pull1);
  plant::two_joint_solve(H, (tau0 - bias0) - pull0, (tau1 - bias1) - pull1, dx[2], dx[3]);
  dx[0] = v0;
  dx[1] = v1;
  return plant::all_lanes(plant_positive & observer_positive);
}

void AgentPair::compute() {
  loaded_ = computed_ = false;
  Agent& a = *agents_[0];
  Agent& b = *agents_[1];
  if (!a.ready() || !b.ready()) return;  // each agent's step() names what is missing
  a.load_step_inputs();
  b_counts_.clear();
  for (const EdgeChannel& channel : b.channels_) b_counts_.push_back(channel.counts());
  b.load_step_inputs();
  loaded_ = true;
  T *x = x_, *k1 = k1_, *k2 = k2_, *k3 = k3_, *k4 = k4_, *at = at_;
  for (int i = 0; i < size_; ++i) x[i] = make_pair(a.x_[i], b.x_[i]);
  floors_[0] = floors_[1] = 0;
  // Agent::rk4_stages over both states at once: the same elementwise operations.
  T tau0, tau1, unused0, unused1;
  if (!stage(x, a.in_start_, b.in_start_, k1, tau0, tau1)) return;
  const T dt = h_, half = 0.5 * dt, sixth = dt / 6.0;
  for (int i = 0; i < size_; ++i) at[i] = x[i] + half * k1[i];
  if (!stage(at, a.in_middle_, b.in_middle_, k2, unused0, unused1)) return;
  for (int i = 0; i < size_; ++i) at[i] = x[i] + half * k2[i];
  if (!stage(at, a.in_middle_, b.in_middle_, k3, unused0, unused1)) return;
  for (int i = 0; i < size_; ++i) at[i] = x[i] + dt * k3[i];
  if (!stage(at, a.in_end_, b.in_end_, k4, unused0, unused1)) return;
  for (int i = 0; i < size_; ++i)
    x_next_[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  for (int l = 0; l < 2; ++l) {
    tau_[l][0] = tau0[l];
    tau_[l][1] = tau1[l];
  }
  computed_ = true;
}

const AgentRecord& AgentPair::take_step(int which) {
  if (which != 0) return take(*agents_[1], 1);
  try {
    return take(*agents_[0], 0);
  } catch (...) {
    // The run ends at a's step: b's channels were asked one step further than a lone b's.
    if (loaded_)
      for (std::size_t j = 0; j < b_counts_.size(); ++j)
        agents_[1]->channels_[j].rewind_counts(b_counts_[j]);
    throw;
  }
}

const AgentRecord& AgentPair::take(Agent& agent, int which) {
  if (!computed_) return loaded_ ? agent.step_from_loaded_inputs() : agent.step();
  // Agent::step's effects in its order: usage, the record of t_k (with stage 1's torque), the
  // floor's count, the new state, then the step's end (retraction, finiteness).
  agent.count_usage();
  agent.out_.tau[0] = tau_[which][0];
  agent.out_.tau[1] = tau_[which][1];
  agent.make_record(agent.out_);
  agent.metrics_.floor_activations += floors_[which];
  for (int i = 0; i < size_; ++i) agent.x_[i] = x_next_[i][which];
  agent.finish_step();
  return agent.record_;
}

}  // namespace consensus::method
