// ObserverController against a hand computation of SPEC section 3, the sign function, the
// safeguards of SPEC 6 and a whole Agent at rest (SPEC 8, agent 5 of case 1).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "consensus/method/agent.hpp"
#include "consensus/method/controller.hpp"
#include "consensus/method/safeguards.hpp"
#include "consensus/plant/analytic_plant.hpp"
#include "consensus/scenario/scenario.hpp"

using consensus::method::Agent;
using consensus::method::ControllerGains;
using consensus::method::ControllerOutput;
using consensus::method::NeighbourInputs;
using consensus::method::ObserverController;
using consensus::method::Property1Set;
using consensus::method::sign_function;
using consensus::method::SignFunction;
using consensus::method::UpdateLaw;

namespace {

using consensus::method::ControllerGains;
using consensus::method::ControllerOutput;
using consensus::method::NeighbourInputs;
using consensus::method::ObserverController;
using consensus::method::SignFunction;
using consensus::method::UpdateLaw;
using consensus::plant::PlanarArmModel;
using Eigen::Matrix2d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Mat23 = Eigen::Matrix<double, 2, 3>;

// ---- Closed forms of SPEC section 1, written out independently of the plant library. ----
Matrix2d H_of(const Vector3d& a, const Vector2d& q) {
  const double c2 = std::cos(q[1]);
  Matrix2d H;
  H << a[0] + 2 * a[1] * c2, a[2] + a[1] * c2, a[2] + a[1] * c2, a[2];
  return H;
}

Matrix2d C_of(const Vector3d& a, const Vector2d& q, const Vector2d& v) {
  Matrix2d C;
  C << -v[1], -(v[0] + v[1]), v[0], 0.0;
  return a[1] * std::sin(q[1]) * C;
}

Mat23 Y_of(const Vector2d& q, const Vector2d& x, const Vector2d& zeta, const Vector2d& psi) {
  const double c2 = std::cos(q[1]), s2 = std::sin(q[1]);
  Mat23 Y;
  Y << psi[0], c2 * (2 * psi[0] + psi[1]) - s2 * (x[1] * zeta[0] + (x[0] + x[1]) * zeta[1]), psi[1],
      0.0, c2 * psi[0] + s2 * x[0] * zeta[0], psi[0] + psi[1];
  return Y;
}

Matrix2d inverse_2x2(const Matrix2d& M) {
  const double det = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
  Matrix2d inv;
  inv << M(1, 1), -M(0, 1), -M(1, 0), M(0, 0);
  return inv / det;
}

// The paper's form of the smooth sign; fine for the small arguments used here.
double paper_sign(double a, double y) { return (1 - std::exp(-a * y)) / (1 + std::exp(-a * y)); }

// Scale-aware comparison: 1e-12 absolute for O(1) values, relative for larger ones.
void expect_close(const Eigen::VectorXd& got, const Eigen::VectorXd& want, const char* what,
                  double tol = 1e-12) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (Eigen::Index i = 0; i < got.size(); ++i)
    EXPECT_NEAR(got[i], want[i], tol * std::max(1.0, std::abs(want[i]))) << what << "[" << i << "]";
}

struct Expected {
  Vector2d qdot_r, qddot_r_hat, tau, dxhat, dvhat;
  Vector3d dahat;
};

ControllerGains test_gains() {
  ControllerGains g;
  g.alpha = 3.0;
  g.K = Vector2d(8.0, 6.0);
  g.Gamma = Vector3d(0.01, 0.02, 0.03);
  g.lambda1 = 4.0;
  g.lambda2 = 200.0;
  g.sign = SignFunction::Smooth;
  g.sign_slope = 200.0;
  g.eigen_floor = 0.005;
  return g;
}

