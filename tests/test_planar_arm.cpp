// Tests of the planar n-link arm model (plant/include/consensus/plant/planar_arm.hpp).
// Everything the model computes from the parameter vector a is checked against quantities
// derived independently here: forward kinematics, the potential energy, the kinetic energy and
// the closed-form n = 2 model of docs/method.md §1.1.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "consensus/plant/planar_arm.hpp"
#include "test_support.hpp"

namespace consensus::plant {
namespace {

using Eigen::MatrixXd;
using Eigen::Vector2d;
using Eigen::VectorXd;
using test_support::RandomLinks;

constexpr double kG = 9.81;

// Scale-aware comparison: |actual - expected|_max <= tol * max(1, |expected|_max).
::testing::AssertionResult NearRel(const MatrixXd& actual, const MatrixXd& expected, double tol) {
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols())
    return ::testing::AssertionFailure() << "size mismatch";
  const double scale = std::max(1.0, expected.cwiseAbs().maxCoeff());
  const double err = (actual - expected).cwiseAbs().maxCoeff();
  if (err <= tol * scale) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "max error " << err << " > " << tol << " * " << scale << "\nactual:\n"
         << actual << "\nexpected:\n"
         << expected;
}

VectorXd RandomVector(std::mt19937& rng, int n, double range) {
  std::uniform_real_distribution<double> u(-range, range);
  VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = u(rng);
  return v;
}

// Independent forward kinematics (y up, gravity along -y): absolute angles theta_k and the
// position / velocity of each link's centre of mass.
struct Kinematics {
  VectorXd theta, theta_dot;
  std::vector<Vector2d> com_pos, com_vel;
};

Kinematics ForwardKinematics(const std::vector<LinkParameters>& links, const VectorXd& q,
                             const VectorXd& qd) {
  const int n = int(links.size());
  Kinematics k;
  k.theta.resize(n);
  k.theta_dot.resize(n);
  Vector2d joint_pos = Vector2d::Zero(), joint_vel = Vector2d::Zero();
  double theta = 0.0, theta_dot = 0.0;
  for (int i = 0; i < n; ++i) {
    theta += q[i];
    theta_dot += qd[i];
    k.theta[i] = theta;
    k.theta_dot[i] = theta_dot;
    const Vector2d dir(std::cos(theta), std::sin(theta));
    const Vector2d dir_dot = theta_dot * Vector2d(-std::sin(theta), std::cos(theta));
    k.com_pos.push_back(joint_pos + links[i].com * dir);
    k.com_vel.push_back(joint_vel + links[i].com * dir_dot);
    joint_pos += links[i].length * dir;
    joint_vel += links[i].length * dir_dot;
  }
  return k;
}

double PotentialEnergy(const std::vector<LinkParameters>& links, double g0, const VectorXd& q) {
  const Kinematics k = ForwardKinematics(links, q, VectorXd::Zero(q.size()));
  double v = 0.0;
  for (std::size_t i = 0; i < links.size(); ++i) v += g0 * links[i].mass * k.com_pos[i].y();
  return v;
}

double KineticEnergy(const std::vector<LinkParameters>& links, const VectorXd& q,
                     const VectorXd& qd) {
  const Kinematics k = ForwardKinematics(links, q, qd);
  double t = 0.0;
  for (std::size_t i = 0; i < links.size(); ++i)
    t += 0.5 * links[i].mass * k.com_vel[i].squaredNorm() +
         0.5 * links[i].inertia * k.theta_dot[i] * k.theta_dot[i];
  return t;
}

// Thin wrappers so tests read as formulas.
struct Arm {
  PlanarArmModel model;
  PlanarArmData data;
  std::vector<LinkParameters> links;
  VectorXd a;
  Arm(int n, double g0, std::vector<LinkParameters> l)
      : model(n, g0), data(model), links(std::move(l)), a(physical_parameters(model, links)) {}
  int n() const { return model.dof(); }
  MatrixXd H(const VectorXd& q) {
    update_configuration(model, data, q);
    MatrixXd out(n(), n());
    inertia(model, data, a, out);
    return out;
  }
  MatrixXd C(const VectorXd& q, const VectorXd& x) {
    update_configuration(model, data, q);
    MatrixXd out(n(), n());
    coriolis_matrix(model, data, a, x, out);
    return out;
  }
  VectorXd Cy(const VectorXd& q, const VectorXd& x, const VectorXd& y) {
    update_configuration(model, data, q);
    VectorXd out(n());
    coriolis_product(model, data, a, x, y, out);
    return out;
  }
  VectorXd g(const VectorXd& q) {
    update_configuration(model, data, q);
    VectorXd out(n());
    gravity_torque(model, data, a, out);
    return out;
  }
  MatrixXd Y(const VectorXd& q, const VectorXd& x, const VectorXd& zeta, const VectorXd& psi) {
    update_configuration(model, data, q);
    MatrixXd out(n(), model.num_parameters());
    regressor(model, data, x, zeta, psi, out);
    return out;
  }
};

// ---------------------------------------------------------------------------------------------
// Parameterised over (number of links, gravity).

class PlanarArmTest : public ::testing::TestWithParam<std::tuple<int, double>> {
 protected:
  int n() const { return std::get<0>(GetParam()); }
  double g0() const { return std::get<1>(GetParam()); }
  // Distinct but fixed seed per parameter set so every case sees different arms.
  std::mt19937 rng_{12345u + 17u * unsigned(std::get<0>(GetParam())) +
                    (std::get<1>(GetParam()) != 0.0 ? 1000u : 0u)};
  static constexpr int kArms = 5;     // random arms per case
  static constexpr int kStates = 20;  // random states per arm
};

TEST_P(PlanarArmTest, ParameterCount) {
  const PlanarArmModel model(n(), g0());
  EXPECT_EQ(model.dof(), n());
  EXPECT_EQ(model.has_gravity(), g0() != 0.0);
  EXPECT_EQ(model.num_parameters(), n() * (n() + 1) / 2 + (g0() != 0.0 ? n() : 0));
  EXPECT_EQ(int(model.pairs().size()), n() * (n() - 1) / 2);
}

// Y a must reproduce the dynamics for the physical a (the adaptive law relies on it) and, since
// Y is linear in a by construction, for any a; check a random non-physical a as well.
TEST_P(PlanarArmTest, RegressorIdentity) {
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    const VectorXd a_random = RandomVector(rng_, arm.model.num_parameters(), 2.0);
    for (int s = 0; s < kStates; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      const VectorXd x = RandomVector(rng_, n(), 3.0);
      const VectorXd zeta = RandomVector(rng_, n(), 3.0);
      const VectorXd psi = RandomVector(rng_, n(), 3.0);
      const MatrixXd Y = arm.Y(q, x, zeta, psi);
      for (const VectorXd& a : {arm.a, a_random}) {
        arm.a = a;
        const VectorXd expected = arm.H(q) * psi + arm.Cy(q, x, zeta) + arm.g(q);
        EXPECT_TRUE(NearRel(Y * a, expected, 1e-12)) << "arm " << arm_i << " state " << s;
      }
      arm.a = physical_parameters(arm.model, arm.links);
    }
  }
}

