#pragma once
// One agent's method (SPEC section 3): reference velocity, estimated reference acceleration,
// distributed sliding observer, adaptive controller and parameter update law. It sees only
// measured positions of its own robot and its in-neighbours' transmitted (q_j, vhat_j); it
// knows nothing about transport, delays or the plant backend.
#include <Eigen/Core>
#include <memory>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/sizes.hpp"

namespace consensus::method {

enum class SignFunction {
  Smooth,  ///< sgn_a(y) = tanh(a y / 2) = (1 - e^{-ay}) / (1 + e^{-ay}), the paper's choice
  Exact,   ///< sign(y), sign(0) = 0; chatters, needs a much smaller step (SPEC 8.3)
};

enum class UpdateLaw {
  SlidingCorrected,  ///< da/dt = -Gamma Y' s_bar (SPEC (15)/(36), the default)
  ObservedSliding,   ///< da/dt = -Gamma Y' s_hat (the variant of SPEC 3)
};

/// Gains and options of one agent. Matrices of the paper are diagonal here.
struct ControllerGains {
  double alpha = 1.0;      ///< consensus gain of the reference velocity
  Eigen::VectorXd K;       ///< diag(K_i), size dof
  Eigen::VectorXd Gamma;   ///< diag(Gamma_di), size num_parameters
  double lambda1 = 4.0;    ///< Lambda1 = lambda1 I (observer position gain)
  double lambda2 = 200.0;  ///< Lambda2 = lambda2 I (observer velocity gain)
  SignFunction sign = SignFunction::Smooth;
  double sign_slope = 200.0;  ///< a of sgn_a
  UpdateLaw update_law = UpdateLaw::SlidingCorrected;
  double eigen_floor = 0.005;  ///< epsilon_H of SPEC 6.1
};

double sign_function(SignFunction kind, double slope, double y);

/// What the in-neighbours contribute at one evaluation: column j holds neighbour j's
/// transmitted position and observed velocity at the delayed stage time, with weight w_ij.
/// Columns are in a fixed order (ascending sender id) so sums are bit-reproducible.
struct NeighbourInputs {
  NeighbourInputs() = default;
  NeighbourInputs(int dof, int count);
  Eigen::VectorXd weights;
  Eigen::MatrixXd q;     ///< dof x count
  Eigen::MatrixXd vhat;  ///< dof x count
  int count() const { return int(weights.size()); }
};

/// Everything the controller returns for one evaluation.
struct ControllerOutput {
  explicit ControllerOutput(const plant::PlanarArmModel& model);
  Eigen::VectorXd tau;                  ///< tau_i = Y_di ahat_i - K_i s_hat_i
  Eigen::VectorXd qdot_r;               ///< reference velocity (31)
  Eigen::VectorXd qddot_r_hat;          ///< estimated reference acceleration (33)
  Eigen::VectorXd dxhat, dvhat, dahat;  ///< observer and update-law derivatives
  bool floor_active = false;            ///< the eigenvalue floor of SPEC 6.1 was used
};

/// Reference velocity alone, -alpha sum_j w_ij (q_i - q_j): used by the controller and for the
/// monitoring value the agent transmits.
void reference_velocity(double alpha, const Eigen::Ref<const Eigen::VectorXd>& q,
                        const NeighbourInputs& in, Eigen::Ref<Eigen::VectorXd> out);

class ObserverController {
 public:
  ObserverController(plant::PlanarArmModel model, ControllerGains gains);

  const plant::PlanarArmModel& model() const { return model_; }
  const ControllerGains& gains() const { return gains_; }

  /// Evaluates the method at one instant from the measured position q, the controller state
  /// (xhat, vhat, ahat) and the neighbour inputs. Allocation-free.
  void evaluate(const Eigen::Ref<const Eigen::VectorXd>& q,
                const Eigen::Ref<const Eigen::VectorXd>& xhat,
                const Eigen::Ref<const Eigen::VectorXd>& vhat,
                const Eigen::Ref<const Eigen::VectorXd>& ahat, const NeighbourInputs& in,
                ControllerOutput& out);
  /// The same from raw contiguous vectors of dof, dof, dof and num_parameters entries: the
  /// agent's per-stage call, without building four Eigen::Ref objects each time.
  void evaluate(const double* q, const double* xhat, const double* vhat, const double* ahat,
                const NeighbourInputs& in, ControllerOutput& out);
  /// The same, writing the derivatives of xhat, vhat and ahat to dxhat, dvhat and dahat (an
  /// RK4 stage's derivative vector) instead of into out, which gets tau, qdot_r, qddot_r_hat
  /// and floor_active.
  void evaluate(const double* q, const double* xhat, const double* vhat, const double* ahat,
                const NeighbourInputs& in, ControllerOutput& out, double* dxhat, double* dvhat,
                double* dahat);
  /// From now on evaluates with the trigonometry `configuration` (a plant's,
  /// plant::ContinuousPlant::arm_configuration), if it is of an arm with this model's joint
  /// count and gravity: in an RK4 stage the two then compute each configuration once. Returns
  /// whether it is shared. Results are the same bits either way.
  bool share_configuration(const std::shared_ptr<plant::ArmConfiguration>& configuration);

 private:
  /// The method for N joints (plant/sizes.hpp) with its preallocated workspace.
  template <int N>
  struct Workspace {
    using Sizes = plant::ArmSizes<N>;
    Workspace(const plant::PlanarArmModel& model, plant::ArmConfiguration& configuration);
    /// The method; writes the derivatives of xhat, vhat and ahat to dxhat, dvhat, dahat.
    /// Everything it calls is inlined into it (the arm kernels, the floor, the solve).
    [[gnu::flatten]] void evaluate(const plant::PlanarArmModel& model, const ControllerGains& gains,
                                   const double* q, const double* xhat, const double* vhat,
                                   const double* ahat, const NeighbourInputs& in,
                                   ControllerOutput& out, double* dxhat, double* dvhat,
                                   double* dahat);
    /// tau = Y ahat - K s_hat and dahat = -Gamma Y' s_update for P parameters (or p, P dynamic).
    template <int P>
    void torque_and_update(const ControllerGains& gains, int n, int p, const double* ahat,
                           double* tau, double* dahat) const;
    plant::PlanarArmDataT<N>* data;  ///< in configuration_
    typename Sizes::Regressor Y;
    typename Sizes::Matrix H_hat;
    typename Sizes::Vector sign, s_hat, s_update, coriolis, gravity, rhs;
  };

  plant::PlanarArmModel model_;
  ControllerGains gains_;
  std::shared_ptr<plant::ArmConfiguration> configuration_;
  plant::SizedWorkspace<Workspace> work_;
};

}  // namespace consensus::method
