#pragma once
// Planar serial manipulator with n revolute joints: inertia, Coriolis, gravity and the
// linear-in-parameters regressor. Pinocchio-style: an immutable PlanarArmModel (structure),
// a mutable PlanarArmData (workspace, trigonometry of the current configuration) and free
// functions over Eigen types. No allocation happens after the data has been built. The functions
// are templates over the joint count N (consensus/plant/sizes.hpp): PlanarArmData is the
// general workspace, PlanarArmDataT<2> the fixed-size one of two-joint arms, whose kernels are
// the written-out two-joint ones (consensus/plant/two_joint_lanes.hpp) that also step two
// robots at once.
//
// Parameter vector a (the paper's a_d for n = 2, generalised): with the link-space inertia
//   beta_kk = I_k + m_k lc_k^2 + l_k^2 sum_{j>k} m_j,   mu_k = m_k lc_k + l_k sum_{j>k} m_j,
//   beta_kl = l_k mu_l (k < l),
// the joint-space inertia is H_ij = d_max(i,j) + sum_{k<l} beta_kl S^kl_ij cos(q_{k+1}+..+q_l)
// with d_m = sum_{k>=m} beta_kk. The parameters are ordered row by row through the upper
// triangle: d_1, beta_12, ..., beta_1n, d_2, beta_23, ..., d_n; then, when gravity is on,
// mu_1..mu_n. For n = 2 this is the paper's a = [a1, a2, a3] = [d_1, beta_12, d_2]
// (docs/method.md §1.2).
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>
#include <vector>

#include "consensus/plant/sizes.hpp"
#include "consensus/plant/two_joint_lanes.hpp"

namespace consensus::plant {

/// Physical description of one link (SI units). The joint axis is at the link's start.
struct LinkParameters {
  double mass = 0.0;     ///< m_k [kg]
  double length = 0.0;   ///< l_k [m], joint to joint
  double com = 0.0;      ///< lc_k [m], joint to centre of mass
  double inertia = 0.0;  ///< I_k [kg m^2] about the centre of mass, perpendicular to the plane

  /// A uniform rod: lc = l/2, I = m l^2 / 12 (the paper's choice).
  static LinkParameters uniform_rod(double mass, double length);
};

/// Index of d_m in a for n joints (the parameters run row by row through the upper triangle).
constexpr int diagonal_parameter_index(int n, int m) { return m * n - m * (m - 1) / 2; }
/// Index of beta_kl (k < l) in a for n joints.
constexpr int pair_parameter_index(int n, int k, int l) {
  return diagonal_parameter_index(n, k) + (l - k);
}
/// Entry (i, j) of the coupling pattern of pair (k, l): S_ij = [i<=k][j<=l] + [i<=l][j<=k].
constexpr double coupling_pattern(int i, int j, int k, int l) {
  return double((i <= k && j <= l) + (i <= l && j <= k));
}

/// Structure of a planar arm: number of joints and gravity. Immutable once built.
class PlanarArmModel {
 public:
  /// `gravity` [m/s^2] acts along -y of the base frame; 0 disables the gravity parameters.
  PlanarArmModel(int dof, double gravity);

  int dof() const { return dof_; }
  double gravity() const { return gravity_; }
  bool has_gravity() const { return gravity_ != 0.0; }
  /// Length of the parameter vector a: n(n+1)/2, plus n with gravity.
  int num_parameters() const { return num_parameters_; }

  /// One off-diagonal inertia term beta_kl (k < l), with its fixed coupling pattern.
  struct Pair {
    int k = 0, l = 0;         ///< link indices, 0-based, k < l
    int parameter = 0;        ///< index of beta_kl in a
    Eigen::MatrixXd pattern;  ///< S_ij = [i<=k][j<=l] + [i<=l][j<=k]
  };
  const std::vector<Pair>& pairs() const { return pairs_; }
  /// Index of d_m in a.
  int diagonal_parameter(int m) const { return diagonal_index_[m]; }
  /// Index of mu_m in a (only with gravity).
  int gravity_parameter(int m) const { return num_inertial_ + m; }

