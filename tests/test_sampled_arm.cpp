// The sampled-data arms behind RobotInterface: the analytic arm (RK4 over each control period,
// torque held) on its own, and the MuJoCo arm against it. Both integrate the same dynamics with
// classic RK4, so at equal physics steps they differ only by rounding and by the summation order
// of two independent dynamics implementations.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "consensus/plant/analytic_plant.hpp"
#include "consensus/plant/mjcf.hpp"
#include "consensus/plant/mujoco_arm.hpp"
#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/sampled_arm.hpp"

namespace consensus::plant {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

constexpr double kG = 9.81;
constexpr double kPeriod = 1e-3;  // the paper scenarios' control step

// Robot 1 of launch/scenarios/paper-case1.yaml: uniform rods, q0 = [0.9, -0.5].
std::vector<LinkParameters> PaperLinks() {
  return {LinkParameters::uniform_rod(1.0, 1.0), LinkParameters::uniform_rod(0.8, 0.8)};
}
VectorXd Vec2(double a, double b) {
  VectorXd v(2);
  v << a, b;
  return v;
}

AnalyticSampledArm MakeAnalytic(double gravity, const VectorXd& q0, const VectorXd& v0,
                                int substeps) {
  PlanarArmModel model(2, gravity);
  VectorXd a = physical_parameters(model, PaperLinks());
  return AnalyticSampledArm(model, a, q0, v0, substeps);
}

void Start(RobotInterface& arm, double period) {
  const RobotStatus configured = arm.configure(period);
  ASSERT_TRUE(configured.ok()) << configured.message;
  const RobotStatus activated = arm.activate();
  ASSERT_TRUE(activated.ok()) << activated.message;
}

// Steps `arm` with tau(t_k) held over [t_k, t_k+1) and returns the measurement after `steps`.
template <class Torque>
JointMeasurement Drive(RobotInterface& arm, int steps, double period, Torque torque) {
  JointMeasurement m;
  for (int k = 0; k < steps; ++k) {
    const RobotStatus w = arm.write(torque(k * period));
    EXPECT_TRUE(w.ok()) << w.message;
    if (!w.ok()) break;
  }
  const RobotStatus r = arm.read(m);
  EXPECT_TRUE(r.ok()) << r.message;
  return m;
}

double KineticEnergy(const VectorXd& q, const VectorXd& v) {
  PlanarArmModel model(2, 0.0);
  PlanarArmData data(model);
  const VectorXd a = physical_parameters(model, PaperLinks());
  update_configuration(model, data, q);
  MatrixXd H(2, 2);
  inertia(model, data, a, H);
  return 0.5 * v.dot(H * v);
}

TEST(AnalyticSampledArm, ConservesEnergyWithoutTorqueOrGravity) {
  AnalyticSampledArm arm = MakeAnalytic(0.0, Vec2(0.9, -0.5), Vec2(1.5, -2.0), 1);
  Start(arm, kPeriod);
  const double e0 = KineticEnergy(arm.q(), arm.v());
  double drift = 0.0;
  const VectorXd zero = VectorXd::Zero(2);
  for (int k = 0; k < 1000; ++k) {
    ASSERT_TRUE(arm.write(zero).ok());
    drift = std::max(drift, std::abs(KineticEnergy(arm.q(), arm.v()) - e0) / e0);
  }
  std::printf("energy: E0 = %.6f J, max relative drift over 1 s = %.3e\n", e0, drift);
  EXPECT_LT(drift, 1e-12);  // measured 2.0e-13
}

// Reference: the same dynamics with an RK4 step 100 times smaller, written out here.
void FineReference(double gravity, const VectorXd& tau, double horizon, int steps, VectorXd& q,
                   VectorXd& v) {
  PlanarArmModel model(2, gravity);
  AnalyticPlant plant(model, physical_parameters(model, PaperLinks()));
  const double h = horizon / steps;
  VectorXd a1(2), a2(2), a3(2), a4(2);
  for (int s = 0; s < steps; ++s) {
    plant.acceleration(q, v, tau, a1);
    const VectorXd v2 = v + 0.5 * h * a1;
    plant.acceleration(q + 0.5 * h * v, v2, tau, a2);
    const VectorXd v3 = v + 0.5 * h * a2;
    plant.acceleration(q + 0.5 * h * v2, v3, tau, a3);
    const VectorXd v4 = v + h * a3;
    plant.acceleration(q + h * v3, v4, tau, a4);
    q += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
    v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  }
}

TEST(AnalyticSampledArm, ConstantTorqueFromRestMatchesFineReference) {
  for (double gravity : {0.0, kG}) {
    SCOPED_TRACE(gravity);
    const VectorXd q0 = Vec2(0.9, -0.5), tau = gravity == 0.0 ? Vec2(2.0, -1.0) : Vec2(12.0, 3.0);
    AnalyticSampledArm arm = MakeAnalytic(gravity, q0, VectorXd::Zero(2), 1);
    Start(arm, kPeriod);
    const JointMeasurement m = Drive(arm, 1000, kPeriod, [&](double) { return tau; });
    VectorXd q = q0, v = VectorXd::Zero(2);
    FineReference(gravity, tau, 1.0, 100000, q, v);
    const double dq = (m.q - q).lpNorm<Eigen::Infinity>(), dv = (m.v - v).lpNorm<Eigen::Infinity>();
    std::printf(
        "constant torque, g = %.2f: |q - q_ref| = %.3e rad, |v - v_ref| = %.3e rad/s "
        "(q moved by %.3f rad)\n",
        gravity, dq, dv, (q - q0).lpNorm<Eigen::Infinity>());
    EXPECT_EQ(m.sequence, 1000);
    EXPECT_DOUBLE_EQ(m.stamp, 1.0);
    // The 1 ms RK4 truncation error over 1 s (the reference's is 1e8 times smaller). Measured:
    // g = 0: |dq| = 8.4e-11, |dv| = 2.6e-9 (the arm spins up to 5 rad); g = 9.81: 1.3e-11,
    // 8.7e-11. Tolerances about 3x the larger case.
    EXPECT_LT(dq, 3e-10);
    EXPECT_LT(dv, 1e-8);
  }
}

TEST(AnalyticSampledArm, SubstepsConvergeAtFourthOrder) {
  // A coarse period so the RK4 error is far above rounding: 10 periods of 0.1 s. The error is
  // the largest over the 10 sampled positions (one end point can sit near a zero of the error).
  // Measured: errors 1.1e-6, 6.7e-8, 4.2e-9, 2.6e-10 at 16..128 substeps, orders 4.03, 4.02,
  // 4.01. Coarser steps are not yet asymptotic (2 -> 4 -> 8 -> 16: orders 5.06, 4.90, 4.68).
  const double period = 0.1;
  const int steps = 10;
  const auto trajectory = [&](int substeps) {
    AnalyticSampledArm arm = MakeAnalytic(kG, Vec2(0.9, -0.5), Vec2(0.5, -1.0), substeps);
    Start(arm, period);
    MatrixXd q(2, steps);
    for (int k = 0; k < steps; ++k) {
      EXPECT_TRUE(arm.write(Vec2(std::sin(k * period), std::cos(2.0 * k * period))).ok());
      q.col(k) = arm.q();
    }
    return q;
  };
  const MatrixXd reference = trajectory(4096);
  double previous = 0.0;
  for (int substeps : {16, 32, 64, 128}) {
    const double error = (trajectory(substeps) - reference).cwiseAbs().maxCoeff();
    if (substeps > 16) {
      const double order = std::log2(previous / error);
      std::printf("substeps %d: error %.3e, observed order %.2f\n", substeps, error, order);
      EXPECT_GT(order, 3.7);
      EXPECT_LT(order, 4.3);
    } else {
      std::printf("substeps %d: error %.3e\n", substeps, error);
    }
    previous = error;
  }
}

TEST(AnalyticSampledArm, IsDeterministic) {
  const auto torque = [](double t) { return Vec2(std::sin(t), std::cos(2.0 * t)); };
  JointMeasurement runs[2];
  for (JointMeasurement& m : runs) {
    AnalyticSampledArm arm = MakeAnalytic(kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0), 3);
    Start(arm, kPeriod);
    m = Drive(arm, 1000, kPeriod, torque);
  }
  EXPECT_EQ(runs[0].sequence, runs[1].sequence);
  EXPECT_EQ(std::memcmp(runs[0].q.data(), runs[1].q.data(), 2 * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(runs[0].v.data(), runs[1].v.data(), 2 * sizeof(double)), 0);
}

// The lifecycle checks shared by both backends.
void ExpectLifecycle(RobotInterface& arm) {
  JointMeasurement m;
  const VectorXd tau = VectorXd::Zero(arm.dof());
  EXPECT_EQ(arm.read(m).code, RobotStatusCode::NotConfigured);
  EXPECT_EQ(arm.write(tau).code, RobotStatusCode::NotConfigured);
  EXPECT_EQ(arm.activate().code, RobotStatusCode::NotConfigured);
  EXPECT_EQ(arm.configure(0.0).code, RobotStatusCode::Rejected);
  EXPECT_EQ(arm.configure(std::nan("")).code, RobotStatusCode::Rejected);
  ASSERT_TRUE(arm.configure(kPeriod).ok());
  const RobotStatus early = arm.read(m);
  EXPECT_EQ(early.code, RobotStatusCode::NotConfigured);
  EXPECT_FALSE(early.message.empty());
  ASSERT_TRUE(arm.activate().ok());
  EXPECT_EQ(arm.configure(kPeriod).code, RobotStatusCode::Rejected);  // while active

  ASSERT_TRUE(arm.read(m).ok());
  EXPECT_EQ(m.sequence, 0);
  EXPECT_EQ(m.stamp, 0.0);
  EXPECT_EQ(m.q, Vec2(0.9, -0.5));
  EXPECT_EQ(m.v, Vec2(0.0, 0.0));

  const RobotStatus wrong = arm.write(VectorXd::Zero(3));
  EXPECT_EQ(wrong.code, RobotStatusCode::Rejected);
  EXPECT_NE(wrong.message.find("size 3"), std::string::npos) << wrong.message;
  EXPECT_EQ(arm.write(Vec2(0.0, std::nan(""))).code, RobotStatusCode::Rejected);
  ASSERT_TRUE(arm.read(m).ok());
  EXPECT_EQ(m.sequence, 0);  // a rejected command does not advance the robot

  ASSERT_TRUE(arm.write(Vec2(1.0, 0.0)).ok());
  ASSERT_TRUE(arm.write(Vec2(1.0, 0.0)).ok());
  ASSERT_TRUE(arm.read(m).ok());
  EXPECT_EQ(m.sequence, 2);
  EXPECT_DOUBLE_EQ(m.stamp, 2 * kPeriod);
  EXPECT_NE(m.q, Vec2(0.9, -0.5));

  ASSERT_TRUE(arm.deactivate().ok());
  EXPECT_EQ(arm.read(m).code, RobotStatusCode::NotConfigured);
  EXPECT_EQ(arm.write(tau).code, RobotStatusCode::NotConfigured);
  // configure() starts over at step 0 from the initial state.
  ASSERT_TRUE(arm.configure(kPeriod).ok());
  ASSERT_TRUE(arm.activate().ok());
  ASSERT_TRUE(arm.read(m).ok());
  EXPECT_EQ(m.sequence, 0);
  EXPECT_EQ(m.q, Vec2(0.9, -0.5));
}

// A torque far beyond anything physical drives the state out of the finite numbers.
void ExpectNonFiniteFails(RobotInterface& arm, double torque) {
  Start(arm, kPeriod);
  RobotStatus status;
  for (int k = 0; k < 100 && status.ok(); ++k) status = arm.write(Vec2(torque, -torque));
  EXPECT_EQ(status.code, RobotStatusCode::Failed);
  EXPECT_FALSE(status.message.empty());
  std::printf("%s: %s\n", arm.backend(), status.message.c_str());
  JointMeasurement m;
  EXPECT_EQ(arm.read(m).code, RobotStatusCode::Failed);  // latched
  EXPECT_EQ(arm.write(Vec2(0.0, 0.0)).code, RobotStatusCode::Failed);
  ASSERT_TRUE(arm.deactivate().ok());
  ASSERT_TRUE(arm.configure(kPeriod).ok());  // clears it
  ASSERT_TRUE(arm.activate().ok());
  EXPECT_TRUE(arm.read(m).ok());
  ASSERT_TRUE(arm.deactivate().ok());
}

TEST(AnalyticSampledArm, Lifecycle) {
  AnalyticSampledArm arm = MakeAnalytic(kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0), 1);
  EXPECT_STREQ(arm.backend(), "analytic");
  EXPECT_EQ(arm.dof(), 2);
  ExpectLifecycle(arm);
}

