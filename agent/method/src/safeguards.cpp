#include "consensus/method/safeguards.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <variant>

namespace consensus::method {

double symmetric_min_eigenvalue(const Eigen::Ref<const Eigen::MatrixXd>& H) {
  double lo, hi;
  symmetric_extreme_eigenvalues(H, lo, hi);
  return lo;
}

Property1Set::Property1Set(const plant::PlanarArmModel& model, double lambda_lo, double lambda_hi)
    : model_(model),
      lambda_lo_(lambda_lo),
      lambda_hi_(lambda_hi),
      checks_(plant::make_sized_workspace<Checks>(model.dof(), model)) {
  if (!(lambda_lo > 0.0) || !(lambda_hi > lambda_lo))
    throw std::invalid_argument("Property1Set: need 0 < lambda_lo < lambda_hi");
}

template <int N>
Property1Set::Checks<N>::Checks(const plant::PlanarArmModel& model)
    : H(Sizes::Matrix::Zero(model.dof(), model.dof())) {
  const int n = model.dof();
  const int free_joints = n - 1;  // H does not depend on q_1
  const int per_joint = n <= 2 ? 2 : 8;
  int count = 1;
  for (int j = 0; j < free_joints; ++j) count *= per_joint;
  typename Sizes::Vector q = Sizes::Vector::Zero(n);
  for (int c = 0; c < count; ++c) {
    int code = c;
    for (int j = 1; j < n; ++j) {
      q[j] = 2.0 * M_PI * double(code % per_joint) / double(per_joint);  // includes 0 and pi
      code /= per_joint;
    }
    plant::PlanarArmDataT<N> data(model);
    plant::update_configuration(model, data, q);
    configurations.push_back(std::move(data));
  }
}

template <int N>
double Property1Set::Checks<N>::margin(const plant::PlanarArmModel& model,
                                       const Eigen::Ref<const Eigen::VectorXd>& a, double lambda_lo,
                                       double lambda_hi) const {
  double worst = std::numeric_limits<double>::infinity();
  for (const auto& data : configurations) {
    plant::inertia(model, data, a, H);
    double lo, hi;
    symmetric_extreme_eigenvalues<N>(H, lo, hi);
    worst = std::min({worst, lo - lambda_lo, lambda_hi - hi});
  }
  return worst;
}

double Property1Set::margin(const Eigen::Ref<const Eigen::VectorXd>& a) const {
  return std::visit(
      [&](const auto& checks) { return checks.margin(model_, a, lambda_lo_, lambda_hi_); },
      checks_);
}

bool Property1Set::contains(const Eigen::Ref<const Eigen::VectorXd>& a) const {
  return margin(a) >= 0.0;
}

bool retract_parameters(const Property1Set& set, const RetractionSettings& settings,
                        Eigen::Ref<Eigen::VectorXd> a) {
  if (!settings.enabled || set.contains(a)) return false;
  const Eigen::VectorXd direction = a - settings.center;
  double feasible = 0.0, infeasible = 1.0;
  for (int i = 0; i < settings.bisection_iterations; ++i) {
    const double mid = 0.5 * (feasible + infeasible);
    if (set.contains(settings.center + mid * direction))
      feasible = mid;
    else
      infeasible = mid;
  }
  a = settings.center + feasible * direction;
  return true;
}

}  // namespace consensus::method
