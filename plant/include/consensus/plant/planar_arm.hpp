#pragma once
// Planar serial manipulator with n revolute joints: inertia, Coriolis, gravity and the
// linear-in-parameters regressor. Pinocchio-style: an immutable PlanarArmModel (structure),
// a mutable PlanarArmData (workspace, trigonometry of the current configuration) and free
// functions over Eigen types. No allocation happens after the data has been built.
//
// Parameter vector a (the paper's a_d for n = 2, generalised): with the link-space inertia
//   beta_kk = I_k + m_k lc_k^2 + l_k^2 sum_{j>k} m_j,   mu_k = m_k lc_k + l_k sum_{j>k} m_j,
//   beta_kl = l_k mu_l (k < l),
// the joint-space inertia is H_ij = d_max(i,j) + sum_{k<l} beta_kl S^kl_ij cos(q_{k+1}+..+q_l)
// with d_m = sum_{k>=m} beta_kk. The parameters are ordered row by row through the upper
// triangle: d_1, beta_12, ..., beta_1n, d_2, beta_23, ..., d_n; then, when gravity is on,
// mu_1..mu_n. For n = 2 this is exactly SPEC section 1: a = [a1, a2, a3] = [d_1, beta_12, d_2].
#include <Eigen/Core>
#include <vector>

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
struct PlanarArmData {
  explicit PlanarArmData(const PlanarArmModel& model);
  Eigen::VectorXd pair_cos, pair_sin;  ///< cos/sin of the relative angle of each pair
  Eigen::VectorXd link_cos;            ///< cos of the absolute angle of each link (gravity)
  Eigen::VectorXd scratch_a, scratch_b;
};

/// Fills `data` for configuration q. Every function below uses the q given here last.
void update_configuration(const PlanarArmModel& model, PlanarArmData& data,
                          const Eigen::Ref<const Eigen::VectorXd>& q);

/// H(a, q): symmetric, positive definite for physical a.
void inertia(const PlanarArmModel& model, const PlanarArmData& data,
             const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> H);

/// C(a, q, x) y from the Christoffel symbols of the first kind, so that Hdot - 2C is skew
/// symmetric and C(q, x) y = C(q, y) x. `out` must not alias x or y.
void coriolis_product(const PlanarArmModel& model, PlanarArmData& data,
                      const Eigen::Ref<const Eigen::VectorXd>& a,
                      const Eigen::Ref<const Eigen::VectorXd>& x,
                      const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::Ref<Eigen::VectorXd> out);

/// The matrix C(a, q, x) itself (for tests and analysis; the hot path uses the product).
void coriolis_matrix(const PlanarArmModel& model, PlanarArmData& data,
                     const Eigen::Ref<const Eigen::VectorXd>& a,
                     const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::MatrixXd> C);

/// g(a, q); zero without gravity.
void gravity_torque(const PlanarArmModel& model, const PlanarArmData& data,
                    const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> g);

/// Y(q, x, zeta, psi) with Y a = H(a,q) psi + C(a,q,x) zeta + g(a,q) for every a.
void regressor(const PlanarArmModel& model, PlanarArmData& data,
               const Eigen::Ref<const Eigen::VectorXd>& x,
               const Eigen::Ref<const Eigen::VectorXd>& zeta,
               const Eigen::Ref<const Eigen::VectorXd>& psi, Eigen::Ref<Eigen::MatrixXd> Y);

}  // namespace consensus::plant