// SPEC section 3, (31) (33) (8) (9) (13) (14) (15)/(36) (12), with the floor of 6.1.
Expected hand_computation(const ControllerGains& g, const Vector2d& q, const Vector2d& xhat,
                          const Vector2d& vhat, const Vector3d& ahat, const std::vector<double>& w,
                          const std::vector<Vector2d>& qj, const std::vector<Vector2d>& vj,
                          bool use_s_bar) {
  Expected e;
  e.qdot_r.setZero();
  e.qddot_r_hat.setZero();
  for (std::size_t j = 0; j < w.size(); ++j) {
    e.qdot_r -= g.alpha * w[j] * (q - qj[j]);
    e.qddot_r_hat -= g.alpha * w[j] * (vhat - vj[j]);
  }
  Vector2d sg;
  for (int k = 0; k < 2; ++k) sg[k] = paper_sign(g.sign_slope, xhat[k] - q[k]);
  const Vector2d s_hat = vhat - e.qdot_r;
  const Vector2d s_bar = s_hat - g.lambda1 * sg;
  const Mat23 Y = Y_of(q, vhat, e.qdot_r, e.qddot_r_hat);
  e.tau = Y * ahat - g.K.cwiseProduct(s_hat);
  e.dahat = -g.Gamma.cwiseProduct(Y.transpose() * (use_s_bar ? s_bar : s_hat));
  e.dxhat = vhat - g.lambda1 * sg;
  Matrix2d Hs = H_of(ahat, q);
  const double p = Hs(0, 0), s = Hs(1, 1), r = Hs(0, 1);
  const double lmin = 0.5 * (p + s) - std::sqrt(0.25 * (p - s) * (p - s) + r * r);
  if (lmin < g.eigen_floor) Hs += (g.eigen_floor - lmin) * Matrix2d::Identity();
  e.dvhat = inverse_2x2(Hs) * (e.tau - C_of(ahat, q, vhat) * vhat) - g.lambda2 * sg;
  return e;
}

// A 2-link robot with two in-neighbours of different weights; x~ inside the boundary layer so
// that the smooth sign is neither 0 nor saturated.
struct TwoNeighbourCase {
  Vector2d q{0.3, 1.4}, xhat{0.3 + 0.004, 1.4 - 0.0025}, vhat{0.4, -0.7};
  Vector3d ahat{1.0, 0.25, 0.15};
  std::vector<double> w{1.0, 0.5};
  std::vector<Vector2d> qj{Vector2d(0.9, -0.5), Vector2d(-1.0, -0.6)};
  std::vector<Vector2d> vj{Vector2d(0.1, 0.2), Vector2d(-0.3, 0.05)};
  NeighbourInputs inputs() const {
    NeighbourInputs in(2, 2);
    for (int j = 0; j < 2; ++j) {
      in.weights[j] = w[j];
      in.q.col(j) = qj[j];
      in.vhat.col(j) = vj[j];
    }
    return in;
  }
};

void expect_matches(const ControllerOutput& out, const Expected& e) {
  expect_close(out.qdot_r, e.qdot_r, "qdot_r");
  expect_close(out.qddot_r_hat, e.qddot_r_hat, "qddot_r_hat");
  expect_close(out.tau, e.tau, "tau");
  expect_close(out.dxhat, e.dxhat, "dxhat");
  expect_close(out.dvhat, e.dvhat, "dvhat");
  expect_close(out.dahat, e.dahat, "dahat");
}

TEST(ObserverController, MatchesHandComputationWithTwoNeighbours) {
  const TwoNeighbourCase c;
  const ControllerGains g = test_gains();
  ObserverController controller(PlanarArmModel(2, 0.0), g);
  ControllerOutput out(controller.model());
  controller.evaluate(c.q, c.xhat, c.vhat, c.ahat, c.inputs(), out);
  const Expected e = hand_computation(g, c.q, c.xhat, c.vhat, c.ahat, c.w, c.qj, c.vj, true);
  expect_matches(out, e);
  EXPECT_FALSE(out.floor_active);

  // Spot values so a shared mistake in both computations cannot hide: (31) by hand.
  EXPECT_NEAR(out.qdot_r[0], -3.0 * ((0.3 - 0.9) + 0.5 * (0.3 + 1.0)), 1e-15);
  EXPECT_NEAR(out.qdot_r[1], -3.0 * ((1.4 + 0.5) + 0.5 * (1.4 + 0.6)), 1e-15);
  // (13): Y_di ahat = Hhat qddot_r_hat + Chat(q, vhat) qdot_r.
  const Vector2d s_hat = c.vhat - e.qdot_r;
  const Vector2d tau_from_model = H_of(c.ahat, c.q) * e.qddot_r_hat +
                                  C_of(c.ahat, c.q, c.vhat) * e.qdot_r - g.K.cwiseProduct(s_hat);
  expect_close(out.tau, tau_from_model, "tau via H, C");
  // The sliding term is really in play: sgn_a(0.004) = tanh(0.4), sgn_a(-0.0025) = -tanh(0.25).
  expect_close(out.dxhat, Vector2d(0.4 - 4.0 * std::tanh(0.4), -0.7 + 4.0 * std::tanh(0.25)),
               "dxhat spot");
}