TEST(AnalyticSampledArm, NonFiniteStateFails) {
  AnalyticSampledArm arm = MakeAnalytic(0.0, Vec2(0.9, -0.5), Vec2(0.0, 0.0), 1);
  for (double torque : {1e9, 1e300}) ExpectNonFiniteFails(arm, torque);
}

TEST(AnalyticSampledArm, ConstructorChecksSizes) {
  PlanarArmModel model(2, 0.0);
  const VectorXd a = physical_parameters(model, PaperLinks());
  EXPECT_THROW(AnalyticSampledArm(model, a, VectorXd::Zero(3), VectorXd::Zero(2)),
               std::invalid_argument);
  EXPECT_THROW(AnalyticSampledArm(model, a, VectorXd::Zero(2), VectorXd::Zero(2), 0),
               std::invalid_argument);
  EXPECT_THROW(AnalyticSampledArm(model, VectorXd::Zero(2), VectorXd::Zero(2), VectorXd::Zero(2)),
               std::invalid_argument);
}

TEST(MujocoArm, Lifecycle) {
  MujocoArm arm(PaperLinks(), kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0));
  EXPECT_STREQ(arm.backend(), "mujoco");
  EXPECT_EQ(arm.dof(), 2);
  ExpectLifecycle(arm);
}

