#pragma once
// Numerical safeguards of docs/method.md §5 (not in the paper): the eigenvalue floor on the
// estimated inertia before the observer inverts it, and the retraction of the parameter
// estimate onto the Property-1 set after every step.
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <vector>

#include "consensus/plant/planar_arm.hpp"
#include "consensus/plant/sizes.hpp"

namespace consensus::method {

/// Smallest and largest eigenvalue of a symmetric matrix (for 2x2 in closed form,
/// docs/method.md §5.1).
template <int N = Eigen::Dynamic>
void symmetric_extreme_eigenvalues(const typename plant::ArmSizes<N>::MatrixIn& H, double& lo,
                                   double& hi) {
  if (H.rows() == 1) {
    lo = hi = H(0, 0);
  } else if (H.rows() == 2) {
    const double mean = 0.5 * (H(0, 0) + H(1, 1));
    const double half_diff = 0.5 * (H(0, 0) - H(1, 1));
    const double radius = std::sqrt(half_diff * half_diff + H(0, 1) * H(0, 1));
    lo = mean - radius;
    hi = mean + radius;
  } else if constexpr (N == Eigen::Dynamic || N > 2) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(H, Eigen::EigenvaluesOnly);
    lo = solver.eigenvalues()[0];
    hi = solver.eigenvalues()[H.rows() - 1];
  }
}

/// Smallest eigenvalue of a symmetric matrix (closed form for 2x2, docs/method.md §5.1).
double symmetric_min_eigenvalue(const Eigen::Ref<const Eigen::MatrixXd>& H);

/// docs/method.md §5.1: if lambda_min(H) < floor, shift H by (floor - lambda_min) I. Returns
/// whether the floor was active.
template <int N = Eigen::Dynamic>
bool apply_eigenvalue_floor(typename plant::ArmSizes<N>::MatrixOut H, double floor) {
  double lo, hi;
  symmetric_extreme_eigenvalues<N>(H, lo, hi);
  if (!(lo < floor)) return false;
  H.diagonal().array() += floor - lo;
  return true;
}

struct RetractionSettings {
  bool enabled = true;
  Eigen::VectorXd center;  ///< a_c: a fixed interior point of the feasible set
  double lambda_lo = 0.015;
  double lambda_hi = 6.0;
  int bisection_iterations = 30;
};

/// The Property-1 set P = { a : lambda_lo I <= H(a, q) <= lambda_hi I for all q }.
/// H depends on q_2..q_n only. For n <= 2 the check configurations {q_2 = 0, q_2 = pi} make the
/// test exact (docs/method.md §5.2: det(H(a,c) - lambda I) is concave in c = cos q_2). For
/// n >= 3 a grid over q_2..q_n is used (a documented approximation: P is then slightly larger
/// than checked).
class Property1Set {
 public:
  Property1Set(const plant::PlanarArmModel& model, double lambda_lo, double lambda_hi);
  bool contains(const Eigen::Ref<const Eigen::VectorXd>& a) const;
  /// Worst margin min(lambda_min - lambda_lo, lambda_hi - lambda_max) over the check set.
  double margin(const Eigen::Ref<const Eigen::VectorXd>& a) const;
  double lambda_lo() const { return lambda_lo_; }
  double lambda_hi() const { return lambda_hi_; }

 private:
  /// The check configurations for N joints (plant/sizes.hpp) and a workspace.
  template <int N>
  struct Checks {
    using Sizes = plant::ArmSizes<N>;
    explicit Checks(const plant::PlanarArmModel& model);
    double margin(const plant::PlanarArmModel& model, const Eigen::Ref<const Eigen::VectorXd>& a,
                  double lambda_lo, double lambda_hi) const;
    std::vector<plant::PlanarArmDataT<N>> configurations;
    mutable typename Sizes::Matrix H;
  };

  plant::PlanarArmModel model_;  // a copy: the set must not depend on its creator's lifetime
  double lambda_lo_, lambda_hi_;
  plant::SizedWorkspace<Checks> checks_;
};

/// docs/method.md §5.2: if a is outside P, replace it by center + theta (a - center) with the
/// largest feasible theta in [0, 1] found by bisection. Returns whether a was changed.
bool retract_parameters(const Property1Set& set, const RetractionSettings& settings,
                        Eigen::Ref<Eigen::VectorXd> a);

}  // namespace consensus::method
