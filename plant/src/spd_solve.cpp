#include "consensus/plant/spd_solve.hpp"

#include <cmath>

namespace consensus::plant {

bool solve_spd_in_place(Eigen::Ref<Eigen::MatrixXd> H, const Eigen::Ref<const Eigen::VectorXd>& b,
                        Eigen::Ref<Eigen::VectorXd> x) {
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
  for (Eigen::Index i = 0; i < n; ++i) {  // L y = b
    double value = b[i];
    for (Eigen::Index k = 0; k < i; ++k) value -= H(i, k) * x[k];
    x[i] = value / H(i, i);
  }
  for (Eigen::Index i = n - 1; i >= 0; --i) {  // L' x = y
    double value = x[i];
    for (Eigen::Index k = i + 1; k < n; ++k) value -= H(k, i) * x[k];
    x[i] = value / H(i, i);
  }
  return true;
}

}  // namespace consensus::plant
