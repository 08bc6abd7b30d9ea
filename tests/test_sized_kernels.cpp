// The fixed-size path of two-joint arms (plant/sizes.hpp) must give the very bits of the
// general path: the paper runs' CSVs may not change by one byte when a robot's kernels are
// chosen by its joint count. Random configurations, parameters and right-hand sides, with and
// without gravity; every double is compared by its bit pattern (so -0 differs from +0).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "consensus/method/controller.hpp"
#include "consensus/method/safeguards.hpp"
#include "consensus/plant/analytic_plant.hpp"
#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/spd_solve.hpp"

namespace {

using consensus::plant::PlanarArmData;
using consensus::plant::PlanarArmDataT;
using consensus::plant::PlanarArmModel;

::testing::AssertionResult SameBits(const Eigen::Ref<const Eigen::MatrixXd>& general,
                                    const Eigen::Ref<const Eigen::MatrixXd>& fixed) {
  if (general.rows() != fixed.rows() || general.cols() != fixed.cols())
    return ::testing::AssertionFailure() << "sizes differ";
  for (Eigen::Index j = 0; j < general.cols(); ++j)
    for (Eigen::Index i = 0; i < general.rows(); ++i) {
      const double x = general(i, j), y = fixed(i, j);
      std::uint64_t a, b;
      std::memcpy(&a, &x, sizeof a);
      std::memcpy(&b, &y, sizeof b);
      if (a != b)
        return ::testing::AssertionFailure()
               << "(" << i << "," << j << "): general " << general(i, j) << ", fixed "
               << fixed(i, j) << " (bits differ)";
    }
  return ::testing::AssertionSuccess();
}

class SizedKernels : public ::testing::TestWithParam<double> {
 protected:
  std::mt19937 rng_{2026u + (GetParam() != 0.0 ? 1u : 0u)};
  double uniform(double lo, double hi) { return std::uniform_real_distribution<>(lo, hi)(rng_); }
  Eigen::VectorXd random_vector(int n, double scale) {
    Eigen::VectorXd v(n);
    for (int i = 0; i < n; ++i) v[i] = uniform(-scale, scale);
    return v;
  }
};

TEST_P(SizedKernels, ArmKernelsGiveTheBitsOfTheGeneralPath) {
  const PlanarArmModel model(2, GetParam());
  PlanarArmData general(model);
  PlanarArmDataT<2> fixed(model);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::VectorXd q = random_vector(2, 4.0), x = random_vector(2, 3.0),
                          zeta = random_vector(2, 3.0), psi = random_vector(2, 30.0);
    const Eigen::VectorXd a = random_vector(model.num_parameters(), 2.0);
    const Eigen::Vector2d q2 = q, x2 = x, zeta2 = zeta, psi2 = psi;
    update_configuration(model, general, q);
    update_configuration(model, fixed, q2);

    Eigen::MatrixXd H(2, 2);
    Eigen::Matrix2d H2;
    inertia(model, general, a, H);
    inertia(model, fixed, a, H2);
    ASSERT_TRUE(SameBits(H, H2)) << "inertia, trial " << trial;

    Eigen::VectorXd c(2);
    Eigen::Vector2d c2;
    coriolis_product(model, general, a, x, zeta, c);
    coriolis_product(model, fixed, a, x2, zeta2, c2);
    ASSERT_TRUE(SameBits(c, c2)) << "coriolis_product, trial " << trial;

    Eigen::VectorXd g(2);
    Eigen::Vector2d g2;
    gravity_torque(model, general, a, g);
    gravity_torque(model, fixed, a, g2);
    ASSERT_TRUE(SameBits(g, g2)) << "gravity_torque, trial " << trial;

    Eigen::MatrixXd Y(2, model.num_parameters());
    Eigen::Matrix<double, 2, Eigen::Dynamic> Y2(2, model.num_parameters());
    regressor(model, general, x, zeta, psi, Y);
    regressor(model, fixed, x2, zeta2, psi2, Y2);
    ASSERT_TRUE(SameBits(Y, Y2)) << "regressor, trial " << trial;
  }
}

TEST_P(SizedKernels, FloorAndSolveGiveTheBitsOfTheGeneralPath) {
  for (int trial = 0; trial < 500; ++trial) {
    // Symmetric, sometimes with an eigenvalue below the floor (so the floor is exercised).
    Eigen::MatrixXd H(2, 2);
    H(0, 0) = uniform(0.001, 3.0);
    H(1, 1) = uniform(0.001, 3.0);
    H(0, 1) = H(1, 0) = uniform(-1.0, 1.0) * std::sqrt(H(0, 0) * H(1, 1));
    Eigen::Matrix2d H2 = H;
    const double floor = uniform(0.001, 0.5);
    const bool floored = consensus::method::apply_eigenvalue_floor(H, floor);
    ASSERT_EQ(floored, consensus::method::apply_eigenvalue_floor<2>(H2, floor))
        << "trial " << trial;
    ASSERT_TRUE(SameBits(H, H2)) << "floor, trial " << trial;

    const Eigen::VectorXd b = random_vector(2, 50.0);
    const Eigen::Vector2d b2 = b;
    Eigen::VectorXd x(2);
    Eigen::Vector2d x2;
    const bool solved = consensus::plant::solve_spd_in_place(H, b, x);
    ASSERT_EQ(solved, consensus::plant::solve_spd_in_place<2>(H2, b2, x2)) << "trial " << trial;
    if (!solved) continue;
    ASSERT_TRUE(SameBits(H, H2)) << "factor, trial " << trial;
    ASSERT_TRUE(SameBits(x, x2)) << "solution, trial " << trial;
  }
}

