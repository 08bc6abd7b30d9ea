#pragma once
// Solves H x = b for a small symmetric positive definite H (the inertia matrices): a plain
// in-place Cholesky, faster than Eigen's dynamic-size LLT at n = 2..6 and allocation-free.
#include <Eigen/Core>

namespace consensus::plant {

/// Factorises `H` in place (its lower triangle becomes L with H = L L') and writes x.
/// Returns false, leaving x unspecified, when H is not positive definite.
bool solve_spd_in_place(Eigen::Ref<Eigen::MatrixXd> H, const Eigen::Ref<const Eigen::VectorXd>& b,
                        Eigen::Ref<Eigen::VectorXd> x);

}  // namespace consensus::plant
