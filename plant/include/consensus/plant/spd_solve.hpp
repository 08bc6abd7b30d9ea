#pragma once
// Solves H x = b for a small symmetric positive definite H (the inertia matrices): a plain
// in-place Cholesky, faster than Eigen's dynamic-size LLT at n = 2..6 and allocation-free.
// A template over the joint count (consensus/plant/sizes.hpp); for N = 2 it is the closed-form
// 2x2 factorisation and solve of consensus/plant/two_joint_lanes.hpp, the very same operations.
#include <Eigen/Core>
#include <cmath>

#include "consensus/plant/sizes.hpp"
#include "consensus/plant/two_joint_lanes.hpp"

namespace consensus::plant {

/// Factorises `H` in place: its lower triangle becomes L with H = L L'. Returns false, leaving
/// H unspecified, when H is not positive definite. Split from the solve so that a caller can
/// start the factorisation's long sqrt/divide chain as soon as H is known, before the
/// right-hand side (the same operations either way).
template <int N = Eigen::Dynamic>
bool factor_spd_in_place(typename ArmSizes<N>::MatrixOut H) {
  if constexpr (N == 2) {
    TwoJointMatrix<double> m{H(0, 0), H(1, 0), H(0, 1), H(1, 1)};
    const bool positive = two_joint_factor(m);
    H(0, 0) = m.m00;
    H(1, 0) = m.m10;
    H(1, 1) = m.m11;
    return positive;
  }
  const Eigen::Index n = H.rows();
  for (Eigen::Index j = 0; j < n; ++j) {
    double diagonal = H(j, j);
    for (Eigen::Index k = 0; k < j; ++k) diagonal -= H(j, k) * H(j, k);
    if (!(diagonal > 0.0)) return false;
    const double pivot = std::sqrt(diagonal);
    H(j, j) = pivot;
    for (Eigen::Index i = j + 1; i < n; ++i) {
      double value = H(i, j);
      for (Eigen::Index k = 0; k < j; ++k) value -= H(i, k) * H(j, k);
      H(i, j) = value / pivot;
    }
  }
  return true;
}

/// Writes x with L L' x = b, L the lower triangle left by factor_spd_in_place.
template <int N = Eigen::Dynamic>
void solve_factored(const typename ArmSizes<N>::MatrixIn& L,
                    const typename ArmSizes<N>::VectorIn& b, typename ArmSizes<N>::VectorOut x) {
  if constexpr (N == 2) {
    two_joint_solve(TwoJointMatrix<double>{L(0, 0), L(1, 0), L(0, 1), L(1, 1)}, b[0], b[1], x[0],
                    x[1]);
    return;
  }
  const Eigen::Index n = L.rows();
  for (Eigen::Index i = 0; i < n; ++i) {  // L y = b
    double value = b[i];
    for (Eigen::Index k = 0; k < i; ++k) value -= L(i, k) * x[k];
    x[i] = value / L(i, i);
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {  // L' x = y
    double value = x[i];
    for (Eigen::Index k = i + 1; k < n; ++k) value -= L(k, i) * x[k];
    x[i] = value / L(i, i);
  }
}

/// Factorises `H` in place (its lower triangle becomes L with H = L L') and writes x.
/// Returns false, leaving x unspecified, when H is not positive definite.
template <int N = Eigen::Dynamic>
bool solve_spd_in_place(typename ArmSizes<N>::MatrixOut H, const typename ArmSizes<N>::VectorIn& b,
                        typename ArmSizes<N>::VectorOut x) {
  if (!factor_spd_in_place<N>(H)) return false;
  solve_factored<N>(H, b, x);
  return true;
}

extern template bool solve_spd_in_place<Eigen::Dynamic>(ArmSizes<Eigen::Dynamic>::MatrixOut,
                                                        const ArmSizes<Eigen::Dynamic>::VectorIn&,
                                                        ArmSizes<Eigen::Dynamic>::VectorOut);

}  // namespace consensus::plant