 private:
  int dof_;
  double gravity_;
  int num_inertial_;
  int num_parameters_;
  std::vector<int> diagonal_index_;
  std::vector<Pair> pairs_;
};

/// The true parameter vector a of an arm made of `links` (size must equal model.dof()).
Eigen::VectorXd physical_parameters(const PlanarArmModel& model,
                                    const std::vector<LinkParameters>& links);

/// Workspace: trigonometry of one configuration q. Build once per model, reuse every call.
template <int N>
struct PlanarArmDataT {
  using Sizes = ArmSizes<N>;
  explicit PlanarArmDataT(const PlanarArmModel& model)
      : pair_cos(Sizes::PairVector::Zero(model.dof() * (model.dof() - 1) / 2)),
        pair_sin(Sizes::PairVector::Zero(model.dof() * (model.dof() - 1) / 2)),
        link_cos(Sizes::Vector::Zero(model.dof())),
        scratch_a(Sizes::Vector::Zero(model.dof())),
        scratch_b(Sizes::Vector::Zero(model.dof())),
        configured_q(Sizes::Vector::Zero(model.dof())),
        with_gravity(model.has_gravity()) {}
  /// Joint count: N, or the model's for the general workspace.
  int dof() const { return int(link_cos.size()); }
  /// Whether this trigonometry fits `model`: link_cos is computed only for an arm in gravity.
  bool fits(const PlanarArmModel& model) const {
    return model.dof() == dof() && model.has_gravity() == with_gravity;
  }
  typename Sizes::PairVector pair_cos, pair_sin;  ///< cos/sin of the relative angle of each pair
  typename Sizes::Vector link_cos;                ///< cos of the absolute angle of each link
  typename Sizes::Vector scratch_a, scratch_b;
  typename Sizes::Vector configured_q;  ///< the q of the trigonometry above, once configured
  bool configured = false;
  bool with_gravity;
};
using PlanarArmData = PlanarArmDataT<Eigen::Dynamic>;

/// The two-joint workspace's trigonometry as the two-joint kernels take it.
inline TwoJointTrig<double> two_joint_trig(const PlanarArmDataT<2>& data) {
  return {data.pair_cos[0], data.pair_sin[0], data.link_cos[0], data.link_cos[1]};
}

/// The workspaces of all joint counts with a fixed path, for one arm's trigonometry shared by
/// several evaluators of the same model: within an RK4 stage the plant and the observer both
/// configure the same q, and update_configuration computes it only once.
using ArmConfiguration = SizedWorkspace<PlanarArmDataT>;

/// Fills `data` for configuration q. Every function below uses the q given here last.
/// Nothing is recomputed when q has the very bits of the last call.
template <int N>
void update_configuration(const PlanarArmModel& model, PlanarArmDataT<N>& data,
                          const typename ArmSizes<N>::VectorIn& q) {
  const int n = data.dof();
  // Bitwise (== would take -0.0 for 0.0, whose sine differs in sign).
  if (data.configured &&
      std::memcmp(data.configured_q.data(), q.data(), sizeof(double) * std::size_t(n)) == 0)
    return;
  if constexpr (N == 2) {
    const TwoJointTrig<double> trig = two_joint_configuration(q[0], q[1], model.has_gravity());
    data.pair_cos[0] = trig.pair_cos;
    data.pair_sin[0] = trig.pair_sin;
    if (model.has_gravity()) {
      data.link_cos[0] = trig.link_cos0;
      data.link_cos[1] = trig.link_cos1;
    }
    data.configured_q = q;
    data.configured = true;
    return;
  }
  int p = 0;
  for (int k = 0; k < n; ++k)
    for (int l = k + 1; l < n; ++l, ++p) {
      double angle = 0.0;  // relative angle of link l to link k: q_{k+1} + ... + q_l
      for (int m = k + 1; m <= l; ++m) angle += q[m];
      data.pair_cos[p] = std::cos(angle);
      data.pair_sin[p] = std::sin(angle);
    }
  if (model.has_gravity()) {
    double absolute = 0.0;
    for (int m = 0; m < n; ++m) {
      absolute += q[m];
      data.link_cos[m] = std::cos(absolute);
    }
  }
  data.configured_q = q;
  data.configured = true;
}

/// H(a, q): symmetric, positive definite for physical a.
template <int N>
void inertia(const PlanarArmModel& model, const PlanarArmDataT<N>& data,
             const Eigen::Ref<const Eigen::VectorXd>& a, typename ArmSizes<N>::MatrixOut H) {
  (void)model;
  const int n = data.dof();
  if constexpr (N == 2) {
    const TwoJointMatrix<double> h = two_joint_inertia(a.data(), two_joint_trig(data));
    H(0, 0) = h.m00;
    H(1, 0) = h.m10;
    H(0, 1) = h.m01;
    H(1, 1) = h.m11;
    return;
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) H(i, j) = a[diagonal_parameter_index(n, std::max(i, j))];
  int p = 0;
  for (int k = 0; k < n; ++k)
    for (int l = k + 1; l < n; ++l, ++p) {
      const double scale = a[pair_parameter_index(n, k, l)] * data.pair_cos[p];
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) H(i, j) += scale * coupling_pattern(i, j, k, l);
    }
}

