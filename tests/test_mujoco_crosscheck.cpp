// Cross-check of the planar arm model against MuJoCo: the same 2-link arm built as MJCF must
// give the same joint-space inertia H(q) and bias force C(q,qd) qd + g(q). MuJoCo computes both
// with its own recursive algorithms (CRB and RNE), so agreement is independent evidence.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <unistd.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "consensus/plant/mjcf.hpp"
#include "consensus/plant/planar_arm.hpp"
#include "test_support.hpp"

namespace consensus::plant {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using test_support::RandomLinks;

constexpr double kG = 9.81;
constexpr double kTimestep = 0.002;  // MuJoCo's default; H and the bias do not depend on it

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};

std::unique_ptr<mjModel, ModelDeleter> LoadXml(const std::string& xml, const std::string& name) {
  // mj_loadXML in 2.2.2 reads from a file (or a VFS); a temp file is the simplest.
  // One file per process: ctest -j runs the instances of this test (and other builders'
  // copies) at once, and a shared name let one remove another's file.
  const std::string path = ::testing::TempDir() + name + "-" + std::to_string(::getpid()) + ".xml";
  {
    std::ofstream out(path);
    out << xml;
  }
  char error[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, error, sizeof(error));
  std::remove(path.c_str());
  EXPECT_NE(m, nullptr) << "mj_loadXML: " << error << "\n" << xml;
  return std::unique_ptr<mjModel, ModelDeleter>(m);
}

struct Robot {
  const char* name;
  std::vector<LinkParameters> links;
};

std::vector<Robot> Robots() {
  std::mt19937 rng(31415);
  return {
      {"R1", {LinkParameters::uniform_rod(1.0, 1.0), LinkParameters::uniform_rod(0.8, 0.8)}},
      {"R5", {LinkParameters::uniform_rod(1.3, 1.2), LinkParameters::uniform_rod(1.1, 1.0)}},
      {"random", RandomLinks(rng, 2)},
  };
}

TEST(MujocoCrosscheck, LibraryMatchesHeader) { EXPECT_EQ(mj_version(), mjVERSION_HEADER); }

class MujocoCrosscheck : public ::testing::TestWithParam<double> {};

TEST_P(MujocoCrosscheck, InertiaAndBiasForce) {
  const double g0 = GetParam();
  std::mt19937 rng(g0 == 0.0 ? 7u : 8u);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), rate(-3.0, 3.0);
  for (const Robot& robot : Robots()) {
    SCOPED_TRACE(robot.name);
    auto m = LoadXml(planar_arm_mjcf(robot.links, g0, kTimestep), std::string("arm_") + robot.name);
    ASSERT_NE(m, nullptr);
    ASSERT_EQ(m->nq, 2);
    ASSERT_EQ(m->nv, 2);
    // The compiled model must carry exactly the inputs: nothing added by MuJoCo.
    for (int j = 0; j < m->nv; ++j) {
      EXPECT_EQ(m->dof_armature[j], 0.0);
      EXPECT_EQ(m->dof_damping[j], 0.0);
      EXPECT_EQ(m->jnt_stiffness[j], 0.0);
      EXPECT_EQ(m->dof_frictionloss[j], 0.0);
    }
    for (int k = 0; k < 2; ++k) {
      EXPECT_EQ(m->body_mass[k + 1], robot.links[k].mass);
      EXPECT_EQ(m->body_inertia[3 * (k + 1) + 2], robot.links[k].inertia);
    }
    EXPECT_EQ(m->opt.gravity[1], -g0);
    std::unique_ptr<mjData, DataDeleter> d(mj_makeData(m.get()));
    ASSERT_NE(d, nullptr);

    const PlanarArmModel model(2, g0);
    PlanarArmData data(model);
    const VectorXd a = physical_parameters(model, robot.links);
    for (int s = 0; s < 50; ++s) {
      VectorXd q(2), qd(2);
      q << angle(rng), angle(rng);
      qd << rate(rng), rate(rng);
      for (int j = 0; j < 2; ++j) {
        d->qpos[j] = q[j];
        d->qvel[j] = qd[j];
      }
      mj_forward(m.get(), d.get());

      update_configuration(model, data, q);
      MatrixXd H(2, 2);
      inertia(model, data, a, H);
      VectorXd cqd(2), g(2);
      coriolis_product(model, data, a, qd, qd, cqd);
      gravity_torque(model, data, a, g);
      const VectorXd bias = cqd + g;

      Eigen::Matrix<mjtNum, 2, 2, Eigen::RowMajor> M;  // mj_fullM writes row-major nv x nv
      mj_fullM(m.get(), M.data(), d->qM);
      for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 2; ++j)
          EXPECT_NEAR(H(i, j), M(i, j), 1e-9 * std::max(1.0, std::abs(M(i, j))))
              << "H(" << i << "," << j << ") q = " << q.transpose();
        EXPECT_NEAR(bias[i], d->qfrc_bias[i], 1e-9 * std::max(1.0, std::abs(d->qfrc_bias[i])))
            << "bias[" << i << "] q = " << q.transpose() << " qd = " << qd.transpose();
        // Passive forces stay enabled: zero proves no damping or spring term crept in.
        EXPECT_EQ(d->qfrc_passive[i], 0.0);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Gravity, MujocoCrosscheck, ::testing::Values(0.0, kG),
                         [](const ::testing::TestParamInfo<double>& info) {
                           return std::string(info.param != 0.0 ? "gravity" : "nogravity");
                         });

}  // namespace
}  // namespace consensus::plant