// MuJoCo's default warning handler prints and appends to MUJOCO_LOG.TXT in the working
// directory; the arm reports the same warning in its status, so the test collects it instead.
std::vector<std::string>* g_warnings = nullptr;
void CollectWarning(const char* text) { g_warnings->push_back(text); }

TEST(MujocoArm, NonFiniteStateFails) {
  std::vector<std::string> warnings;
  g_warnings = &warnings;
  void (*const previous)(const char*) = mju_user_warning;
  mju_user_warning = CollectWarning;
  MujocoArm arm(PaperLinks(), 0.0, Vec2(0.9, -0.5), Vec2(0.0, 0.0));
  for (double torque : {1e9, 1e300}) ExpectNonFiniteFails(arm, torque);
  mju_user_warning = previous;
  g_warnings = nullptr;
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].find("QACC"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[1].find("CTRL"), std::string::npos) << warnings[1];
}

TEST(MujocoArm, SubstepsDivideThePeriod) {
  {
    MujocoArm arm(PaperLinks(), kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0));  // max step 1 ms
    ASSERT_TRUE(arm.configure(kPeriod).ok());
    EXPECT_EQ(arm.substeps(), 1);
    EXPECT_EQ(arm.timestep(), kPeriod);
  }
  {
    MujocoArm arm(PaperLinks(), kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0), 0, 0.5e-3);
    ASSERT_TRUE(arm.configure(kPeriod).ok());
    EXPECT_EQ(arm.substeps(), 2);  // not 3: 1 ms / 0.5 ms is a whole number
    EXPECT_EQ(arm.timestep(), kPeriod / 2);
  }
  {
    MujocoArm arm(PaperLinks(), kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0), 0, 0.4e-3);
    ASSERT_TRUE(arm.configure(kPeriod).ok());
    EXPECT_EQ(arm.substeps(), 3);
    EXPECT_EQ(arm.timestep(), kPeriod / 3);
  }
  {
    MujocoArm arm(PaperLinks(), kG, Vec2(0.9, -0.5), Vec2(0.0, 0.0), 5);
    ASSERT_TRUE(arm.configure(kPeriod).ok());
    EXPECT_EQ(arm.substeps(), 5);
    EXPECT_EQ(arm.timestep(), kPeriod / 5);
  }
}