TEST(ObserverController, UpdateLawVariantUsesSHatInsteadOfSBar) {
  const TwoNeighbourCase c;
  ControllerGains g = test_gains();
  g.update_law = UpdateLaw::ObservedSliding;
  ObserverController hat(PlanarArmModel(2, 0.0), g);
  g.update_law = UpdateLaw::SlidingCorrected;
  ObserverController bar(PlanarArmModel(2, 0.0), g);
  ControllerOutput out_hat(hat.model()), out_bar(bar.model());
  hat.evaluate(c.q, c.xhat, c.vhat, c.ahat, c.inputs(), out_hat);
  bar.evaluate(c.q, c.xhat, c.vhat, c.ahat, c.inputs(), out_bar);
  expect_matches(out_hat, hand_computation(g, c.q, c.xhat, c.vhat, c.ahat, c.w, c.qj, c.vj, false));
  expect_matches(out_bar, hand_computation(g, c.q, c.xhat, c.vhat, c.ahat, c.w, c.qj, c.vj, true));
  // Only the update law differs, by Gamma Y' Lambda1 sgn_a(x~), which is not small here.
  EXPECT_EQ(out_hat.tau, out_bar.tau);
  EXPECT_EQ(out_hat.dvhat, out_bar.dvhat);
  EXPECT_GT((out_hat.dahat - out_bar.dahat).norm(), 1e-3);
  // With x~ = 0 the two laws coincide.
  hat.evaluate(c.q, c.q, c.vhat, c.ahat, c.inputs(), out_hat);
  bar.evaluate(c.q, c.q, c.vhat, c.ahat, c.inputs(), out_bar);
  EXPECT_EQ(out_hat.dahat, out_bar.dahat);
}

TEST(ObserverController, NoNeighboursGivesMinusKVhat) {
  const ControllerGains g = test_gains();
  ObserverController controller(PlanarArmModel(2, 0.0), g);
  ControllerOutput out(controller.model());
  const NeighbourInputs none(2, 0);
  const Vector2d q(0.5, 0.8), vhat(0.3, -0.2);
  const Vector3d ahat(1.0, 0.25, 0.15);
  controller.evaluate(q, q, vhat, ahat, none, out);
  // SPEC 3.1: qdot_r = qddot_r_hat = 0, so Y_di = Y(q, vhat, 0, 0) = 0 and tau = -K vhat.
  EXPECT_EQ(out.qdot_r, Vector2d::Zero().eval());
  EXPECT_EQ(out.qddot_r_hat, Vector2d::Zero().eval());
  EXPECT_DOUBLE_EQ(out.tau[0], -8.0 * 0.3);
  EXPECT_DOUBLE_EQ(out.tau[1], -6.0 * -0.2);
  EXPECT_EQ(out.dahat, Vector3d::Zero().eval());
  const Expected e = hand_computation(g, q, q, vhat, ahat, {}, {}, {}, true);
  expect_matches(out, e);

  // At rest with x~ = 0 everything vanishes exactly: the root of case 1 never moves.
  controller.evaluate(q, q, Vector2d::Zero(), ahat, none, out);
  for (const Eigen::VectorXd* v : {&out.tau, &out.dxhat, &out.dvhat, &out.dahat})
    for (Eigen::Index i = 0; i < v->size(); ++i) EXPECT_EQ((*v)[i], 0.0);
}