// Hdot - 2C(q, qd) skew symmetric (passivity), Hdot by central differences of H along qd.
TEST_P(PlanarArmTest, SkewSymmetry) {
  const double h = 1e-6;
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    for (int s = 0; s < kStates; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      const VectorXd qd = RandomVector(rng_, n(), 3.0);
      const MatrixXd Hdot = (arm.H(q + h * qd) - arm.H(q - h * qd)) / (2.0 * h);
      const MatrixXd N = Hdot - 2.0 * arm.C(q, qd);
      EXPECT_TRUE(NearRel(N + N.transpose(), MatrixXd::Zero(n(), n()), 1e-7))
          << "arm " << arm_i << " state " << s;
    }
  }
}

// Skew symmetry and Property 2 together fix C uniquely; additionally check the Lagrangian
// identity C(q,qd) qd = Hdot qd - 1/2 d/dq (qd' H qd), which is what the plant integrates.
TEST_P(PlanarArmTest, CoriolisMatchesLagrangian) {
  const double h = 1e-6;
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    for (int s = 0; s < kStates; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      const VectorXd qd = RandomVector(rng_, n(), 3.0);
      const MatrixXd Hdot = (arm.H(q + h * qd) - arm.H(q - h * qd)) / (2.0 * h);
      VectorXd dT(n());
      for (int i = 0; i < n(); ++i) {
        VectorXd e = VectorXd::Zero(n());
        e[i] = h;
        dT[i] = 0.5 * (qd.dot(arm.H(q + e) * qd) - qd.dot(arm.H(q - e) * qd)) / (2.0 * h);
      }
      EXPECT_TRUE(NearRel(arm.Cy(q, qd, qd), Hdot * qd - dT, 1e-7))
          << "arm " << arm_i << " state " << s;
    }
  }
}

// Property 2: C(q,x) y == C(q,y) x; and the product agrees with the explicit matrix.
TEST_P(PlanarArmTest, CoriolisSymmetryAndProduct) {
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    for (int s = 0; s < kStates; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      const VectorXd x = RandomVector(rng_, n(), 3.0);
      const VectorXd y = RandomVector(rng_, n(), 3.0);
      EXPECT_TRUE(NearRel(arm.Cy(q, x, y), arm.Cy(q, y, x), 1e-12));
      EXPECT_TRUE(NearRel(arm.C(q, x) * y, arm.Cy(q, x, y), 1e-12));
      EXPECT_TRUE(NearRel(arm.C(q, y) * x, arm.Cy(q, x, y), 1e-12));
    }
  }
}