TEST(MujocoArm, ConfigureReportsMujocoErrors) {
  std::vector<LinkParameters> links = PaperLinks();
  links[1].mass = -1.0;
  MujocoArm arm(links, 0.0, Vec2(0.9, -0.5), Vec2(0.0, 0.0));
  const RobotStatus status = arm.configure(kPeriod);
  EXPECT_EQ(status.code, RobotStatusCode::Failed);
  EXPECT_NE(status.message.find("MuJoCo"), std::string::npos) << status.message;
  std::printf("configure with a negative mass: %s\n", status.message.c_str());
  EXPECT_EQ(arm.activate().code, RobotStatusCode::NotConfigured);
}

// The MJCF as compiled: one unlimited motor of gear 1 per joint, RK4, the given timestep.
TEST(Mjcf, MotorsRk4AndTimestep) {
  const std::string path = ::testing::TempDir() + "sampled_arm_mjcf.xml";
  {
    std::ofstream out(path);
    out << planar_arm_mjcf(PaperLinks(), kG, 0.25e-3);
  }
  char error[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, error, sizeof(error));
  std::remove(path.c_str());
  ASSERT_NE(m, nullptr) << error;
  EXPECT_EQ(m->opt.timestep, 0.25e-3);
  EXPECT_EQ(m->opt.integrator, mjINT_RK4);
  ASSERT_EQ(m->nu, 2);
  for (int j = 0; j < 2; ++j) {
    EXPECT_EQ(m->actuator_trntype[j], mjTRN_JOINT);
    EXPECT_EQ(m->actuator_trnid[2 * j], j);
    EXPECT_EQ(m->actuator_gear[6 * j], 1.0);
    EXPECT_EQ(m->actuator_ctrllimited[j], 0);
    EXPECT_EQ(m->actuator_dyntype[j], mjDYN_NONE);
    EXPECT_EQ(m->actuator_gaintype[j], mjGAIN_FIXED);
    EXPECT_EQ(m->actuator_gainprm[j * mjNGAIN], 1.0);
    EXPECT_EQ(m->actuator_biastype[j], mjBIAS_NONE);
  }
  mj_deleteModel(m);
  EXPECT_THROW(planar_arm_mjcf({}, 0.0, 1e-3), std::invalid_argument);
  EXPECT_THROW(planar_arm_mjcf(PaperLinks(), 0.0, 0.0), std::invalid_argument);
}

