#pragma once
// One robot of the network, transport-free: its plant, observer and adaptive controller, its
// in-neighbours' delay queues, and the fixed-step RK4 of docs/method.md §6.1 over its own states
// [q, v, xhat, vhat, ahat]. The in-process simulator and the DDS agent process make exactly the
// same calls on it (receive, ready, step, sample), which is why they produce the same bits.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <variant>
#include <vector>

#include "consensus/error/error.hpp"
#include "consensus/method/controller.hpp"
#include "consensus/method/delay_queue.hpp"
#include "consensus/method/network_model.hpp"
#include "consensus/method/robot_setup.hpp"
#include "consensus/method/safeguards.hpp"
#include "consensus/plant/plant.hpp"
#include "consensus/plant/robot_interface.hpp"

namespace consensus::method {

/// The state of one robot became non-finite: the run cannot go on. what() is "robot N: detail".
class NumericalFailure : public error::Error {
 public:
  NumericalFailure(int robot, std::string detail)
      : error::Error(error::Kind::Failure, std::move(detail), {robot, "", {}}) {}
};

/// The robot behind a sampled-data agent failed a read or a write (silent, faulted, rejected).
/// what() is "robot N (<the robot interface's description>): detail".
class RobotFailure : public error::Error {
 public:
  RobotFailure(int robot, std::string subject, std::string detail)
      : error::Error(error::Kind::Failure, std::move(detail), {robot, std::move(subject), {}}) {}
};

/// One CSV row: the state at t_k and the torque the controller applied at t_k.
struct AgentRecord {
  std::int64_t step = 0;
  double t = 0.0;
  Eigen::VectorXd q, qdot, vhat, tau, ahat;
};

/// Running per-robot figures, updated at every grid time t_k that is recorded or stepped.
struct AgentMetrics {
  double peak_torque = 0.0;  ///< max_t max_k |tau_k(t)| (docs/method.md §8.3: max over joints)
  double peak_torque_after_settle = 0.0;  ///< the same over t >= 0.5 s
  double patch_ratio = 0.0;               ///< max_t,k |vhat_k - v_k| / lambda1 (< 1: in the patch)
  double max_velocity_error_after_1s = 0.0;  ///< max_t>=1s max_k |vhat_k - v_k|
  std::int64_t retractions = 0;              ///< steps after which the estimate was retracted
  std::int64_t floor_activations = 0;        ///< RK4 stages that used the eigenvalue floor
  double final_velocity = 0.0;               ///< max_k |v_k(t_K)| (set by the last record)
  double final_velocity_error = 0.0;         ///< max_k |vhat_k(t_K) - v_k(t_K)|
};

class Agent {
 public:
  /// The robot of `setup`, simulated by the continuous plant of its true links
  /// (make_simulated_plant, robot_backends.hpp).
  explicit Agent(const RobotSetup& setup);
  /// The same robot driven through another continuous plant backend: at every RK4 stage the
  /// plant asks the controller for the torque at the stage's position (ContinuousPlant::stage).
  Agent(const RobotSetup& setup, std::unique_ptr<plant::ContinuousPlant> plant);
  /// Sampled-data control of a robot behind the read/write cycle (docs/method.md §7.1): at t_k
  /// the measured q_k and the neighbour samples of the start stage (k - n) give tau_k, written
  /// once and held; observer and estimates are integrated over the period with q_k and the
  /// neighbour samples held (the torque is re-evaluated at every stage). Configures and activates
  /// `robot` with the period setup.step; throws RobotFailure if it refuses.
  Agent(const RobotSetup& setup, std::unique_ptr<plant::RobotInterface> robot);
  ~Agent();
  Agent(Agent&&) = default;
  Agent& operator=(Agent&&) = default;

  bool sampled() const { return std::holds_alternative<Robot>(plant_); }

  int id() const { return id_; }
  int dof() const { return dof_; }
  std::int64_t step_index() const { return k_; }
  double time() const { return double(k_) * h_; }
  /// Sender ids of the in-neighbours, ascending.
  const std::vector<int>& in_neighbours() const { return senders_; }
  /// Queue of one in-neighbour (for diagnostics: which sample is missing).
  const DelayQueue& queue(int sender) const;

  /// The sample this agent transmits for its current time t_k (docs/method.md §3.4).
  Sample sample() const;
  /// The same into an existing sample, without allocating once its vectors have the size.
  void sample_into(Sample& sample) const;
  /// What a neighbour's delay queue reads of the sample (robot, step, t, q, vhat), without the
  /// monitoring value qdot_r, which is left as it is: the in-process simulator's hand-over,
  /// where nothing reads qdot_r and computing it cost 2 % of a paper run's instructions
  /// (docs/scaling.md, "The reference simulator").
  void state_sample_into(Sample& sample) const;
  /// Feeds an in-neighbour's sample into its delay queue. Throws std::runtime_error for a
  /// sender that is not an in-neighbour, or a sample out of order.
  void receive(const Sample& sample);
  /// Whether every in-neighbour sample that step k reads has arrived.
  bool ready() const;
  /// Advances t_k -> t_{k+1}; returns the record of t_k (valid until the next call).
  /// Requires ready().
  const AgentRecord& step();
  /// The record of the current time without stepping (the last CSV row). Requires ready().
  const AgentRecord& record();