TEST_P(PlanarArmTest, InertiaSymmetricPositiveDefinite) {
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    for (int s = 0; s < 200; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      const MatrixXd H = arm.H(q);
      EXPECT_EQ(H, H.transpose());
      Eigen::SelfAdjointEigenSolver<MatrixXd> eig(H);
      ASSERT_EQ(eig.info(), Eigen::Success);
      EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0) << "q = " << q.transpose();
    }
  }
}

// g = dV/dq with V = g0 sum_k m_k y_com_k from forward kinematics (central differences).
TEST_P(PlanarArmTest, GravityIsPotentialGradient) {
  const double h = 1e-6;
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    for (int s = 0; s < kStates; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      VectorXd grad(n());
      for (int i = 0; i < n(); ++i) {
        VectorXd e = VectorXd::Zero(n());
        e[i] = h;
        grad[i] =
            (PotentialEnergy(arm.links, g0(), q + e) - PotentialEnergy(arm.links, g0(), q - e)) /
            (2.0 * h);
      }
      EXPECT_TRUE(NearRel(arm.g(q), grad, 1e-7)) << "arm " << arm_i << " state " << s;
      if (g0() == 0.0) {
        EXPECT_EQ(arm.g(q), VectorXd::Zero(n()));
      }
    }
  }
}

// 0.5 qd' H qd equals the kinetic energy summed over links from forward kinematics. As a
// quadratic form this pins down every entry of the symmetric H, hence physical_parameters.
TEST_P(PlanarArmTest, KineticEnergyMatchesForwardKinematics) {
  for (int arm_i = 0; arm_i < kArms; ++arm_i) {
    Arm arm(n(), g0(), RandomLinks(rng_, n()));
    for (int s = 0; s < kStates; ++s) {
      const VectorXd q = RandomVector(rng_, n(), M_PI);
      const VectorXd qd = RandomVector(rng_, n(), 3.0);
      const double expected = KineticEnergy(arm.links, q, qd);
      const double actual = 0.5 * qd.dot(arm.H(q) * qd);
      EXPECT_NEAR(actual, expected, 1e-12 * std::max(1.0, std::abs(expected)))
          << "arm " << arm_i << " state " << s;
    }
    // Entry by entry via polarisation: H_ij = T(e_i + e_j) - T(e_i) - T(e_j) for i != j.
    const VectorXd q = RandomVector(rng_, n(), M_PI);
    MatrixXd H_fk(n(), n());
    const MatrixXd I = MatrixXd::Identity(n(), n());
    for (int i = 0; i < n(); ++i)
      for (int j = 0; j < n(); ++j)
        H_fk(i, j) = i == j ? 2.0 * KineticEnergy(arm.links, q, I.col(i))
                            : KineticEnergy(arm.links, q, I.col(i) + I.col(j)) -
                                  KineticEnergy(arm.links, q, I.col(i)) -
                                  KineticEnergy(arm.links, q, I.col(j));
    EXPECT_TRUE(NearRel(arm.H(q), H_fk, 1e-12)) << "arm " << arm_i;
  }
}

INSTANTIATE_TEST_SUITE_P(Links, PlanarArmTest,
                         ::testing::Combine(::testing::Values(1, 2, 3, 4),
                                            ::testing::Values(0.0, kG)),
                         [](const ::testing::TestParamInfo<std::tuple<int, double>>& info) {
                           return "n" + std::to_string(std::get<0>(info.param)) +
                                  (std::get<1>(info.param) != 0.0 ? "_gravity" : "_nogravity");
                         });

// ---------------------------------------------------------------------------------------------
// n = 2: the closed form of docs/method.md §1.1.

VectorXd SpecParameters(const std::vector<LinkParameters>& L) {
  const double m1 = L[0].mass, m2 = L[1].mass, l1 = L[0].length;
  const double lc1 = L[0].com, lc2 = L[1].com, I1 = L[0].inertia, I2 = L[1].inertia;
  VectorXd a(3);
  a << m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2) + I1 + I2, m2 * l1 * lc2, m2 * lc2 * lc2 + I2;
  return a;
}

