#include "consensus/method/agent.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "consensus/method/robot_backends.hpp"

namespace consensus::method {

Agent::Agent(const RobotSetup& setup) : Agent(setup, make_simulated_plant(setup)) {}

Agent::Agent(const RobotSetup& setup, std::unique_ptr<plant::ContinuousPlant> plant)
    : Agent(std::variant<Plant, Robot>(std::move(plant)), setup) {
  plant::ContinuousPlant* continuous = std::get<Plant>(plant_).get();
  if (!continuous || continuous->dof() != dof_)
    throw std::invalid_argument("Agent " + std::to_string(id_) +
                                ": plant does not match the robot");
  // Plant and observer evaluate the same q at every RK4 stage: one trigonometry for both, if
  // the plant offers its own (docs/architecture.md, "One configuration per RK4 stage").
  controller_.share_configuration(continuous->arm_configuration());
}

Agent::Agent(std::variant<Plant, Robot> plant, const RobotSetup& setup)
    : id_(setup.id),
      dof_(setup.dof()),
      num_parameters_(setup.num_parameters()),
      h_(setup.step),
      plant_(std::move(plant)),
      observer_substeps_(std::max(1, setup.control.observer_substeps)),
      controller_(setup.model, setup.gains),
      feasible_set_(setup.model, setup.retraction.lambda_lo, setup.retraction.lambda_hi),
      retraction_(setup.retraction),
      out_(setup.model),
      out_start_(setup.model) {
  for (const InEdge& edge : setup.in_edges) {
    if (!senders_.empty() && edge.from <= senders_.back())  // receive() searches them
      throw std::invalid_argument("robot " + std::to_string(id_) +
                                  ": in-edges must be in ascending sender order without repeats");
    senders_.push_back(edge.from);
    queues_.emplace_back(edge.from, dof_, edge.delay_steps);
    channels_.emplace_back(edge.network, edge.network_seed, edge.from, id_, edge.delay_steps, h_);
    network_model_ = network_model_ || !channels_.back().constant();
    usage_.emplace_back();
    usage_.back().from = edge.from;
  }
  const int m = int(senders_.size());
  late_.assign(std::size_t(m), 0);
  used_now_.assign(std::size_t(m), 0);
  due_lost_now_.assign(std::size_t(m), 0);
  in_start_ = in_middle_ = in_end_ = NeighbourInputs(dof_, m);
  for (int j = 0; j < m; ++j)
    in_start_.weights[j] = in_middle_.weights[j] = in_end_.weights[j] = setup.in_edges[j].weight;

  const int n = dof_;
  x_.resize(4 * n + num_parameters_);
  x_ << setup.q0, setup.v0, setup.xhat0, setup.vhat0, setup.ahat0;
  if (retract_parameters(feasible_set_, retraction_, x_.tail(num_parameters_)))
    ++metrics_.retractions;  // an initial estimate outside P is moved in at t = 0
  k1_ = k2_ = k3_ = k4_ = stage_x_ = Eigen::VectorXd::Zero(x_.size());
  record_.q = record_.qdot = record_.vhat = record_.tau = velocity_error_ =
      Eigen::VectorXd::Zero(n);
  record_.ahat = Eigen::VectorXd::Zero(num_parameters_);
}

Agent::Agent(const RobotSetup& setup, std::unique_ptr<plant::RobotInterface> robot)
    : Agent(std::variant<Plant, Robot>(std::move(robot)), setup) {
  plant::RobotInterface* arm = this->robot();
  if (!arm || arm->dof() != dof_)
    throw std::invalid_argument("robot " + std::to_string(id_) +
                                ": the robot interface does not match the robot");
  plant::RobotStatus status = arm->configure(h_);
  if (status.ok()) status = arm->activate();
  if (!status.ok()) throw robot_failure(status.message);
  measure();
}

plant::RobotInterface* Agent::robot() const {
  const Robot* robot = std::get_if<Robot>(&plant_);
  return robot ? robot->get() : nullptr;
}

RobotFailure Agent::robot_failure(const std::string& message) const {
  return RobotFailure(id_, robot()->describe(), message);
}

Agent::~Agent() {
  if (plant::RobotInterface* arm = robot())
    arm->deactivate();  // a real arm must not keep the last torque
}

void Agent::measure() {
  const plant::RobotStatus status = robot()->read(measurement_);
  if (!status.ok()) throw robot_failure(status.message);
  if (measurement_.sequence != k_)
    throw robot_failure("measured step " + std::to_string(measurement_.sequence) +
                        " where the controller is at step " + std::to_string(k_));
  x_.segment(0, dof_) = measurement_.q;
  // The robot's own velocity, for the CSV and metrics only: the controller never reads it.
  x_.segment(dof_, dof_) =
      measurement_.v.size() == dof_ ? measurement_.v : Eigen::VectorXd::Zero(dof_);
}

const DelayQueue& Agent::queue(int sender) const {
  for (std::size_t j = 0; j < senders_.size(); ++j)
    if (senders_[j] == sender) return queues_[j];
  throw std::out_of_range("robot " + std::to_string(id_) + " does not receive from robot " +
                          std::to_string(sender));
}

Sample Agent::sample() const {
  Sample s;
  sample_into(s);
  return s;
}

void Agent::state_sample_into(Sample& s) const {
  s.robot = id_;
  s.step = k_;
  s.t = double(k_) * h_;
  s.q = x_.segment(0, dof_);  // reuses s's storage when the size already matches
  s.vhat = x_.segment(3 * dof_, dof_);
}

void Agent::sample_into(Sample& s) const {
  state_sample_into(s);
  // Monitoring value: the reference velocity at t_k with the neighbour data of the last RK4
  // stage of the step that led here (for zero-delay edges the zero-order-held sample k-1), so
  // it never depends on when neighbours' samples happen to arrive. Zero for k = 0.
  s.qdot_r.setZero(dof_);
  if (k_ > 0) reference_velocity(controller_.gains().alpha, s.q, in_end_, s.qdot_r);
}

void Agent::receive(const Sample& sample) {
  // senders_ is ascending: a binary search keeps a hub's cost per sample logarithmic in its
  // in-degree instead of linear.
  const auto found = std::lower_bound(senders_.begin(), senders_.end(), sample.robot);
  if (found != senders_.end() && *found == sample.robot)
    return queues_[std::size_t(found - senders_.begin())].push(sample);
  throw std::runtime_error("robot " + std::to_string(id_) + " got a sample from robot " +
                           std::to_string(sample.robot) + ", which is not an in-neighbour");
}

void Agent::hold_late_samples() {
  if (!sampled())
    throw std::logic_error("robot " + std::to_string(id_) +
                           ": real time needs sampled-data control (control.mode: sampled)");
  if (network_model_)
    throw std::logic_error("robot " + std::to_string(id_) +
                           ": network models (jitter, variation, loss, replay) are for lockstep "
                           "runs; a real-time run has the network it has (record it with "
                           "output.network_trace and replay it, docs/networks.md)");
  hold_late_ = true;
}

void Agent::count_usage() {
  if (k_ <= counted_step_) return;
  counted_step_ = k_;
  for (std::size_t j = 0; j < usage_.size(); ++j) usage_[j].add(k_ - used_now_[j]);
}

std::vector<EdgeUsage> Agent::edge_usage() const {
  std::vector<EdgeUsage> result = usage_;
  for (std::size_t j = 0; j < result.size(); ++j) {
    if (!channels_[j].constant() && !channels_[j].replay()) {
      result[j].samples = channels_[j].samples();
      result[j].lost = channels_[j].lost();
    } else {  // the samples due within the steps counted, none lost (a replay: none drawn)
      result[j].samples = std::max<std::int64_t>(0, counted_step_ - channels_[j].base_steps() + 1);
    }
  }
  return result;
}

bool Agent::ready() const {
  for (const DelayQueue& queue : queues_)
    if (hold_late_ ? queue.newest() < 0 : !queue.ready_for(k_)) return false;
  return true;
}

void Agent::require_ready(const char* what) const {
  for (const DelayQueue& queue : queues_)
    if (hold_late_ ? queue.newest() < 0 : !queue.ready_for(k_))
      throw std::logic_error("robot " + std::to_string(id_) + " cannot " + what + " step " +
                             std::to_string(k_) + ": sample " +
                             std::to_string(queue.newest_needed(k_)) + " of robot " +
                             std::to_string(queue.sender()) + " has not arrived");
}

void Agent::fill_inputs(Stage stage, NeighbourInputs& inputs) {
  if (hold_late_) {  // sampled mode reads the start stage only
    for (std::size_t j = 0; j < queues_.size(); ++j) {
      const bool on_time = queues_[j].lookup_held(k_, inputs.q.col(j), inputs.vhat.col(j));
      if (!on_time) ++late_[j];
      used_now_[j] = on_time ? k_ - queues_[j].delay_steps() : queues_[j].newest();
    }
    count_usage();
    return;
  }
  for (std::size_t j = 0; j < queues_.size(); ++j) {
    if (channels_[j].constant()) {
      queues_[j].lookup(k_, stage, inputs.q.col(j), inputs.vhat.col(j));
      used_now_[j] = k_ - queues_[j].delay_steps();
    } else {  // start stage only (sampled mode and the final record)
      used_now_[j] = channels_[j].used(k_);
      due_lost_now_[j] = channels_[j].due_lost();
      queues_[j].lookup_sample(used_now_[j], inputs.q.col(j), inputs.vhat.col(j));
    }
  }
  if (stage == Stage::Start) count_usage();
}

// The controller as the plant sees it during one RK4 stage: asked for the torque at the stage's
// position, it evaluates the method there and writes its own states' derivatives into the
// stage's derivative vector.
class Agent::StageTorque final : public plant::TorqueSource {
 public:
  StageTorque(Agent& agent, const double* x, const NeighbourInputs& inputs, double* dx)
      : agent_(agent), x_(x), inputs_(inputs), dx_(dx) {}
  const double* torque(const double* q) override {
    const int n = agent_.dof_;
    agent_.controller_.evaluate(q, x_ + 2 * n, x_ + 3 * n, x_ + 4 * n, inputs_, agent_.out_,
                                dx_ + 2 * n, dx_ + 3 * n, dx_ + 4 * n);
    return agent_.out_.tau.data();
  }