namespace detail {
// out = S v for the pattern of pair (k, l); plain loops beat Eigen's dynamic-size dispatch.
template <class V, class Out>
void pattern_product(int k, int l, const V& v, Out& out) {
  const int n = int(v.size());
  for (int i = 0; i < n; ++i) {
    double sum = 0.0;
    for (int j = 0; j < n; ++j) sum += coupling_pattern(i, j, k, l) * v[j];
    out[i] = sum;
  }
}

// One pair's Christoffel contribution to C(q,x)y, per unit beta:
// -1/2 sin(phi) [ (S y)(chi.x) + (S x)(chi.y) - chi (y' S x) ], chi = indicator of (k, l].
template <class Vec, class Scratch, class Out>
void add_pair_coriolis(int k, int l, double scale, double sin_phi, const Vec& x, const Vec& y,
                       Scratch& Sx, Scratch& Sy, Out&& out) {
  pattern_product(k, l, x, Sx);
  pattern_product(k, l, y, Sy);
  double chi_x = 0.0, chi_y = 0.0;
  for (int m = k + 1; m <= l; ++m) {
    chi_x += x[m];
    chi_y += y[m];
  }
  const double ySx = y.dot(Sx);
  const double f = -0.5 * scale * sin_phi;
  for (int i = 0; i < int(out.size()); ++i) {
    const double chi_i = (i > k && i <= l) ? 1.0 : 0.0;
    out[i] += f * (Sy[i] * chi_x + Sx[i] * chi_y - chi_i * ySx);
  }
}
}  // namespace detail

/// C(a, q, x) y from the Christoffel symbols of the first kind, so that Hdot - 2C is skew
/// symmetric and C(q, x) y = C(q, y) x. `out` must not alias x or y.
template <int N>
void coriolis_product(const PlanarArmModel& model, PlanarArmDataT<N>& data,
                      const Eigen::Ref<const Eigen::VectorXd>& a,
                      const typename ArmSizes<N>::VectorIn& x,
                      const typename ArmSizes<N>::VectorIn& y,
                      typename ArmSizes<N>::VectorOut out) {
  (void)model;
  if constexpr (N == 2) {
    two_joint_coriolis(a.data(), two_joint_trig(data), x[0], x[1], y[0], y[1], out[0], out[1]);
    return;
  }
  const int n = data.dof();
  out.setZero();
  int p = 0;
  for (int k = 0; k < n; ++k)
    for (int l = k + 1; l < n; ++l, ++p)
      detail::add_pair_coriolis(k, l, a[pair_parameter_index(n, k, l)], data.pair_sin[p], x, y,
                                data.scratch_a, data.scratch_b, out);
}

/// The matrix C(a, q, x) itself (for tests and analysis; the hot path uses the product).
void coriolis_matrix(const PlanarArmModel& model, PlanarArmData& data,
                     const Eigen::Ref<const Eigen::VectorXd>& a,
                     const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::MatrixXd> C);

/// g(a, q); zero without gravity.
template <int N>
void gravity_torque(const PlanarArmModel& model, const PlanarArmDataT<N>& data,
                    const Eigen::Ref<const Eigen::VectorXd>& a, typename ArmSizes<N>::VectorOut g) {
  if constexpr (N == 2) {
    two_joint_gravity(a.data(), two_joint_trig(data), model.has_gravity(), model.gravity(), g[0],
                      g[1]);
    return;
  }
  g.setZero();
  if (!model.has_gravity()) return;
  // g_i = g0 sum_{j>=i} mu_j cos(theta_j): accumulate from the tip inwards.
  const int n = data.dof(), first_gravity = diagonal_parameter_index(n, n);
  double tail = 0.0;
  for (int m = n - 1; m >= 0; --m) {
    tail += a[first_gravity + m] * data.link_cos[m];
    g[m] = model.gravity() * tail;
  }
}

