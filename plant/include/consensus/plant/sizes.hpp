#pragma once
// Compile-time sizes of the arm kernels. Every kernel is one template over the joint count N:
// N = Eigen::Dynamic is the general path (any n, sizes from the model), a fixed N gives Eigen
// fixed-size types, unrolled loops and no heap. For N = 2 the arm's kernels are the two-joint
// ones written out (consensus/plant/two_joint_lanes.hpp), the general path's floating-point
// operations in its order: the fixed path is a faster way to the same bits
// (tests/test_sized_kernels.cpp checks it). Which N are fixed is decided here, once per robot.
#include <Eigen/Core>
#include <utility>
#include <variant>

namespace consensus::plant {

template <int N>
struct ArmSizes {
  static_assert(N == Eigen::Dynamic || N >= 1, "joint count");
  static constexpr int pairs = N == Eigen::Dynamic ? Eigen::Dynamic : N * (N - 1) / 2;
  using Vector = Eigen::Matrix<double, N, 1>;
  using Matrix = Eigen::Matrix<double, N, N>;
  using PairVector = Eigen::Matrix<double, pairs, 1>;
  using Regressor = Eigen::Matrix<double, N, Eigen::Dynamic>;  ///< n x num_parameters
  // Parameter types of the kernels. Being nested names, they are never deduced: N comes from
  // the workspace argument (or defaults to Dynamic), so existing dynamic callers are unchanged.
  using VectorIn = Eigen::Ref<const Vector>;
  using VectorOut = Eigen::Ref<Vector>;
  using MatrixIn = Eigen::Ref<const Matrix>;
  using MatrixOut = Eigen::Ref<Matrix>;
  using RegressorOut = Eigen::Ref<Regressor>;
};

/// A workspace template instantiated for every joint count with a fixed-size path (two joints,
/// the paper's arms) and for the general one. Visit it with std::visit.
template <template <int> class Workspace>
using SizedWorkspace = std::variant<Workspace<Eigen::Dynamic>, Workspace<2>>;

/// The workspace for `dof` joints: the fixed-size instantiation where one exists.
template <template <int> class Workspace, class... Args>
SizedWorkspace<Workspace> make_sized_workspace(int dof, Args&&... args) {
  if (dof == 2)
    return SizedWorkspace<Workspace>(std::in_place_index<1>, std::forward<Args>(args)...);
  return SizedWorkspace<Workspace>(std::in_place_index<0>, std::forward<Args>(args)...);
}

}  // namespace consensus::plant