TEST(SignFunction, SmoothIsTanhAndThePaperForm) {
  const double a = 200.0;
  for (double y : {-0.05, -0.01, -1e-3, -1e-6, 0.0, 1e-5, 2.5e-3, 0.01, 0.1, 1.0}) {
    const double s = consensus::method::sign_function(SignFunction::Smooth, a, y);
    EXPECT_EQ(s, std::tanh(0.5 * a * y)) << y;
    EXPECT_NEAR(s, paper_sign(a, y), 1e-15) << y;
  }
  // The paper's quotient is inf/inf there; the implementation must saturate instead.
  EXPECT_TRUE(std::isnan(paper_sign(a, -1e6)));
  EXPECT_EQ(consensus::method::sign_function(SignFunction::Smooth, a, -1e6), -1.0);
  EXPECT_EQ(consensus::method::sign_function(SignFunction::Smooth, a, 1e6), 1.0);
  EXPECT_EQ(consensus::method::sign_function(SignFunction::Smooth, a, 0.0), 0.0);
  // Slope matters: a = 50 at y = 0.01 is tanh(0.25).
  EXPECT_DOUBLE_EQ(consensus::method::sign_function(SignFunction::Smooth, 50.0, 0.01),
                   std::tanh(0.25));
}

TEST(SignFunction, ExactSign) {
  using consensus::method::sign_function;
  EXPECT_EQ(sign_function(SignFunction::Exact, 200.0, 0.0), 0.0);
  EXPECT_EQ(sign_function(SignFunction::Exact, 200.0, -0.0), 0.0);
  EXPECT_EQ(sign_function(SignFunction::Exact, 200.0, 1e-300), 1.0);
  EXPECT_EQ(sign_function(SignFunction::Exact, 200.0, -1e-300), -1.0);
  EXPECT_EQ(sign_function(SignFunction::Exact, 200.0, 3.0), 1.0);
  EXPECT_EQ(sign_function(SignFunction::Exact, 200.0, -1e6), -1.0);
}

TEST(EigenvalueFloor, LiftsLambdaMinToTheFloorAndIsInactiveAbove) {
  const double floor = 0.005;
  Eigen::MatrixXd H(2, 2);
  H << 0.8, 0.4, 0.4, 0.15;  // indefinite: lambda_min = 0.475 - sqrt(0.265625) < 0
  const double before = 0.475 - std::sqrt(0.265625);
  EXPECT_NEAR(consensus::method::symmetric_min_eigenvalue(H), before, 1e-15);
  const Eigen::MatrixXd original = H;
  EXPECT_TRUE(consensus::method::apply_eigenvalue_floor(H, floor));
  EXPECT_NEAR(consensus::method::symmetric_min_eigenvalue(H), floor, 1e-15);
  EXPECT_NEAR(H(0, 0) - original(0, 0), floor - before, 1e-15);  // a shift by a multiple of I
  EXPECT_NEAR(H(1, 1) - original(1, 1), floor - before, 1e-15);
  EXPECT_EQ(H(0, 1), original(0, 1));
  EXPECT_EQ(H(1, 0), original(1, 0));

  // Positive definite but below the floor: lifted as well (0.002 -> 0.005, 1 -> 1.003).
  Eigen::MatrixXd thin(2, 2);
  thin << 0.002, 0.0, 0.0, 1.0;
  EXPECT_TRUE(consensus::method::apply_eigenvalue_floor(thin, floor));
  EXPECT_NEAR(thin(0, 0), floor, 1e-15);
  EXPECT_NEAR(thin(1, 1), 1.003, 1e-15);

  Eigen::MatrixXd safe(2, 2);
  safe << 2.0, 0.3, 0.3, 0.5;
  const Eigen::MatrixXd safe_copy = safe;
  EXPECT_FALSE(consensus::method::apply_eigenvalue_floor(safe, floor));
  EXPECT_EQ(safe, safe_copy);
  Eigen::MatrixXd just_above(2, 2);
  just_above << 1.001 * floor, 0.0, 0.0, 1.0;
  EXPECT_FALSE(consensus::method::apply_eigenvalue_floor(just_above, floor));
  EXPECT_EQ(just_above(0, 0), 1.001 * floor);
  // lambda_min == floor: the closed form may round just below it, but any shift is round-off.
  Eigen::MatrixXd at_floor(2, 2);
  at_floor << floor, 0.0, 0.0, 1.0;
  consensus::method::apply_eigenvalue_floor(at_floor, floor);
  EXPECT_NEAR(at_floor(0, 0), floor, 1e-15);
  EXPECT_NEAR(at_floor(1, 1), 1.0, 1e-15);
}