// update_configuration skips a q it configured last: a reused workspace must still give the
// trigonometry of a fresh one for every q, repeats and signed zeros included.
template <int N>
void expect_fresh_configuration(const PlanarArmModel& model,
                                const std::vector<Eigen::Vector2d>& qs) {
  PlanarArmDataT<N> reused(model);
  for (std::size_t i = 0; i < qs.size(); ++i) {
    PlanarArmDataT<N> fresh(model);
    update_configuration(model, reused, qs[i]);
    update_configuration(model, fresh, qs[i]);
    EXPECT_TRUE(SameBits(reused.pair_cos, fresh.pair_cos)) << "q " << i;
    EXPECT_TRUE(SameBits(reused.pair_sin, fresh.pair_sin)) << "q " << i;
    EXPECT_TRUE(SameBits(reused.link_cos, fresh.link_cos)) << "q " << i;
  }
}

TEST_P(SizedKernels, ReusedConfigurationIsThatOfEveryNewQ) {
  const PlanarArmModel model(2, GetParam());
  std::vector<Eigen::Vector2d> qs = {{0.3, 0.0}, {0.3, -0.0}, {0.3, -0.0}, {0.3, 0.0}};
  for (int trial = 0; trial < 50; ++trial) {
    qs.push_back(random_vector(2, 4.0));
    qs.push_back(qs.back());  // a repeat: skipped, and must stay right
  }
  expect_fresh_configuration<2>(model, qs);
  expect_fresh_configuration<Eigen::Dynamic>(model, qs);
}

// The observer sharing the plant's trigonometry (as in an Agent) must evaluate exactly as one
// with its own, whatever q the plant configured last.
TEST_P(SizedKernels, SharedConfigurationGivesTheBitsOfAnOwnOne) {
  using consensus::plant::LinkParameters;
  const std::vector<LinkParameters> links = {LinkParameters::uniform_rod(1.0, 1.0),
                                             LinkParameters::uniform_rod(0.8, 0.8)};
  const PlanarArmModel model(2, GetParam());
  const int p = model.num_parameters();
  consensus::plant::AnalyticPlant plant(model, physical_parameters(model, links));
  const PlanarArmModel other(2, GetParam() == 0.0 ? 9.81 : 0.0);  // gravity differs
  const consensus::plant::AnalyticPlant other_plant(other, physical_parameters(other, links));
  consensus::method::ControllerGains gains;
  gains.K = Eigen::Vector2d::Constant(8.0);
  gains.Gamma = Eigen::VectorXd::Constant(p, 0.01);
  consensus::method::ObserverController own(model, gains), shared(model, gains);
  ASSERT_TRUE(shared.share_configuration(plant.arm_configuration()));
  EXPECT_FALSE(own.share_configuration(other_plant.arm_configuration()));
  EXPECT_FALSE(own.share_configuration(nullptr));
  consensus::method::NeighbourInputs in(2, 2);
  in.weights << 1.0, 0.5;
  consensus::method::ControllerOutput out_own(model), out_shared(model);
  Eigen::VectorXd ahat = Eigen::VectorXd::Constant(p, 0.3);
  ahat[0] = 1.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd q = random_vector(2, 4.0), xhat = q + random_vector(2, 0.01),
                          vhat = random_vector(2, 2.0);
    in.q = Eigen::MatrixXd::Random(2, 2);
    in.vhat = Eigen::MatrixXd::Random(2, 2);
    Eigen::VectorXd qdd(2);
    if (trial % 3 != 0)
      plant.acceleration(trial % 3 == 1 ? q : random_vector(2, 4.0), vhat, random_vector(2, 5.0),
                         qdd);
    own.evaluate(q, xhat, vhat, ahat, in, out_own);
    shared.evaluate(q, xhat, vhat, ahat, in, out_shared);
    ASSERT_TRUE(SameBits(out_own.tau, out_shared.tau)) << "trial " << trial;
    ASSERT_TRUE(SameBits(out_own.dvhat, out_shared.dvhat)) << "trial " << trial;
    ASSERT_TRUE(SameBits(out_own.dahat, out_shared.dahat)) << "trial " << trial;
  }
}

