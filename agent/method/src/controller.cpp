#include "consensus/controller.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "consensus/plant/spd_solve.hpp"
#include "consensus/safeguards.hpp"

namespace consensus {

double sign_function(SignFunction kind, double slope, double y) {
  if (kind == SignFunction::Smooth) return std::tanh(0.5 * slope * y);  // cannot overflow
  return double((y > 0.0) - (y < 0.0));
}

NeighbourInputs::NeighbourInputs(int dof, int count)
    : weights(Eigen::VectorXd::Zero(count)),
      q(Eigen::MatrixXd::Zero(dof, count)),
      vhat(Eigen::MatrixXd::Zero(dof, count)) {}

ControllerOutput::ControllerOutput(const plant::PlanarArmModel& model)
    : tau(Eigen::VectorXd::Zero(model.dof())),
      qdot_r(Eigen::VectorXd::Zero(model.dof())),
      qddot_r_hat(Eigen::VectorXd::Zero(model.dof())),
      dxhat(Eigen::VectorXd::Zero(model.dof())),
      dvhat(Eigen::VectorXd::Zero(model.dof())),
      dahat(Eigen::VectorXd::Zero(model.num_parameters())) {}

void reference_velocity(double alpha, const Eigen::Ref<const Eigen::VectorXd>& q,
                        const NeighbourInputs& in, Eigen::Ref<Eigen::VectorXd> out) {
  out.setZero();
  for (int j = 0; j < in.count(); ++j) out.noalias() -= (alpha * in.weights[j]) * (q - in.q.col(j));
}

ObserverController::ObserverController(plant::PlanarArmModel model, ControllerGains gains)
    : model_(std::move(model)),
      gains_(std::move(gains)),
      data_(model_),
      Y_(model_.dof(), model_.num_parameters()),
      H_hat_(model_.dof(), model_.dof()),
      sign_(model_.dof()),
      s_hat_(model_.dof()),
      s_update_(model_.dof()),
      coriolis_(model_.dof()),
      gravity_(model_.dof()),
      rhs_(model_.dof()) {
  const int n = model_.dof();
  if (gains_.K.size() != n)
    throw std::invalid_argument("ObserverController: K has " + std::to_string(gains_.K.size()) +
                                " entries for " + std::to_string(n) + " joints");
  if (gains_.Gamma.size() != model_.num_parameters())
    throw std::invalid_argument("ObserverController: Gamma has " +
                                std::to_string(gains_.Gamma.size()) + " entries for " +
                                std::to_string(model_.num_parameters()) + " parameters");
}

void ObserverController::evaluate(const Eigen::Ref<const Eigen::VectorXd>& q,
                                  const Eigen::Ref<const Eigen::VectorXd>& xhat,
                                  const Eigen::Ref<const Eigen::VectorXd>& vhat,
                                  const Eigen::Ref<const Eigen::VectorXd>& ahat,
                                  const NeighbourInputs& in, ControllerOutput& out) {
  const double alpha = gains_.alpha;
  // (31) reference velocity from positions only; (33) its estimated derivative from observed
  // velocities (own vhat undelayed, neighbours' delayed).
  reference_velocity(alpha, q, in, out.qdot_r);
  out.qddot_r_hat.setZero();
  for (int j = 0; j < in.count(); ++j)
    out.qddot_r_hat.noalias() -= (alpha * in.weights[j]) * (vhat - in.vhat.col(j));

  // (9) sliding term sigma = Lambda1 sgn_a(xhat - q).
  for (int k = 0; k < model_.dof(); ++k)
    sign_[k] = sign_function(gains_.sign, gains_.sign_slope, xhat[k] - q[k]);
  s_hat_ = vhat - out.qdot_r;  // (8)
  if (gains_.update_law == UpdateLaw::SlidingCorrected)
    s_update_ = s_hat_ - gains_.lambda1 * sign_;  // s_bar of (9)
  else
    s_update_ = s_hat_;

  // (13) Y_di = Y(q, vhat, qdot_r, qddot_r_hat); (14) tau = Y_di ahat - K s_hat.
  plant::update_configuration(model_, data_, q);
  plant::regressor(model_, data_, vhat, out.qdot_r, out.qddot_r_hat, Y_);
  // Plain loops: Eigen's dynamic-size matrix-vector kernels cost more than the arithmetic here.
  const int n = model_.dof(), p = model_.num_parameters();
  for (int i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int c = 0; c < p; ++c) sum += Y_(i, c) * ahat[c];
    out.tau[i] = sum - gains_.K[i] * s_hat_[i];
  }
  // (15) update law; the retraction is applied by the caller after each full step.
  for (int c = 0; c < p; ++c) {
    double sum = 0.0;
    for (int i = 0; i < n; ++i) sum += Y_(i, c) * s_update_[i];
    out.dahat[c] = -gains_.Gamma[c] * sum;
  }

  // (12) observer, tau-form: dvhat = Hs^{-1}(tau - C(q,vhat)vhat - g) - Lambda2 sgn.
  out.dxhat = vhat - gains_.lambda1 * sign_;
  plant::inertia(model_, data_, ahat, H_hat_);
  out.floor_active = apply_eigenvalue_floor(H_hat_, gains_.eigen_floor);
  plant::coriolis_product(model_, data_, ahat, vhat, vhat, coriolis_);
  plant::gravity_torque(model_, data_, ahat, gravity_);
  rhs_ = out.tau - coriolis_ - gravity_;
  if (!plant::solve_spd_in_place(H_hat_, rhs_, out.dvhat))  // positive definite after the floor
    throw std::domain_error("observer: estimated inertia is not positive definite");
  out.dvhat -= gains_.lambda2 * sign_;
}

}  // namespace consensus