TEST(ObserverController, ReportsTheFloorAndUsesTheFlooredInertia) {
  TwoNeighbourCase c;
  c.q[1] = 0.0;                        // c2 = 1
  c.ahat = Vector3d(0.3, 0.25, 0.15);  // Hhat = [[0.8, 0.4], [0.4, 0.15]]: indefinite
  const ControllerGains g = test_gains();
  ObserverController controller(PlanarArmModel(2, 0.0), g);
  ControllerOutput out(controller.model());
  controller.evaluate(c.q, c.xhat, c.vhat, c.ahat, c.inputs(), out);
  EXPECT_TRUE(out.floor_active);
  expect_matches(out, hand_computation(g, c.q, c.xhat, c.vhat, c.ahat, c.w, c.qj, c.vj, true));
  // Feasible estimate at the same point: inactive again (the flag is reset per evaluation).
  controller.evaluate(c.q, c.xhat, c.vhat, Vector3d(1.0, 0.25, 0.15), c.inputs(), out);
  EXPECT_FALSE(out.floor_active);
}

// The six robots of SPEC section 1 (uniform rods).
struct RobotRow {
  double m1, m2, l1, l2, a1, a2, a3, lambda_min, lambda_max;
};
const RobotRow kRobots[] = {
    {1.0, 0.8, 1.0, 0.8, 1.3040, 0.3200, 0.1707, 0.0440, 2.071},
    {1.2, 1.0, 0.9, 0.7, 1.2973, 0.3150, 0.1633, 0.0420, 2.049},
    {1.5, 0.9, 1.1, 0.9, 1.9370, 0.4455, 0.2430, 0.0711, 3.000},
    {0.9, 0.7, 0.8, 0.6, 0.7240, 0.1680, 0.0840, 0.0228, 1.121},
    {1.3, 1.1, 1.2, 1.0, 2.5747, 0.6600, 0.3667, 0.0897, 4.172},
    {1.1, 0.6, 1.0, 0.7, 1.0647, 0.2100, 0.0980, 0.0327, 1.550},
};

TEST(Property1Set, ContainsTheTrueParametersAndTheCenter) {
  const PlanarArmModel model(2, 0.0);
  const consensus::method::Property1Set set(model, 0.015, 6.0);
  for (const RobotRow& r : kRobots) {
    using consensus::plant::LinkParameters;
    const Eigen::VectorXd a = consensus::plant::physical_parameters(
        model, {LinkParameters::uniform_rod(r.m1, r.l1), LinkParameters::uniform_rod(r.m2, r.l2)});
    EXPECT_NEAR(a[0], r.a1, 5e-5);
    EXPECT_NEAR(a[1], r.a2, 5e-5);
    EXPECT_NEAR(a[2], r.a3, 5e-5);
    EXPECT_TRUE(set.contains(a)) << "robot with m1 = " << r.m1;
    // The lower bound binds (lambda_hi - lambda_max >= 1.8), so margin = lambda_min - lambda_lo
    // and reproduces the SPEC table's min over q2. SPEC 6.2 rounds the smallest margin to
    // 0.008; R4's is 0.0228 - 0.015 = 0.00778, hence 0.0075 here.
    const double margin = set.margin(a);
    EXPECT_NEAR(margin + 0.015, r.lambda_min, 5e-5) << "robot with m1 = " << r.m1;
    EXPECT_GT(margin, 0.0075);
    EXPECT_GE(6.0 - r.lambda_max, 1.8);
  }
  // The common initial estimate / retraction centre: lambda in [0.040, 1.61].
  const Vector3d center(1.0, 0.25, 0.15);
  EXPECT_TRUE(set.contains(center));
  EXPECT_NEAR(set.margin(center) + 0.015, 0.0400, 5e-4);
  // Hhat indefinite at q2 = 0 (det = 0.12 - 0.16 < 0): outside, with a negative margin.
  const Vector3d indefinite(0.3, 0.25, 0.15);
  EXPECT_FALSE(set.contains(indefinite));
  EXPECT_LT(set.margin(indefinite), -0.015);
  // Too heavy: lambda_max(H(a, q2 = 0)) > 6.
  EXPECT_FALSE(set.contains(Vector3d(8.0, 0.25, 0.15)));
}

