// A single robot's sliding observer (SPEC (12)) recovers the velocity from positions alone
// under a known torque. The controller cannot be used for this (it computes its own tau), so
// the observer right-hand side is written here from the library's public model functions.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdio>

#include "consensus/method/controller.hpp"
#include "consensus/plant/analytic_plant.hpp"
#include "consensus/plant/planar_arm.hpp"

namespace {

namespace plant = consensus::plant;
using Eigen::Vector2d;
using Eigen::VectorXd;

constexpr double kLambda1 = 4.0, kLambda2 = 200.0, kSlope = 200.0, kStep = 1e-3;

Vector2d known_torque(double t) { return {0.5 * std::sin(2 * t), 0.3 * std::cos(3 * t)}; }

// Plant (true parameters) plus observer (estimate ahat), state [q, v, xhat, vhat].
class PlantAndObserver {
 public:
  PlantAndObserver(const plant::PlanarArmModel& model, const VectorXd& truth, VectorXd ahat)
      : model_(model), plant_(model, truth), data_(model), ahat_(std::move(ahat)) {}

  VectorXd derivative(double t, const VectorXd& x) {
    const Vector2d q = x.segment<2>(0), v = x.segment<2>(2), xhat = x.segment<2>(4),
                   vhat = x.segment<2>(6);
    const Vector2d tau = known_torque(t);
    VectorXd dx(8), qdd(2);
    plant_.acceleration(q, v, tau, qdd);
    Vector2d sg;
    for (int k = 0; k < 2; ++k)
      sg[k] = consensus::method::sign_function(consensus::method::SignFunction::Smooth, kSlope,
                                               xhat[k] - q[k]);
    // (12): dxhat = vhat - L1 sgn_a(x~); dvhat = Hhat^-1 (tau - Chat(q, vhat) vhat) - L2 sgn_a(x~).
    plant::update_configuration(model_, data_, q);
    Eigen::MatrixXd H(2, 2);
    plant::inertia(model_, data_, ahat_, H);
    VectorXd coriolis(2);
    plant::coriolis_product(model_, data_, ahat_, vhat, vhat, coriolis);
    dx << v, qdd, vhat - kLambda1 * sg, H.partialPivLu().solve(tau - coriolis) - kLambda2 * sg;
    return dx;
  }

  void rk4(double t, VectorXd& x) {
    const VectorXd k1 = derivative(t, x);
    const VectorXd k2 = derivative(t + 0.5 * kStep, x + 0.5 * kStep * k1);
    const VectorXd k3 = derivative(t + 0.5 * kStep, x + 0.5 * kStep * k2);
    const VectorXd k4 = derivative(t + kStep, x + kStep * k3);
    x += (kStep / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4);
  }