// MuJoCo against the analytic arm under tau(t) = [sin t, cos 2t], held per 1 ms period, 1 s.
struct CrossCase {
  double gravity;
  int substeps;
};

class MujocoVsAnalytic : public ::testing::TestWithParam<CrossCase> {};

TEST_P(MujocoVsAnalytic, PositionsAgree) {
  const CrossCase c = GetParam();
  const VectorXd q0 = Vec2(0.9, -0.5), v0 = Vec2(0.0, 0.0);
  AnalyticSampledArm analytic = MakeAnalytic(c.gravity, q0, v0, c.substeps);
  MujocoArm mujoco(PaperLinks(), c.gravity, q0, v0, c.substeps);
  Start(analytic, kPeriod);
  Start(mujoco, kPeriod);
  ASSERT_EQ(mujoco.substeps(), c.substeps);
  double dq = 0.0, dv = 0.0, travel = 0.0;
  JointMeasurement a, b;
  for (int k = 0; k <= 1000; ++k) {
    ASSERT_TRUE(analytic.read(a).ok());
    ASSERT_TRUE(mujoco.read(b).ok());
    ASSERT_EQ(a.sequence, b.sequence);
    ASSERT_EQ(a.stamp, b.stamp);
    dq = std::max(dq, (a.q - b.q).lpNorm<Eigen::Infinity>());
    dv = std::max(dv, (a.v - b.v).lpNorm<Eigen::Infinity>());
    travel = std::max(travel, (a.q - q0).lpNorm<Eigen::Infinity>());
    if (k == 1000) break;
    const double t = k * kPeriod;
    const VectorXd tau = Vec2(std::sin(t), std::cos(2.0 * t));
    ASSERT_TRUE(analytic.write(tau).ok());
    ASSERT_TRUE(mujoco.write(tau).ok());
  }
  std::printf(
      "g = %.2f, %d substeps: max |q_mj - q_an| = %.3e rad, max |v_mj - v_an| = %.3e "
      "rad/s (travel %.3f rad)\n",
      c.gravity, c.substeps, dq, dv, travel);
  // Same RK4 tableau, same physics step, so only rounding separates the two dynamics codes
  // (MuJoCo's CRB/RNE against the closed form). Measured over 1 s (travel 3.3-4.0 rad):
  //   g = 0:    |dq| = 2.2e-16 (1 substep), 8.9e-16 (4);  |dv| = 8.9e-16, 1.8e-15
  //   g = 9.81: |dq| = 2.1e-15 (1 substep), 1.3e-15 (4);  |dv| = 3.2e-14, 2.8e-14
  // Tolerances: about 5x and 3x the largest.
  EXPECT_LT(dq, 1e-14);
  EXPECT_LT(dv, 1e-13);
}

INSTANTIATE_TEST_SUITE_P(PaperArm, MujocoVsAnalytic,
                         ::testing::Values(CrossCase{0.0, 1}, CrossCase{kG, 1}, CrossCase{0.0, 4},
                                           CrossCase{kG, 4}),
                         [](const ::testing::TestParamInfo<CrossCase>& info) {
                           return std::string(info.param.gravity != 0.0 ? "gravity" : "nogravity") +
                                  "_substeps" + std::to_string(info.param.substeps);
                         });

}  // namespace
}  // namespace consensus::plant
