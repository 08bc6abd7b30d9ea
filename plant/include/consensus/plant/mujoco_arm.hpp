#pragma once
// The planar arm simulated by MuJoCo behind the sampled-data RobotInterface. configure(period)
// builds the MJCF (planar_arm_mjcf: motor actuators, RK4) with a physics timestep that divides
// the control period, loads it from memory (a MuJoCo VFS, no file), and sets qpos = q0,
// qvel = v0; write(tau) sets ctrl = tau and calls mj_step `substeps` times; read() reports
// qpos and qvel. The MuJoCo headers stay out of this header.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/robot_interface.hpp"
#include "consensus/plant/robot_lifecycle.hpp"

struct mjModel_;
struct mjData_;

namespace consensus::plant {

class MujocoArm final : public RobotInterface {
 public:
  /// `links` and `gravity` [m/s^2, along -y] as for PlanarArmModel/physical_parameters; (q0, v0)
  /// the state at step 0. `substeps` > 0 fixes the physics steps per control period; 0 picks
  /// the fewest whose timestep period / substeps is at most `max_timestep` [s]. Throws
  /// std::invalid_argument on wrong sizes, substeps < 0 or a max_timestep that is not finite
  /// and positive (construction only: the cycle never throws).
  MujocoArm(std::vector<LinkParameters> links, double gravity, Eigen::VectorXd q0,
            Eigen::VectorXd v0, int substeps = 0, double max_timestep = 1e-3);
  ~MujocoArm() override;
  MujocoArm(MujocoArm&&) noexcept;
  MujocoArm& operator=(MujocoArm&&) noexcept;

  int dof() const override { return int(links_.size()); }
  const char* backend() const override { return "mujoco"; }

  /// Rejected for a period that is not finite and positive, or while active; Failed with
  /// MuJoCo's error text when the model does not load. Otherwise (re)builds the model, resets
  /// the arm to (q0, v0) at step 0 and clears a latched failure.
  RobotStatus configure(double period) override;
  /// NotConfigured before configure().
  RobotStatus activate() override;
  /// Ends the cycle; ctrl is set to zero.
  RobotStatus deactivate() override;

  /// NotConfigured unless active; the latched failure after a failed write.
  RobotStatus read(JointMeasurement& measurement) noexcept override;
  /// NotConfigured unless active; Rejected for a tau of the wrong size or with a non-finite
  /// entry; Failed when the state leaves the finite numbers or MuJoCo flags a bad
  /// qpos/qvel/qacc (and resets its data): the failure is latched until the next configure().
  RobotStatus write(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept override;

  /// Physics steps per control period and their timestep [s] (valid after configure()).
  int substeps() const { return active_substeps_; }
  double timestep() const;
  std::int64_t step() const { return step_; }
  double period() const { return period_; }
  /// The MJCF of the last configure() (empty before).
  const std::string& mjcf() const { return mjcf_; }

 private:
  struct ModelDeleter {
    void operator()(mjModel_* m) const;
  };
  struct DataDeleter {
    void operator()(mjData_* d) const;
  };

  std::vector<LinkParameters> links_;
  double gravity_;
  Eigen::VectorXd q0_, v0_;
  int substeps_;
  double max_timestep_;
  int active_substeps_ = 0;
  double period_ = 0.0;
  std::string mjcf_;
  std::unique_ptr<mjModel_, ModelDeleter> model_;
  std::unique_ptr<mjData_, DataDeleter> data_;
  RobotLifecycle lifecycle_;
  std::int64_t step_ = 0;
};

}  // namespace consensus::plant
