// The two-joint kernels over lanes (plant/two_joint_lanes.hpp) must give, in each lane, the very
// bits of the general kernels (planar_arm.hpp, spd_solve.hpp): the in-process simulator steps
// robots in pairs with them, and the paper runs' CSVs may not change by one byte. Two random
// arms per trial, with and without gravity, signed zeros among the inputs; every double is
// compared by its bit pattern.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <random>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/spd_solve.hpp"
#include "consensus/plant/two_joint_lanes.hpp"

namespace {

using consensus::plant::DoublePair;
using consensus::plant::make_pair;
using consensus::plant::PlanarArmData;
using consensus::plant::PlanarArmModel;
using consensus::plant::TwoJointMatrix;
using consensus::plant::TwoJointTrig;

std::uint64_t bits(double x) {
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

#define EXPECT_SAME_BITS(general, lanes) \
  EXPECT_EQ(bits(general), bits(lanes))  \
      << #general << " = " << (general) << ", lane gives " << (lanes)

class TwoJointLanes : public ::testing::TestWithParam<double> {
 protected:
  std::mt19937 rng_{77u + (GetParam() != 0.0 ? 1u : 0u)};
  // Mostly uniform in [-scale, scale]; one draw in eight a signed zero.
  double draw(double scale) {
    const int kind = std::uniform_int_distribution<>(0, 15)(rng_);
    if (kind == 0) return 0.0;
    if (kind == 1) return -0.0;
    return std::uniform_real_distribution<>(-scale, scale)(rng_);
  }
};

TEST_P(TwoJointLanes, EachLaneHasTheBitsOfTheGeneralKernels) {
  const PlanarArmModel model(2, GetParam());
  const bool gravity = model.has_gravity();
  const int p = model.num_parameters();
  PlanarArmData data[2] = {PlanarArmData(model), PlanarArmData(model)};
  int positive_definite = 0, not_positive_definite = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    // Per lane: q, the vectors x, y (Coriolis), zeta, psi (regressor), a right-hand side b,
    // and a parameter vector (sometimes far from physical, so factorisations also fail).
    double q[2][2], x[2][2], y[2][2], zeta[2][2], psi[2][2], b[2][2], a[2][5] = {};
    for (int l = 0; l < 2; ++l) {
      for (int i = 0; i < 2; ++i) {
        q[l][i] = draw(4.0);
        x[l][i] = draw(3.0);
        y[l][i] = draw(3.0);
        zeta[l][i] = draw(3.0);
        psi[l][i] = draw(30.0);
        b[l][i] = draw(50.0);
      }
      for (int c = 0; c < p; ++c) a[l][c] = draw(2.0);
    }
    const auto lanes = [](const double(&v)[2][2], int i) { return make_pair(v[0][i], v[1][i]); };
    DoublePair a_lanes[5];
    for (int c = 0; c < 5; ++c) a_lanes[c] = make_pair(a[0][c], a[1][c]);
    const DoublePair g0 = DoublePair{} + model.gravity();

    const TwoJointTrig<DoublePair> trig =
        consensus::plant::two_joint_configuration(lanes(q, 0), lanes(q, 1), gravity);
    TwoJointMatrix<DoublePair> H = consensus::plant::two_joint_inertia(a_lanes, trig);
    const TwoJointMatrix<DoublePair> H_unfactored = H;
    const auto positive = consensus::plant::two_joint_factor(H);
    DoublePair x0, x1;
    consensus::plant::two_joint_solve(H, lanes(b, 0), lanes(b, 1), x0, x1);
    DoublePair c0, c1, g_0, g_1;
    consensus::plant::two_joint_coriolis(a_lanes, trig, lanes(x, 0), lanes(x, 1), lanes(y, 0),
                                         lanes(y, 1), c0, c1);
    consensus::plant::two_joint_gravity(a_lanes, trig, gravity, g0, g_0, g_1);
    DoublePair Y[5][2];
    consensus::plant::two_joint_regressor(trig, gravity, g0, lanes(x, 0), lanes(x, 1),
                                          lanes(zeta, 0), lanes(zeta, 1), lanes(psi, 0),
                                          lanes(psi, 1), Y);

    for (int l = 0; l < 2; ++l) {
      SCOPED_TRACE(::testing::Message() << "trial " << trial << ", lane " << l);
      const Eigen::Map<const Eigen::VectorXd> q_l(q[l], 2), x_l(x[l], 2), y_l(y[l], 2),
          zeta_l(zeta[l], 2), psi_l(psi[l], 2), b_l(b[l], 2), a_l(a[l], p);
      consensus::plant::update_configuration(model, data[l], q_l);
      Eigen::MatrixXd H_general(2, 2);
      consensus::plant::inertia(model, data[l], a_l, H_general);
      EXPECT_SAME_BITS(H_general(0, 0), H_unfactored.m00[l]);
      EXPECT_SAME_BITS(H_general(1, 0), H_unfactored.m10[l]);
      EXPECT_SAME_BITS(H_general(0, 1), H_unfactored.m01[l]);
      EXPECT_SAME_BITS(H_general(1, 1), H_unfactored.m11[l]);
      Eigen::VectorXd solution(2);
      const bool solved = consensus::plant::solve_spd_in_place(H_general, b_l, solution);
      ASSERT_EQ(solved, consensus::plant::lane(positive, l));
      if (solved) {
        ++positive_definite;
        EXPECT_SAME_BITS(H_general(0, 0), H.m00[l]);
        EXPECT_SAME_BITS(H_general(1, 0), H.m10[l]);
        EXPECT_SAME_BITS(H_general(1, 1), H.m11[l]);
        EXPECT_SAME_BITS(solution[0], x0[l]);
        EXPECT_SAME_BITS(solution[1], x1[l]);
      } else {
        ++not_positive_definite;
      }
      Eigen::VectorXd coriolis(2), pull(2);
      consensus::plant::coriolis_product(model, data[l], a_l, x_l, y_l, coriolis);
      EXPECT_SAME_BITS(coriolis[0], c0[l]);
      EXPECT_SAME_BITS(coriolis[1], c1[l]);
      consensus::plant::gravity_torque(model, data[l], a_l, pull);
      EXPECT_SAME_BITS(pull[0], g_0[l]);
      EXPECT_SAME_BITS(pull[1], g_1[l]);
      Eigen::MatrixXd Y_general(2, p);
      consensus::plant::regressor(model, data[l], x_l, zeta_l, psi_l, Y_general);
      for (int c = 0; c < p; ++c)
        for (int i = 0; i < 2; ++i) EXPECT_SAME_BITS(Y_general(i, c), Y[c][i][l]);
    }
    if (HasFailure()) return;
  }
  // Both branches of the factorisation were exercised.
  EXPECT_GT(positive_definite, 100);
  EXPECT_GT(not_positive_definite, 100);
}

INSTANTIATE_TEST_SUITE_P(Gravity, TwoJointLanes, ::testing::Values(0.0, 9.81),
                         [](const auto& info) {
                           return std::string(info.param == 0.0 ? "Horizontal" : "Vertical");
                         });

}  // namespace