 private:
  Agent& agent_;
  const double* x_;
  const NeighbourInputs& inputs_;
  double* dx_;
};

void Agent::derivative(const Eigen::VectorXd& x, const NeighbourInputs& inputs,
                       Eigen::VectorXd& dx) {
  const int n = dof_;
  StageTorque torque(*this, x.data(), inputs, dx.data());
  std::get<Plant>(plant_)->stage(x.data(), x.data() + n, torque, dx.data() + n);
  copy_doubles(x.data() + n, n, dx.data());  // dq = v
  if (out_.floor_active) ++metrics_.floor_activations;
}

void Agent::make_record(const ControllerOutput& at_tk) {
  const int n = dof_;
  AgentRecord& r = record_;
  r.step = k_;
  r.t = double(k_) * h_;
  // Plain copies into the vectors sized at construction: this runs at every step.
  const double* x = x_.data();
  copy_doubles(x, n, r.q.data());
  copy_doubles(x + n, n, r.qdot.data());
  copy_doubles(x + 3 * n, n, r.vhat.data());
  copy_doubles(at_tk.tau.data(), n, r.tau.data());
  copy_doubles(x + 4 * n, num_parameters_, r.ahat.data());

  const double torque = r.tau.lpNorm<Eigen::Infinity>();
  metrics_.peak_torque = std::max(metrics_.peak_torque, torque);
  if (r.t >= 0.5)
    metrics_.peak_torque_after_settle = std::max(metrics_.peak_torque_after_settle, torque);
  velocity_error_ = r.vhat - r.qdot;
  const double error = velocity_error_.lpNorm<Eigen::Infinity>();
  metrics_.patch_ratio = std::max(metrics_.patch_ratio, error / controller_.gains().lambda1);
  if (r.t >= 1.0)
    metrics_.max_velocity_error_after_1s = std::max(metrics_.max_velocity_error_after_1s, error);
  metrics_.final_velocity = r.qdot.lpNorm<Eigen::Infinity>();
  metrics_.final_velocity_error = error;
}

void Agent::controller_derivative(const Eigen::VectorXd& x, const NeighbourInputs& inputs,
                                  Eigen::VectorXd& dx) {
  const int n = dof_;
  const double* state = x.data();
  controller_.evaluate(state, state + 2 * n, state + 3 * n, state + 4 * n, inputs, out_);
  if (out_.floor_active) ++metrics_.floor_activations;
  // Sampled mode: q is held at the measurement, v is the robot's business; the continuous
  // derivative() overwrites both with the plant's.
  double* d = dx.data();
  std::fill_n(d, 2 * n, 0.0);
  std::copy_n(out_.dxhat.data(), n, d + 2 * n);
  std::copy_n(out_.dvhat.data(), n, d + 3 * n);
  std::copy_n(out_.dahat.data(), num_parameters_, d + 4 * n);
}

const AgentRecord& Agent::sampled_step() {
  require_ready("compute");
  fill_inputs(Stage::Start, in_start_);
  controller_derivative(x_, in_start_, k1_);
  make_record(out_);
  const plant::RobotStatus status = robot()->write(out_.tau);  // tau_k, held over the period
  if (!status.ok()) throw robot_failure(status.message);

  // The controller's own states over [t_k, t_k+1): classic RK4 in substeps, its inputs held.
  const double dt = h_ / double(observer_substeps_);
  for (int s = 0; s < observer_substeps_; ++s) {
    if (s > 0) controller_derivative(x_, in_start_, k1_);
    rk4_stages<Eigen::Dynamic>([this](const Eigen::VectorXd& x, const NeighbourInputs& in,
                                      Eigen::VectorXd& dx) { controller_derivative(x, in, dx); },
                               dt, in_start_, in_start_);
  }
  in_end_ = in_start_;  // what the transmitted qdot_r of t_k+1 is computed with
  finish_step();
  return record_;
}

template <int Size, class Derivative>
void Agent::rk4_stages(const Derivative& derivative, double dt, const NeighbourInputs& middle,
                       const NeighbourInputs& end) {
  // Plain loops over the raw state: the elementwise operations Eigen's expressions
  // x + c k and x += dt/6 (k1 + 2 k2 + 2 k3 + k4) perform, without their dynamic-size set-up.
  const Eigen::Index size = Size == Eigen::Dynamic ? x_.size() : Size;
  double* x = x_.data();
  double* stage = stage_x_.data();
  const double *k1 = k1_.data(), *k2 = k2_.data(), *k3 = k3_.data(), *k4 = k4_.data();
  const double half = 0.5 * dt;
  for (Eigen::Index i = 0; i < size; ++i) stage[i] = x[i] + half * k1[i];
  derivative(stage_x_, middle, k2_);
  for (Eigen::Index i = 0; i < size; ++i) stage[i] = x[i] + half * k2[i];
  derivative(stage_x_, middle, k3_);
  for (Eigen::Index i = 0; i < size; ++i) stage[i] = x[i] + dt * k3[i];
  derivative(stage_x_, end, k4_);
  const double sixth = dt / 6.0;
  for (Eigen::Index i = 0; i < size; ++i)
    x[i] += sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

void Agent::finish_step() {
  if (retract_parameters(feasible_set_, retraction_, x_.tail(num_parameters_)))
    ++metrics_.retractions;
  ++k_;
  if (sampled()) measure();  // q_k+1: in lockstep the robot reached it with the write of step k
  if (!x_.allFinite())
    throw NumericalFailure(id_, "state became non-finite at t = " + std::to_string(time()) +
                                    " s (step " + std::to_string(k_) + ")");
  // Samples that no later step can read are released, keeping memory bounded.
  for (std::size_t j = 0; j < queues_.size(); ++j) {
    if (channels_[j].constant())
      queues_[j].release_before_step(k_);
    else  // the next step uses nothing older than this one's start sample
      queues_[j].release_before_sample(used_now_[j]);
  }
}

const AgentRecord& Agent::record() {
  require_ready("record");
  fill_inputs(Stage::Start, in_start_);
  if (sampled())
    controller_derivative(x_, in_start_, k1_);
  else
    derivative(x_, in_start_, k1_);
  make_record(out_);
  return record_;
}

void Agent::load_step_inputs() {
  for (std::size_t j = 0; j < queues_.size(); ++j) {
    const std::int64_t n = queues_[j].delay_steps();
    // Column j of each stage's inputs (dof x count, column-major).
    const std::size_t at = j * std::size_t(dof_);
    double *q_start = in_start_.q.data() + at, *vhat_start = in_start_.vhat.data() + at;
    double *q_middle = in_middle_.q.data() + at, *vhat_middle = in_middle_.vhat.data() + at;
    double *q_end = in_end_.q.data() + at, *vhat_end = in_end_.vhat.data() + at;
    if (channels_[j].constant()) {
      queues_[j].lookup_stages(k_, q_start, vhat_start, q_middle, vhat_middle, q_end, vhat_end);
      used_now_[j] = k_ - n;
      continue;
    }
    // docs/method.md §6.3: the start stage uses the newest
    // sample arrived by t_k, the end stage the newest arrived by t_k+1, the middle their mean;
    // a zero-delay edge holds its start sample over the step.
    const std::int64_t start = channels_[j].used(k_);
    due_lost_now_[j] = channels_[j].due_lost();
    const std::int64_t end = n == 0 ? start : channels_[j].used(k_ + 1);
    used_now_[j] = start;
    queues_[j].lookup_used(start, end, n == 0, q_start, vhat_start, q_middle, vhat_middle, q_end,
                           vhat_end);
  }
}

const AgentRecord& Agent::step() {
  if (sampled()) return sampled_step();
  require_ready("compute");
  load_step_inputs();
  return step_from_loaded_inputs();
}

const AgentRecord& Agent::step_from_loaded_inputs() {
  count_usage();

  // Classic RK4 over this agent's own states; tau is re-evaluated at every stage
  // (docs/method.md §6.1).
  derivative(x_, in_start_, k1_);
  make_record(out_);
  const auto stage = [this](const Eigen::VectorXd& x, const NeighbourInputs& in,
                            Eigen::VectorXd& dx) { derivative(x, in, dx); };
  // Two-joint arms, without and with gravity: the state's size is a constant of the loops.
  switch (x_.size()) {
    case 4 * 2 + 3:
      rk4_stages<4 * 2 + 3>(stage, h_, in_middle_, in_end_);
      break;
    case 4 * 2 + 5:
      rk4_stages<4 * 2 + 5>(stage, h_, in_middle_, in_end_);
      break;
    default:
      rk4_stages<Eigen::Dynamic>(stage, h_, in_middle_, in_end_);
  }
  finish_step();
  return record_;
}

}  // namespace consensus::method