// The controller as an agent hands it to its plant for one RK4 stage
// (plant::ContinuousPlant::stage): the torque at the plant's q, the controller's derivatives
// into dx.
class StageTorque final : public consensus::plant::TorqueSource {
 public:
  StageTorque(consensus::method::ObserverController& controller, int n, const double* x,
              const consensus::method::NeighbourInputs& in,
              consensus::method::ControllerOutput& out, double* dx)
      : controller_(controller), n_(n), x_(x), in_(in), out_(out), dx_(dx) {}
  const double* torque(const double* q) override {
    controller_.evaluate(q, x_ + 2 * n_, x_ + 3 * n_, x_ + 4 * n_, in_, out_, dx_ + 2 * n_,
                         dx_ + 3 * n_, dx_ + 4 * n_);
    return out_.tau.data();
  }

 private:
  consensus::method::ObserverController& controller_;
  int n_;
  const double* x_;
  const consensus::method::NeighbourInputs& in_;
  consensus::method::ControllerOutput& out_;
  double* dx_;
};

// The analytic plant's fused RK4 stage (AnalyticPlant::stage: prepare, the controller's torque
// and the dynamics in one function over its sized workspace) and the seam's default stage must
// both give the bits of the separate calls, for the fixed two-joint path and the general one
// (1 and 3 joints), floor active or not.
TEST_P(SizedKernels, FusedStageGivesTheBitsOfTheSeparateCalls) {
  using consensus::plant::LinkParameters;
  for (int n : {1, 2, 3}) {
    std::vector<LinkParameters> links;
    for (int k = 0; k < n; ++k) links.push_back(LinkParameters::uniform_rod(1.0 - 0.2 * k, 0.9));
    const PlanarArmModel model(n, GetParam());
    const int p = model.num_parameters(), size = 4 * n + p;
    consensus::plant::AnalyticPlant fused_plant(model, physical_parameters(model, links)),
        default_plant(model, physical_parameters(model, links)),
        plain_plant(model, physical_parameters(model, links));
    consensus::method::ControllerGains gains;
    gains.K = Eigen::VectorXd::Constant(n, 8.0);
    gains.Gamma = Eigen::VectorXd::Constant(p, 0.01);
    gains.eigen_floor = 0.05;
    consensus::method::ObserverController fused(model, gains), by_default(model, gains),
        plain(model, gains);
    ASSERT_TRUE(fused.share_configuration(fused_plant.arm_configuration()));
    ASSERT_TRUE(by_default.share_configuration(default_plant.arm_configuration()));
    ASSERT_TRUE(plain.share_configuration(plain_plant.arm_configuration()));
    consensus::method::NeighbourInputs in(n, 2);
    in.weights << 1.0, 0.5;
    consensus::method::ControllerOutput out_fused(model), out_default(model), out_plain(model);
    int floored = 0;
    for (int trial = 0; trial < 300; ++trial) {
      Eigen::VectorXd x = random_vector(size, 2.0);
      x.segment(2 * n, n) = x.head(n) + random_vector(n, 0.01);  // xhat near q
      // A physical estimate, sometimes scaled down so far that the floor is needed.
      x.tail(p) = physical_parameters(model, links) * (trial % 4 == 0 ? 0.01 : uniform(0.5, 1.5));
      in.q = Eigen::MatrixXd::Random(n, 2);
      in.vhat = Eigen::MatrixXd::Random(n, 2);
      Eigen::VectorXd dx_fused = Eigen::VectorXd::Constant(size, -1.0), dx_plain(size);
      Eigen::VectorXd dx_default = Eigen::VectorXd::Constant(size, -1.0);
      StageTorque fused_torque(fused, n, x.data(), in, out_fused, dx_fused.data());
      fused_plant.stage(x.data(), x.data() + n, fused_torque, dx_fused.data() + n);
      dx_fused.head(n) = x.segment(n, n);
      StageTorque default_torque(by_default, n, x.data(), in, out_default, dx_default.data());
      default_plant.ContinuousPlant::stage(x.data(), x.data() + n, default_torque,
                                           dx_default.data() + n);
      dx_default.head(n) = x.segment(n, n);

      plain_plant.prepare(x.head(n));
      plain.evaluate(x.head(n), x.segment(2 * n, n), x.segment(3 * n, n), x.tail(p), in, out_plain);
      Eigen::VectorXd qdd(n);
      plain_plant.acceleration(x.head(n), x.segment(n, n), out_plain.tau, qdd);
      dx_plain << x.segment(n, n), qdd, out_plain.dxhat, out_plain.dvhat, out_plain.dahat;

      ASSERT_TRUE(SameBits(dx_plain, dx_fused)) << n << " joints, trial " << trial;
      ASSERT_TRUE(SameBits(dx_plain, dx_default)) << n << " joints, trial " << trial;
      ASSERT_TRUE(SameBits(out_plain.tau, out_fused.tau)) << n << " joints, trial " << trial;
      ASSERT_EQ(out_plain.floor_active, out_fused.floor_active) << n << " joints, trial " << trial;
      floored += out_fused.floor_active;
    }
    EXPECT_GT(floored, 0) << n << " joints: the floor was never exercised";
  }
}

INSTANTIATE_TEST_SUITE_P(Gravity, SizedKernels, ::testing::Values(0.0, 9.81));

}  // namespace