TEST(PlanarArmSpec, TwoLinkClosedForm) {
  std::mt19937 rng(2024);
  for (int arm_i = 0; arm_i < 10; ++arm_i) {
    Arm arm(2, 0.0, RandomLinks(rng, 2));
    ASSERT_EQ(arm.model.num_parameters(), 3);
    const VectorXd a = SpecParameters(arm.links);
    EXPECT_TRUE(NearRel(arm.a, a, 1e-12));
    const double a1 = a[0], a2 = a[1], a3 = a[2];
    for (int s = 0; s < 20; ++s) {
      const VectorXd q = RandomVector(rng, 2, M_PI);
      const VectorXd qd = RandomVector(rng, 2, 3.0);
      const VectorXd zeta = RandomVector(rng, 2, 3.0);
      const VectorXd psi = RandomVector(rng, 2, 3.0);
      const double c2 = std::cos(q[1]), s2 = std::sin(q[1]);
      MatrixXd H(2, 2), C(2, 2), Y(2, 3);
      H << a1 + 2 * a2 * c2, a3 + a2 * c2, a3 + a2 * c2, a3;
      C << -qd[1], -(qd[0] + qd[1]), qd[0], 0.0;
      C *= a2 * s2;
      Y << psi[0], c2 * (2 * psi[0] + psi[1]) - s2 * (qd[1] * zeta[0] + (qd[0] + qd[1]) * zeta[1]),
          psi[1], 0.0, c2 * psi[0] + s2 * qd[0] * zeta[0], psi[0] + psi[1];
      EXPECT_TRUE(NearRel(arm.H(q), H, 1e-12));
      EXPECT_TRUE(NearRel(arm.C(q, qd), C, 1e-12));
      EXPECT_TRUE(NearRel(arm.Y(q, qd, zeta, psi), Y, 1e-12));
      EXPECT_EQ(arm.g(q), VectorXd::Zero(2));
    }
  }
}

// With gravity the parameters are [a1, a2, a3, mu1, mu2] and g is the textbook two-link term.
TEST(PlanarArmSpec, TwoLinkGravityClosedForm) {
  std::mt19937 rng(77);
  for (int arm_i = 0; arm_i < 10; ++arm_i) {
    Arm arm(2, kG, RandomLinks(rng, 2));
    ASSERT_EQ(arm.model.num_parameters(), 5);
    const auto& L = arm.links;
    const double mu1 = L[0].mass * L[0].com + L[0].length * L[1].mass;
    const double mu2 = L[1].mass * L[1].com;
    VectorXd a(5);
    a << SpecParameters(L), mu1, mu2;
    EXPECT_TRUE(NearRel(arm.a, a, 1e-12));
    const VectorXd q = RandomVector(rng, 2, M_PI);
    const double c1 = std::cos(q[0]), c12 = std::cos(q[0] + q[1]);
    Eigen::Vector2d g(kG * (mu1 * c1 + mu2 * c12), kG * mu2 * c12);
    EXPECT_TRUE(NearRel(arm.g(q), g, 1e-12));
  }
}

TEST(PlanarArmSpec, RobotTable) {
  const PlanarArmModel model(2, 0.0);
  const VectorXd r1 = physical_parameters(
      model, {LinkParameters::uniform_rod(1.0, 1.0), LinkParameters::uniform_rod(0.8, 0.8)});
  const VectorXd r5 = physical_parameters(
      model, {LinkParameters::uniform_rod(1.3, 1.2), LinkParameters::uniform_rod(1.1, 1.0)});
  // docs/method.md §1.3 lists 4 decimals: half a unit in the last place.
  const Eigen::Vector3d r1_spec(1.3040, 0.3200, 0.1707), r5_spec(2.5747, 0.6600, 0.3667);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r1[i], r1_spec[i], 5e-5) << "R1 a" << i + 1;
    EXPECT_NEAR(r5[i], r5_spec[i], 5e-5) << "R5 a" << i + 1;
  }
}

TEST(PlanarArmSpec, UniformRod) {
  const LinkParameters rod = LinkParameters::uniform_rod(1.2, 0.9);
  EXPECT_DOUBLE_EQ(rod.mass, 1.2);
  EXPECT_DOUBLE_EQ(rod.length, 0.9);
  EXPECT_DOUBLE_EQ(rod.com, 0.45);
  EXPECT_DOUBLE_EQ(rod.inertia, 1.2 * 0.81 / 12.0);
}

// ---------------------------------------------------------------------------------------------
// Error handling.

TEST(PlanarArmErrors, InvalidDof) {
  EXPECT_THROW(PlanarArmModel(0, 0.0), std::invalid_argument);
  EXPECT_THROW(PlanarArmModel(-1, kG), std::invalid_argument);
  EXPECT_NO_THROW(PlanarArmModel(1, 0.0));
}

TEST(PlanarArmErrors, WrongNumberOfLinks) {
  const PlanarArmModel model(3, kG);
  const LinkParameters rod = LinkParameters::uniform_rod(1.0, 1.0);
  EXPECT_THROW(physical_parameters(model, {rod, rod}), std::invalid_argument);
  EXPECT_THROW(physical_parameters(model, {rod, rod, rod, rod}), std::invalid_argument);
  EXPECT_THROW(physical_parameters(model, {}), std::invalid_argument);
  EXPECT_NO_THROW(physical_parameters(model, {rod, rod, rod}));
}

}  // namespace
}  // namespace consensus::plant