TEST(Retraction, LeavesFeasibleAloneAndMovesInfeasibleOntoTheBoundary) {
  const PlanarArmModel model(2, 0.0);
  const consensus::method::Property1Set set(model, 0.015, 6.0);
  consensus::method::RetractionSettings settings;
  settings.center = Vector3d(1.0, 0.25, 0.15);

  Eigen::VectorXd feasible = Vector3d(1.3040, 0.3200, 0.1707);
  const Eigen::VectorXd feasible_copy = feasible;
  EXPECT_FALSE(consensus::method::retract_parameters(set, settings, feasible));
  EXPECT_EQ(feasible, feasible_copy);

  for (const Vector3d& start : {Vector3d(0.3, 0.25, 0.15), Vector3d(8.0, 0.25, 0.15),
                                Vector3d(1.0, 0.6, 0.15), Vector3d(0.9, 0.31, 0.11)}) {
    ASSERT_FALSE(set.contains(start)) << start.transpose();
    Eigen::VectorXd a = start;
    EXPECT_TRUE(consensus::method::retract_parameters(set, settings, a)) << start.transpose();
    // On the boundary, from the feasible side (30 bisections: theta within 2^-30).
    const double margin = set.margin(a);
    EXPECT_GE(margin, 0.0) << start.transpose();
    EXPECT_LT(margin, 1e-6) << start.transpose();
    // On the segment from the centre: a - c = theta (start - c), theta in (0, 1).
    const Eigen::VectorXd d = start - settings.center;
    Eigen::Index largest;
    d.cwiseAbs().maxCoeff(&largest);
    const double theta = (a - settings.center)[largest] / d[largest];
    EXPECT_GT(theta, 0.0);
    EXPECT_LT(theta, 1.0);
    expect_close(a - settings.center, theta * d, "segment", 1e-14);
    // And as far out as possible: a little further is infeasible.
    EXPECT_FALSE(set.contains(settings.center + (theta + 1e-6) * d)) << start.transpose();
  }

  settings.enabled = false;
  Eigen::VectorXd outside = Vector3d(0.3, 0.25, 0.15);
  EXPECT_FALSE(consensus::method::retract_parameters(set, settings, outside));
  EXPECT_EQ(outside, Vector3d(0.3, 0.25, 0.15).eval());
}

// SPEC 8: agent 5 in case 1 (root, no neighbours, v(0) = vhat(0) = 0) stays exactly at rest.
TEST(Agent, RootWithoutNeighboursStaysExactlyAtRest) {
  const char* yaml = R"(
name: lonely-root
time: {step: 0.001, horizon: 1.0}
controller: {alpha: 3.0, K: 8.0, Gamma: 0.0, lambda1: 4.0, lambda2: 200.0}
retraction: {enabled: false}
robots:
  - id: 5
    links: [{mass: 1.3, length: 1.2}, {mass: 1.1, length: 1.0}]
    q0: [0.5, 0.8]
    ahat0: [1.0, 0.25, 0.15]
graph: {edges: []}
)";
  const consensus::scenario::Scenario scenario = consensus::scenario::load_scenario_string(yaml);
  ASSERT_EQ(scenario.steps, 1000);
  consensus::method::Agent agent(consensus::scenario::resolve_robot(scenario, 5));
  EXPECT_TRUE(agent.in_neighbours().empty());
  const Vector2d q0(0.5, 0.8);
  for (std::int64_t k = 0; k < scenario.steps; ++k) {
    ASSERT_TRUE(agent.ready());
    const consensus::method::AgentRecord& r = agent.step();
    ASSERT_EQ(r.step, k);
    ASSERT_EQ(r.tau, Vector2d::Zero().eval()) << "step " << k;
    ASSERT_EQ(r.q, q0) << "step " << k;
    ASSERT_EQ(r.qdot, Vector2d::Zero().eval()) << "step " << k;
    ASSERT_EQ(r.vhat, Vector2d::Zero().eval()) << "step " << k;
  }
  EXPECT_EQ(agent.step_index(), 1000);
  const consensus::method::Sample last = agent.sample();
  EXPECT_EQ(last.q, q0);
  EXPECT_EQ(last.vhat, Vector2d::Zero().eval());
  EXPECT_EQ(agent.metrics().peak_torque, 0.0);
  EXPECT_EQ(agent.metrics().retractions, 0);

  // Control: the same robot with v(0) != 0 does move and does apply torque.
  consensus::scenario::Scenario moving = scenario;
  moving.robots[0].v0 = Vector2d(0.1, 0.0);
  consensus::method::Agent mover(consensus::scenario::resolve_robot(moving, 5));
  double peak = 0.0;
  for (int k = 0; k < 100; ++k) peak = std::max(peak, mover.step().tau.norm());
  EXPECT_GT(peak, 0.1);
  EXPECT_GT((mover.sample().q - q0).norm(), 1e-4);
}

