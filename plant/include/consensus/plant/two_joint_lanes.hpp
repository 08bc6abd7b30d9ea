#pragma once
// The two-joint arm's kernels over a lane type T (consensus/plant/lanes.hpp): T = double is one
// arm (planar_arm.hpp's and spd_solve.hpp's fixed-size N = 2 path calls these), T = DoublePair
// two arms at once. Each function performs the IEEE operations of its general namesake for
// n = 2 in the same order, written out (the coupling patterns S of pair (0, 1) are 2 1 / 1 0),
// so each lane has the general path's bits; tests/test_two_joint_lanes.cpp checks it.
// Parameters for two joints: a = [d_1, beta_12, d_2] and, in gravity, [mu_1, mu_2].
#include "consensus/plant/lanes.hpp"

namespace consensus::plant {

/// Trigonometry of one configuration (PlanarArmDataT<2>): the pair's relative angle q_2 and,
/// in gravity, the links' absolute angles.
template <class T>
struct TwoJointTrig {
  T pair_cos, pair_sin, link_cos0, link_cos1;
};

/// update_configuration for q = (q0, q1).
template <class T>
TwoJointTrig<T> two_joint_configuration(T q0, T q1, bool gravity) {
  TwoJointTrig<T> trig;
  const T angle = 0.0 + q1;  // summed from 0.0 as the general loop does (-0.0 becomes +0.0)
  trig.pair_cos = per_lane([](double x) { return std::cos(x); }, angle);
  trig.pair_sin = per_lane([](double x) { return std::sin(x); }, angle);
  trig.link_cos0 = trig.link_cos1 = T{} + 0.0;
  if (gravity) {
    const T absolute0 = 0.0 + q0, absolute1 = absolute0 + q1;
    trig.link_cos0 = per_lane([](double x) { return std::cos(x); }, absolute0);
    trig.link_cos1 = per_lane([](double x) { return std::cos(x); }, absolute1);
  }
  return trig;
}

/// A symmetric 2x2 matrix, or the lower triangle of its Cholesky factor.
template <class T>
struct TwoJointMatrix {
  T m00, m10, m01, m11;
};

/// inertia: H(a, q).
template <class T>
TwoJointMatrix<T> two_joint_inertia(const T* a, const TwoJointTrig<T>& trig) {
  const T scale = a[1] * trig.pair_cos;
  return {a[0] + scale * 2.0, a[2] + scale * 1.0, a[2] + scale * 1.0, a[2] + scale * 0.0};
}

/// factor_spd_in_place: H's lower triangle becomes L; the mask holds where H is positive
/// definite (elsewhere L is unspecified).
template <class T>
auto two_joint_factor(TwoJointMatrix<T>& H) {
  const T d0 = H.m00;
  const auto positive0 = d0 > 0.0;
  H.m00 = lane_sqrt(d0);
  H.m10 = H.m10 / H.m00;
  const T d1 = H.m11 - H.m10 * H.m10;
  const auto positive1 = d1 > 0.0;
  H.m11 = lane_sqrt(d1);
  return positive0 & positive1;
}

/// solve_factored: x with L L' x = b.
template <class T>
void two_joint_solve(const TwoJointMatrix<T>& L, T b0, T b1, T& x0, T& x1) {
  const T y0 = b0 / L.m00;
  const T y1 = (b1 - L.m10 * y0) / L.m11;
  x1 = y1 / L.m11;
  x0 = (y0 - L.m10 * x1) / L.m00;
}

/// detail::add_pair_coriolis for the pair (0, 1): adds the Christoffel term of C(q, x) y times
/// `scale` to (out0, out1).
template <class T>
void two_joint_add_coriolis(T scale, T sin_phi, T x0, T x1, T y0, T y1, T& out0, T& out1) {
  const T sx0 = (0.0 + 2.0 * x0) + 1.0 * x1, sx1 = (0.0 + 1.0 * x0) + 0.0 * x1;
  const T sy0 = (0.0 + 2.0 * y0) + 1.0 * y1, sy1 = (0.0 + 1.0 * y0) + 0.0 * y1;
  const T chi_x = 0.0 + x1, chi_y = 0.0 + y1;
  const T ySx = y0 * sx0 + y1 * sx1;
  const T f = -0.5 * scale * sin_phi;
  out0 = out0 + f * (sy0 * chi_x + sx0 * chi_y - 0.0 * ySx);
  out1 = out1 + f * (sy1 * chi_x + sx1 * chi_y - 1.0 * ySx);
}

/// coriolis_product: C(a, q, x) y.
template <class T>
void two_joint_coriolis(const T* a, const TwoJointTrig<T>& trig, T x0, T x1, T y0, T y1, T& out0,
                        T& out1) {
  out0 = out1 = T{} + 0.0;
  two_joint_add_coriolis(a[1], trig.pair_sin, x0, x1, y0, y1, out0, out1);
}

/// gravity_torque: g(a, q) with the gravity constant g0 (a[3], a[4] are mu_1, mu_2).
template <class T>
void two_joint_gravity(const T* a, const TwoJointTrig<T>& trig, bool gravity, T g0, T& out0,
                       T& out1) {
  out0 = out1 = T{} + 0.0;
  if (!gravity) return;
  T tail = 0.0 + a[4] * trig.link_cos1;
  out1 = g0 * tail;
  tail = tail + a[3] * trig.link_cos0;
  out0 = g0 * tail;
}

/// regressor: Y(q, x, zeta, psi), 2 x 3 or (in gravity) 2 x 5, column-major in Y[col][row].
template <class T>
void two_joint_regressor(const TwoJointTrig<T>& trig, bool gravity, T g0, T x0, T x1, T zeta0,
                         T zeta1, T psi0, T psi1, T (*Y)[2]) {
  const T zero = T{} + 0.0;
  const T head0 = 0.0 + psi0;
  Y[0][0] = head0;
  Y[0][1] = zero;
  Y[2][0] = psi1;
  Y[2][1] = head0 + psi1;
  Y[1][0] = trig.pair_cos * ((0.0 + 2.0 * psi0) + 1.0 * psi1);
  Y[1][1] = trig.pair_cos * ((0.0 + 1.0 * psi0) + 0.0 * psi1);
  two_joint_add_coriolis(zero + 1.0, trig.pair_sin, x0, x1, zeta0, zeta1, Y[1][0], Y[1][1]);
  if (gravity) {
    Y[3][0] = g0 * trig.link_cos0;
    Y[3][1] = zero;
    Y[4][0] = Y[4][1] = g0 * trig.link_cos1;
  }
}

}  // namespace consensus::plant