 private:
  plant::PlanarArmModel model_;
  plant::AnalyticPlant plant_;
  plant::PlanarArmData data_;
  VectorXd ahat_;
};

struct ObserverRun {
  double max_error = 0.0;                    ///< max_t max_k |vhat - v| (in the patch: < lambda1)
  double error_at[21] = {};                  ///< max_k |vhat - v| at t = 0, 0.1, ..., 2 s
  double max_error_after_half_second = 0.0;  ///< max over t in [0.5, 2] s
  double max_bias_deviation = 0.0;  ///< max over t in [0.2, 2] s of |v~ - (lambda1/lambda2) Delta|
  double max_speed = 0.0;           ///< max_t max_k |v|, to show the robot really moves
};

ObserverRun run(const VectorXd& ahat_scale) {
  // Robot R1 of SPEC section 1, uniform rods.
  const plant::PlanarArmModel model(2, 0.0);
  const VectorXd truth = plant::physical_parameters(
      model,
      {plant::LinkParameters::uniform_rod(1.0, 1.0), plant::LinkParameters::uniform_rod(0.8, 0.8)});
  PlantAndObserver system(model, truth, truth.cwiseProduct(ahat_scale));
  VectorXd x(8);
  // (C1) xhat(0) = q(0); vhat(0) = 0 while v(0) = [0.5, -0.3], so |v~(0)| = 0.5 < lambda1 (C2).
  x << 0.9, -0.5, 0.5, -0.3, 0.9, -0.5, 0.0, 0.0;
  ObserverRun r;
  for (int k = 0; k <= 2000; ++k) {
    const double t = double(k) * kStep;
    const Vector2d v_error = x.segment<2>(6) - x.segment<2>(2);
    const double error = v_error.lpNorm<Eigen::Infinity>();
    r.max_error = std::max(r.max_error, error);
    r.max_speed = std::max(r.max_speed, x.segment<2>(2).lpNorm<Eigen::Infinity>());
    if (k % 100 == 0) r.error_at[k / 100] = error;
    if (k >= 500) r.max_error_after_half_second = std::max(r.max_error_after_half_second, error);
    if (k >= 200) {
      // Model error Delta = Hhat^-1 (tau - Chat vhat) - qdd (SPEC 3.2). In the boundary layer
      // (sgn_a linear, x~ quasi-static) the observer settles at v~ = (lambda1/lambda2) Delta.
      const VectorXd dx = system.derivative(t, x);
      Vector2d sg;
      for (int i = 0; i < 2; ++i)
        sg[i] = consensus::method::sign_function(consensus::method::SignFunction::Smooth, kSlope,
                                                 x[4 + i] - x[i]);
      const Vector2d delta = dx.segment<2>(6) + kLambda2 * sg - dx.segment<2>(2);
      r.max_bias_deviation =
          std::max(r.max_bias_deviation,
                   (v_error - (kLambda1 / kLambda2) * delta).lpNorm<Eigen::Infinity>());
    }
    if (k < 2000) system.rk4(t, x);
  }
  std::printf(
      "max |v~| %.3e, |v~| at 0.1/0.3/0.5 s %.3e/%.3e/%.3e, max |v~| on [0.5,2] %.3e, "
      "max |v~ - L1/L2 Delta| on [0.2,2] %.3e, max |v| %.3f\n",
      r.max_error, r.error_at[1], r.error_at[3], r.error_at[5], r.max_error_after_half_second,
      r.max_bias_deviation, r.max_speed);
  return r;
}

TEST(Observer, RecoversVelocityWithTrueParameters) {
  const ObserverRun r = run(VectorXd::Ones(3));
  EXPECT_GT(r.max_speed, 1.0);  // the arm swings (max |v| = 2.65 rad/s), the test is not static
  // In the patch all along; the error never exceeds its initial 0.5.
  EXPECT_LT(r.max_error, kLambda1);
  EXPECT_LE(r.max_error, 0.5);
  // With exact parameters Delta vanishes with v~ and the error decays like the linearised
  // boundary-layer system dx~ = v~ - L1 (a/2) x~, dv~ = -L2 (a/2) x~, whose slow pole is
  // -200 + sqrt(200^2 - 20000) = -58.6 1/s. Measured: 1.6e-3 at 0.1 s, 1.2e-8 at 0.3 s
  // (rate 59.2 1/s), 8.3e-14 at 0.5 s and round-off (< 1e-14) afterwards.
  const double rate = std::log(r.error_at[1] / r.error_at[3]) / 0.2;
  // Tight enough to see a wrong sign slope: a = 400 would give 53.6 1/s (54.1 measured).
  EXPECT_GT(rate, 56.0);
  EXPECT_LT(rate, 62.0);
  EXPECT_LT(r.error_at[5], 1e-11);  // 100x margin over the measured 8.3e-14
  EXPECT_LT(r.max_error_after_half_second, 1e-11);
  EXPECT_LT(r.error_at[20], 1e-13);
}

TEST(Observer, RecoversVelocityApproximatelyWithWrongParameters) {
  // ahat = diag(1.2, 0.8, 1.2) a: 20 % off per parameter, Hhat still positive definite.
  VectorXd scale(3);
  scale << 1.2, 0.8, 1.2;
  const ObserverRun r = run(scale);
  EXPECT_LT(r.max_error, kLambda1);
  EXPECT_LE(r.max_error, 0.5);
  // The model error leaves a bias that follows the motion. Measured: max |v~| = 0.094 on
  // [0.5, 2] s, and v~ stays within 0.009 of the quasi-static value (lambda1/lambda2) Delta
  // (the rest is the lag of a 17 ms filter behind a changing Delta).
  EXPECT_LT(r.max_error_after_half_second, 0.15);
  EXPECT_GT(r.max_error_after_half_second, 0.01);  // the bias is real: wrong parameters matter
  EXPECT_LT(r.max_bias_deviation, 0.02);
}

}  // namespace