// A continuous plant that offers only the seam's plain calls (acceleration, prepare): no
// one-function stage, no trigonometry to share. Its dynamics are the analytic arm's.
class PlainCallsPlant final : public consensus::plant::ContinuousPlant {
 public:
  explicit PlainCallsPlant(const consensus::method::RobotSetup& setup)
      : arm_(setup.model, setup.true_parameters) {}
  int dof() const override { return arm_.dof(); }
  void acceleration(const Eigen::Ref<const Eigen::VectorXd>& q,
                    const Eigen::Ref<const Eigen::VectorXd>& v,
                    const Eigen::Ref<const Eigen::VectorXd>& tau,
                    Eigen::Ref<Eigen::VectorXd> qdd) override {
    arm_.acceleration(q, v, tau, qdd);
  }
  void prepare(const Eigen::Ref<const Eigen::VectorXd>& q) override { arm_.prepare(q); }

 private:
  consensus::plant::AnalyticPlant arm_;
};

// The agent reaches its plant only through the seam (ContinuousPlant::stage): the simulated
// plant's one-function stage with shared trigonometry and any plant behind the plain calls
// give the same bits, step by step, with and without gravity.
TEST(Agent, SimulatedPlantsFusedStageGivesTheBitsOfThePlainSeam) {
  for (const auto& [gravity, ahat0] :
       {std::pair("0.0", "[0.6, 0.2, 0.1]"), std::pair("9.81", "[0.6, 0.2, 0.1, 1.0, 0.5]")}) {
    const std::string yaml = std::string(R"(
name: moving-root
time: {step: 0.001, horizon: 0.5}
gravity: )") + gravity + R"(
controller: {alpha: 3.0, K: 8.0, Gamma: 0.01, lambda1: 4.0, lambda2: 200.0}
retraction: {enabled: false}
robots:
  - id: 5
    links: [{mass: 1.3, length: 1.2}, {mass: 1.1, length: 1.0}]
    q0: [0.5, 0.8]
    v0: [0.4, -0.3]
    ahat0: )" + ahat0 + R"(
graph: {edges: []}
)";
    const consensus::scenario::Scenario scenario = consensus::scenario::load_scenario_string(yaml);
    const consensus::method::RobotSetup setup = consensus::scenario::resolve_robot(scenario, 5);
    consensus::method::Agent simulated(setup),
        plain(setup, std::make_unique<PlainCallsPlant>(setup));
    bool moved = false;
    for (std::int64_t k = 0; k < scenario.steps; ++k) {
      const consensus::method::AgentRecord& a = simulated.step();
      const consensus::method::AgentRecord& b = plain.step();
      for (const auto& [x, y] :
           {std::pair(&a.q, &b.q), std::pair(&a.qdot, &b.qdot), std::pair(&a.vhat, &b.vhat),
            std::pair(&a.tau, &b.tau), std::pair(&a.ahat, &b.ahat)})
        ASSERT_EQ(0, std::memcmp(x->data(), y->data(), sizeof(double) * std::size_t(x->size())))
            << "gravity " << gravity << ", step " << k;
      moved = moved || a.tau.norm() > 0.1;
    }
    EXPECT_TRUE(moved) << "the comparison needs a robot that moves";
    EXPECT_EQ(simulated.metrics().floor_activations, plain.metrics().floor_activations);
  }
}

}  // namespace