  /// Real time (sampled mode only; docs/hardware.md, "Real-time mode"): from now on step k
  /// never waits. It uses neighbour sample k - n as always; one that has not arrived stands in
  /// the newest earlier one and is counted late on its edge. So a run whose samples all arrive
  /// in time computes exactly the lockstep bits. ready() then needs only each in-neighbour's
  /// initial sample. Throws std::logic_error in continuous mode.
  void hold_late_samples();
  /// Late samples per in-neighbour, in the order of in_neighbours() (zeros in lockstep).
  const std::vector<std::int64_t>& late_samples() const { return late_; }

  /// Per in-neighbour (order of in_neighbours()): the sample used at the start stage of the
  /// step last computed or recorded (below 0: the initial history), and whether the sample its
  /// base delay made due then was lost (docs/networks.md).
  const std::vector<std::int64_t>& used_samples() const { return used_now_; }
  bool due_lost(std::size_t edge) const { return due_lost_now_[edge] != 0; }
  /// What the controller used on each in-edge so far (order of in_neighbours()).
  std::vector<EdgeUsage> edge_usage() const;
  /// Whether some in-edge has a network model (jitter, variation, loss or a replay).
  bool has_network_model() const { return network_model_; }

  const AgentMetrics& metrics() const { return metrics_; }
  const ObserverController& controller() const { return controller_; }

 private:
  using Plant = std::unique_ptr<plant::ContinuousPlant>;  ///< continuous mode
  using Robot = std::unique_ptr<plant::RobotInterface>;   ///< sampled mode
  /// What both modes share (the argument order keeps it apart from the public constructors).
  Agent(std::variant<Plant, Robot> plant, const RobotSetup& setup);
  /// The robot in sampled mode, else null.
  plant::RobotInterface* robot() const;
  const AgentRecord& sampled_step();
  /// Classic RK4 stages 2-4 over dt and the update of x_; k1_ holds stage 1 already.
  /// `derivative(x, inputs, dx)` evaluates one stage (a template: the call inlines). Size is
  /// x_'s size when known at compile time (the loops unroll), else Eigen::Dynamic.
  template <int Size, class Derivative>
  void rk4_stages(const Derivative& derivative, double dt, const NeighbourInputs& middle,
                  const NeighbourInputs& end);
  /// Retraction, the next step index (and its measurement), finiteness, released samples.
  void finish_step();
  void controller_derivative(const Eigen::VectorXd& x, const NeighbourInputs& inputs,
                             Eigen::VectorXd& dx);
  class StageTorque;
  void measure();
  /// "robot N (backend): message", unless the backend's message names the robot already.
  /// `message` of the robot interface, said of this robot (context added here, once).
  RobotFailure robot_failure(const std::string& message) const;
  void fill_inputs(Stage stage, NeighbourInputs& inputs);
  void derivative(const Eigen::VectorXd& x, const NeighbourInputs& inputs, Eigen::VectorXd& dx);
  void make_record(const ControllerOutput& at_tk);
  void require_ready(const char* what) const;
  /// The usage figures of step k_ (once per step).
  void count_usage();
  /// The neighbour inputs of step k_'s three stage times (continuous mode). Reads the queues
  /// only; with a network model it also advances the edge's channel to step k_ + 1.
  void load_step_inputs();
  /// The rest of a continuous-mode step(), once load_step_inputs has run for step k_ (it may
  /// run only once per step: a channel is asked its steps in order).
  const AgentRecord& step_from_loaded_inputs();
  friend class AgentPair;

  int id_;
  int dof_;
  int num_parameters_;
  double h_;
  std::int64_t k_ = 0;
  std::vector<int> senders_;
  std::vector<DelayQueue> queues_;
  std::vector<EdgeChannel> channels_;  ///< per in-neighbour: which sample step k uses
  bool network_model_ = false;
  std::vector<std::int64_t> used_now_;  ///< per in-neighbour, at the start stage of step k_
  std::vector<char> due_lost_now_;
  std::vector<EdgeUsage> usage_;
  std::int64_t counted_step_ = -1;
  bool hold_late_ = false;
  std::vector<std::int64_t> late_;    ///< per in-neighbour, real time only
  std::variant<Plant, Robot> plant_;  ///< what the agent drives, never null
  int observer_substeps_ = 1;
  plant::JointMeasurement measurement_;
  ObserverController controller_;
  Property1Set feasible_set_;
  RetractionSettings retraction_;

  Eigen::VectorXd x_;  ///< [q, v, xhat, vhat, ahat]
  Eigen::VectorXd k1_, k2_, k3_, k4_, stage_x_;
  NeighbourInputs in_start_, in_middle_, in_end_;
  ControllerOutput out_, out_start_;
  AgentMetrics metrics_;
  AgentRecord record_;
  Eigen::VectorXd velocity_error_;
};

}  // namespace consensus::method
