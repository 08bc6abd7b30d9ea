#pragma once
// Everything one robot needs to run, resolved once from a scenario (agent/scenario's
// resolve_robot): its arm model, true links, gains, initial state, the edges it receives on
// with their weights and delays in steps, the step and the retraction. The Agent, the CSV and
// metrics writers and the agent process take this, never the whole scenario (Pinocchio's
// pattern: parse once into a model, pass the model around).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "consensus/method/controller.hpp"
#include "consensus/method/network_model.hpp"
#include "consensus/method/safeguards.hpp"
#include "consensus/plant/hardware_settings.hpp"
#include "consensus/plant/planar_arm.hpp"

namespace consensus::method {

/// An edge j -> i as robot i sees it.
struct InEdge {
  int from = 0;                  ///< sender id j
  double weight = 1.0;           ///< w_ij
  std::int64_t delay_steps = 0;  ///< T_ij / h
  NetworkSpec network;           ///< jitter, variation, loss on top (docs/networks.md)
  std::uint64_t network_seed = 1;
};

enum class ControlMode {
  Continuous,  ///< plant and controller integrated together in one RK4 step (SPEC 7.1)
  Sampled,     ///< read q_k, write tau_k held over the period, integrate the controller's states
};

struct ControlSettings {
  ControlMode mode = ControlMode::Continuous;
  int observer_substeps = 1;  ///< sampled: RK4 steps of observer and estimates per period
};

struct RobotSetup {
  RobotSetup(int robot_id, plant::PlanarArmModel arm_model)
      : id(robot_id), model(std::move(arm_model)) {}

  int id;
  plant::PlanarArmModel model;
  std::vector<plant::LinkParameters> links;  ///< the true arm (the simulated plant's physics)
  Eigen::VectorXd true_parameters;           ///< a of `links` (for the plant, metrics, plots)
  ControllerGains gains;
  Eigen::VectorXd q0, v0, xhat0, vhat0, ahat0;
  std::vector<InEdge> in_edges;  ///< ascending sender id: fixes the order of every sum
  double step = 0.0;             ///< h [s]
  RetractionSettings retraction;
  ControlSettings control;
  plant::HardwareSettings hardware;  ///< sampled mode: the backend and the robot side

  int dof() const { return model.dof(); }
  int num_parameters() const { return model.num_parameters(); }
};

}  // namespace consensus::method
