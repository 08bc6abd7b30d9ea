#include "consensus/method/controller.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <variant>

#include "consensus/method/safeguards.hpp"
#include "consensus/plant/spd_solve.hpp"

namespace consensus::method {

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

namespace {
// -alpha sum_j w_ij (own - others_j), summed in column order: the reference velocity (31) from
// positions and its estimated derivative (33) from observed velocities.
template <class Own, class Others, class Out>
void weighted_disagreement(double alpha, const Own& own, const Eigen::VectorXd& weights,
                           const Others& others, Out&& out) {
  out.setZero();
  for (int j = 0; j < int(weights.size()); ++j)
    out.noalias() -= (alpha * weights[j]) * (own - others.col(j));
}
}  // namespace

void reference_velocity(double alpha, const Eigen::Ref<const Eigen::VectorXd>& q,
                        const NeighbourInputs& in, Eigen::Ref<Eigen::VectorXd> out) {
  // weighted_disagreement's operations as plain loops: the agent's transmitted sample calls
  // this at every step, where the dynamic-size expressions cost several times the arithmetic.
  const Eigen::Index n = q.size();
  const double* own = q.data();
  double* result = out.data();
  for (Eigen::Index i = 0; i < n; ++i) result[i] = 0.0;
  for (int j = 0; j < in.count(); ++j) {
    const double scale = alpha * in.weights[j];
    const double* other = in.q.data() + j * n;
    for (Eigen::Index i = 0; i < n; ++i) result[i] -= scale * (own[i] - other[i]);
  }
}

ObserverController::ObserverController(plant::PlanarArmModel model, ControllerGains gains)
    : model_(std::move(model)),
      gains_(std::move(gains)),
      configuration_(std::make_shared<plant::ArmConfiguration>(
          plant::make_sized_workspace<plant::PlanarArmDataT>(model_.dof(), model_))),
      work_(plant::make_sized_workspace<Workspace>(model_.dof(), model_, *configuration_)) {
  const int n = model_.dof();
  if (gains_.K.size() != n)
    throw std::invalid_argument("ObserverController: K has " + std::to_string(gains_.K.size()) +
                                " entries for " + std::to_string(n) + " joints");
  if (gains_.Gamma.size() != model_.num_parameters())
    throw std::invalid_argument("ObserverController: Gamma has " +
                                std::to_string(gains_.Gamma.size()) + " entries for " +
                                std::to_string(model_.num_parameters()) + " parameters");
}

template <int N>
ObserverController::Workspace<N>::Workspace(const plant::PlanarArmModel& model,
                                            plant::ArmConfiguration& configuration)
    : data(&std::get<plant::PlanarArmDataT<N>>(configuration)),
      Y(Sizes::Regressor::Zero(model.dof(), model.num_parameters())),
      H_hat(Sizes::Matrix::Zero(model.dof(), model.dof())),
      sign(Sizes::Vector::Zero(model.dof())),
      s_hat(Sizes::Vector::Zero(model.dof())),
      s_update(Sizes::Vector::Zero(model.dof())),
      coriolis(Sizes::Vector::Zero(model.dof())),
      gravity(Sizes::Vector::Zero(model.dof())),
      rhs(Sizes::Vector::Zero(model.dof())) {}

void ObserverController::evaluate(const Eigen::Ref<const Eigen::VectorXd>& q,
                                  const Eigen::Ref<const Eigen::VectorXd>& xhat,
                                  const Eigen::Ref<const Eigen::VectorXd>& vhat,
                                  const Eigen::Ref<const Eigen::VectorXd>& ahat,
                                  const NeighbourInputs& in, ControllerOutput& out) {
  // Ref<const VectorXd> guarantees contiguous storage.
  evaluate(q.data(), xhat.data(), vhat.data(), ahat.data(), in, out);
}

bool ObserverController::share_configuration(
    const std::shared_ptr<plant::ArmConfiguration>& configuration) {
  // The trigonometry depends on q, the joint count and whether gravity is on (link angles).
  if (!configuration || configuration->index() != configuration_->index() ||
      !std::visit([&](const auto& data) { return data.fits(model_); }, *configuration))
    return false;
  configuration_ = configuration;
  std::visit(
      [&](auto& work) {
        using Data = std::remove_pointer_t<decltype(work.data)>;
        work.data = &std::get<Data>(*configuration_);
      },
      work_);
  return true;
}

void ObserverController::evaluate(const double* q, const double* xhat, const double* vhat,
                                  const double* ahat, const NeighbourInputs& in,
                                  ControllerOutput& out) {
  evaluate(q, xhat, vhat, ahat, in, out, out.dxhat.data(), out.dvhat.data(), out.dahat.data());
}

void ObserverController::evaluate(const double* q, const double* xhat, const double* vhat,
                                  const double* ahat, const NeighbourInputs& in,
                                  ControllerOutput& out, double* dxhat, double* dvhat,
                                  double* dahat) {
  std::visit(
      [&](auto& work) {
        work.evaluate(model_, gains_, q, xhat, vhat, ahat, in, out, dxhat, dvhat, dahat);
      },
      work_);
}

template <int N>
template <int P>
void ObserverController::Workspace<N>::torque_and_update(const ControllerGains& gains, int n, int p,
                                                         const double* ahat, double* tau,
                                                         double* dahat) const {
  if constexpr (P != Eigen::Dynamic) p = P;
  if constexpr (N != Eigen::Dynamic) n = N;
  // Plain loops: Eigen's dynamic-size matrix-vector kernels cost more than the arithmetic here.
  // Y ahat accumulated column by column (each row's sum still in the order c = 0, 1, ..); with
  // fixed sizes both loops unroll.
  for (int i = 0; i < n; ++i) tau[i] = 0.0;
  for (int c = 0; c < p; ++c)
    for (int i = 0; i < n; ++i) tau[i] += Y(i, c) * ahat[c];
  for (int i = 0; i < n; ++i) tau[i] -= gains.K[i] * s_hat[i];
  for (int c = 0; c < p; ++c) {
    double sum = 0.0;
    for (int i = 0; i < n; ++i) sum += Y(i, c) * s_update[i];
    dahat[c] = -gains.Gamma[c] * sum;
  }
}

template <int N>
void ObserverController::Workspace<N>::evaluate(const plant::PlanarArmModel& model,
                                                const ControllerGains& gains, const double* q_data,
                                                const double* xhat_data, const double* vhat_data,
                                                const double* ahat_data, const NeighbourInputs& in,
                                                ControllerOutput& out, double* dxhat_data,
                                                double* dvhat_data, double* dahat_data) {
  using Vector = typename Sizes::Vector;
  using Columns = Eigen::Matrix<double, N, Eigen::Dynamic>;
  // A compile-time joint count where there is one: the loops below then unroll.
  const int n = N == Eigen::Dynamic ? model.dof() : N, p = model.num_parameters();
  const Eigen::Map<const Vector> q(q_data, n), xhat(xhat_data, n), vhat(vhat_data, n);
  const Eigen::Ref<const Eigen::VectorXd> ahat(Eigen::Map<const Eigen::VectorXd>(ahat_data, p));
  const Eigen::Map<const Columns> in_q(in.q.data(), n, in.count()),
      in_vhat(in.vhat.data(), n, in.count());
  Eigen::Map<Vector> tau(out.tau.data(), n), qdot_r(out.qdot_r.data(), n),
      qddot_r_hat(out.qddot_r_hat.data(), n), dxhat(dxhat_data, n), dvhat(dvhat_data, n);
  plant::update_configuration(model, *data, q);
  // The observer's estimated inertia depends on q and ahat only: floored and factorised first,
  // its sqrt/divide chain runs while the regressor and tau are computed.
  plant::inertia(model, *data, ahat, H_hat);
  out.floor_active = apply_eigenvalue_floor<N>(H_hat, gains.eigen_floor);
  if (!plant::factor_spd_in_place<N>(H_hat))  // positive definite after the floor
    throw std::domain_error("observer: estimated inertia is not positive definite");

  const double alpha = gains.alpha;
  // (31) reference velocity from positions only; (33) its estimated derivative from observed
  // velocities (own vhat undelayed, neighbours' delayed).
  weighted_disagreement(alpha, q, in.weights, in_q, qdot_r);
  weighted_disagreement(alpha, vhat, in.weights, in_vhat, qddot_r_hat);

  // (9) sliding term sigma = Lambda1 sgn_a(xhat - q), (8) s_hat, s_bar of (9) and the
  // observer's dxhat of (12), joint by joint: each sign is used while in a register, not
  // reloaded as a pair of freshly stored scalars (a stalled store-to-load forward).
  const bool sliding_corrected = gains.update_law == UpdateLaw::SlidingCorrected;
  for (int k = 0; k < n; ++k) {
    const double sgn = sign_function(gains.sign, gains.sign_slope, xhat[k] - q[k]);
    sign[k] = sgn;
    s_hat[k] = vhat[k] - qdot_r[k];
    s_update[k] = sliding_corrected ? s_hat[k] - gains.lambda1 * sgn : s_hat[k];
    dxhat[k] = vhat[k] - gains.lambda1 * sgn;
  }

  // (13) Y_di = Y(q, vhat, qdot_r, qddot_r_hat); (14) tau = Y_di ahat - K s_hat.
  plant::regressor(model, *data, vhat, qdot_r, qddot_r_hat, Y);
  // (14) tau and (15) the update law; the retraction is applied by the caller after each full
  // step. For a fixed N the parameter count is one of two, known at compile time here too.
  if constexpr (N != Eigen::Dynamic) {
    constexpr int inertial = N * (N + 1) / 2;
    if (p == inertial)
      torque_and_update<inertial>(gains, n, p, ahat.data(), out.tau.data(), dahat_data);
    else
      torque_and_update<inertial + N>(gains, n, p, ahat.data(), out.tau.data(), dahat_data);
  } else {
    torque_and_update<Eigen::Dynamic>(gains, n, p, ahat.data(), out.tau.data(), dahat_data);
  }

  // (12) observer, tau-form: dvhat = Hs^{-1}(tau - C(q,vhat)vhat - g) - Lambda2 sgn.
  plant::coriolis_product(model, *data, ahat, vhat, vhat, coriolis);
  plant::gravity_torque(model, *data, ahat, gravity);
  // Elementwise as scalars: tau, the Coriolis product and the solution were just stored one
  // joint at a time (the same operations as the vector expressions).
  for (int k = 0; k < n; ++k) rhs[k] = tau[k] - coriolis[k] - gravity[k];
  plant::solve_factored<N>(H_hat, rhs, dvhat);
  for (int k = 0; k < n; ++k) dvhat[k] -= gains.lambda2 * sign[k];
}

}  // namespace consensus::method