/// Y(q, x, zeta, psi) with Y a = H(a,q) psi + C(a,q,x) zeta + g(a,q) for every a.
template <int N>
void regressor(const PlanarArmModel& model, PlanarArmDataT<N>& data,
               const typename ArmSizes<N>::VectorIn& x, const typename ArmSizes<N>::VectorIn& zeta,
               const typename ArmSizes<N>::VectorIn& psi, typename ArmSizes<N>::RegressorOut Y) {
  if constexpr (N == 2) {
    double columns[5][2];  // every entry of Y, as two_joint_regressor writes them
    const bool gravity = model.has_gravity();
    two_joint_regressor(two_joint_trig(data), gravity, model.gravity(), x[0], x[1], zeta[0],
                        zeta[1], psi[0], psi[1], columns);
    for (int col = 0; col < (gravity ? 5 : 3); ++col) {
      Y(0, col) = columns[col][0];
      Y(1, col) = columns[col][1];
    }
    return;
  }
  const int n = data.dof();
  Y.setZero();
  // d_m column: (D_m psi)_i with D_m_ij = [max(i,j) = m].
  for (int m = 0; m < n; ++m) {
    const int col = diagonal_parameter_index(n, m);
    for (int i = 0; i < m; ++i) Y(i, col) = psi[m];
    double head = 0.0;
    for (int j = 0; j <= m; ++j) head += psi[j];
    Y(m, col) = head;
  }
  int p = 0;
  for (int k = 0; k < n; ++k)
    for (int l = k + 1; l < n; ++l, ++p) {
      auto column = Y.col(pair_parameter_index(n, k, l));
      // cos(phi) S psi, each entry scaled as it is summed (not reloaded from a scratch vector
      // stored one entry at a time): pattern_product's operations.
      for (int i = 0; i < n; ++i) {
        double sum = 0.0;
        for (int j = 0; j < n; ++j) sum += coupling_pattern(i, j, k, l) * psi[j];
        column[i] = data.pair_cos[p] * sum;
      }
      detail::add_pair_coriolis(k, l, 1.0, data.pair_sin[p], x, zeta, data.scratch_a,
                                data.scratch_b, column);
    }
  if (model.has_gravity()) {
    const int first_gravity = diagonal_parameter_index(n, n);
    for (int m = 0; m < n; ++m)
      for (int i = 0; i <= m; ++i) Y(i, first_gravity + m) = model.gravity() * data.link_cos[m];
  }
}

// The general path is compiled once, in planar_arm.cpp.
extern template struct PlanarArmDataT<Eigen::Dynamic>;
extern template void update_configuration<Eigen::Dynamic>(
    const PlanarArmModel&, PlanarArmData&, const ArmSizes<Eigen::Dynamic>::VectorIn&);
extern template void inertia<Eigen::Dynamic>(const PlanarArmModel&, const PlanarArmData&,
                                             const Eigen::Ref<const Eigen::VectorXd>&,
                                             ArmSizes<Eigen::Dynamic>::MatrixOut);
extern template void coriolis_product<Eigen::Dynamic>(const PlanarArmModel&, PlanarArmData&,
                                                      const Eigen::Ref<const Eigen::VectorXd>&,
                                                      const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                                      const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                                      ArmSizes<Eigen::Dynamic>::VectorOut);
extern template void gravity_torque<Eigen::Dynamic>(const PlanarArmModel&, const PlanarArmData&,
                                                    const Eigen::Ref<const Eigen::VectorXd>&,
                                                    ArmSizes<Eigen::Dynamic>::VectorOut);
extern template void regressor<Eigen::Dynamic>(const PlanarArmModel&, PlanarArmData&,
                                               const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                               const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                               const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                               ArmSizes<Eigen::Dynamic>::RegressorOut);

}  // namespace consensus::plant
