#include "consensus/plant/planar_arm.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace consensus::plant {

LinkParameters LinkParameters::uniform_rod(double mass, double length) {
  return LinkParameters{mass, length, 0.5 * length, mass * length * length / 12.0};
}

PlanarArmModel::PlanarArmModel(int dof, double gravity) : dof_(dof), gravity_(gravity) {
  if (dof < 1)
    throw std::invalid_argument("PlanarArmModel: dof must be >= 1, got " + std::to_string(dof));
  diagonal_index_.resize(dof);
  int index = 0;
  for (int k = 0; k < dof; ++k) {
    diagonal_index_[k] = index++;
    for (int l = k + 1; l < dof; ++l) {
      Pair pair;
      pair.k = k;
      pair.l = l;
      pair.parameter = index++;
      pair.pattern.resize(dof, dof);
      for (int i = 0; i < dof; ++i)
        for (int j = 0; j < dof; ++j)
          pair.pattern(i, j) = double((i <= k && j <= l) + (i <= l && j <= k));
      pairs_.push_back(std::move(pair));
    }
  }
  num_inertial_ = index;
  num_parameters_ = num_inertial_ + (has_gravity() ? dof : 0);
}

Eigen::VectorXd physical_parameters(const PlanarArmModel& model,
                                    const std::vector<LinkParameters>& links) {
  const int n = model.dof();
  if (int(links.size()) != n)
    throw std::invalid_argument("physical_parameters: " + std::to_string(links.size()) +
                                " links for a " + std::to_string(n) + "-joint model");
  // mass_beyond[k] = sum of the masses of the links after k.
  Eigen::VectorXd mass_beyond = Eigen::VectorXd::Zero(n);
  for (int k = n - 2; k >= 0; --k) mass_beyond[k] = mass_beyond[k + 1] + links[k + 1].mass;
  Eigen::VectorXd beta_diag(n), mu(n);
  for (int k = 0; k < n; ++k) {
    const LinkParameters& link = links[k];
    beta_diag[k] =
        link.inertia + link.mass * link.com * link.com + link.length * link.length * mass_beyond[k];
    mu[k] = link.mass * link.com + link.length * mass_beyond[k];
  }
  Eigen::VectorXd a = Eigen::VectorXd::Zero(model.num_parameters());
  double tail = 0.0;
  for (int m = n - 1; m >= 0; --m) {
    tail += beta_diag[m];
    a[model.diagonal_parameter(m)] = tail;
  }
  for (const auto& pair : model.pairs()) a[pair.parameter] = links[pair.k].length * mu[pair.l];
  if (model.has_gravity())
    for (int m = 0; m < n; ++m) a[model.gravity_parameter(m)] = mu[m];
  return a;
}

PlanarArmData::PlanarArmData(const PlanarArmModel& model)
    : pair_cos(Eigen::VectorXd::Zero(model.pairs().size())),
      pair_sin(Eigen::VectorXd::Zero(model.pairs().size())),
      link_cos(Eigen::VectorXd::Zero(model.dof())),
      scratch_a(Eigen::VectorXd::Zero(model.dof())),
      scratch_b(Eigen::VectorXd::Zero(model.dof())) {}

void update_configuration(const PlanarArmModel& model, PlanarArmData& data,
                          const Eigen::Ref<const Eigen::VectorXd>& q) {
  const auto& pairs = model.pairs();
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    double angle = 0.0;  // relative angle of link l to link k: q_{k+1} + ... + q_l
    for (int m = pairs[p].k + 1; m <= pairs[p].l; ++m) angle += q[m];
    data.pair_cos[p] = std::cos(angle);
    data.pair_sin[p] = std::sin(angle);
  }
  if (model.has_gravity()) {
    double absolute = 0.0;
    for (int m = 0; m < model.dof(); ++m) {
      absolute += q[m];
      data.link_cos[m] = std::cos(absolute);
    }
  }
}

void inertia(const PlanarArmModel& model, const PlanarArmData& data,
             const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> H) {
  const int n = model.dof();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) H(i, j) = a[model.diagonal_parameter(std::max(i, j))];
  const auto& pairs = model.pairs();
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const double scale = a[pairs[p].parameter] * data.pair_cos[p];
    const Eigen::MatrixXd& S = pairs[p].pattern;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) H(i, j) += scale * S(i, j);
  }
}

namespace {
// out = S v for the small pattern matrices; plain loops beat Eigen's dynamic-size dispatch here.
void pattern_product(const Eigen::MatrixXd& S, const Eigen::Ref<const Eigen::VectorXd>& v,
                     Eigen::VectorXd& out) {
  const Eigen::Index n = S.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    double sum = 0.0;
    for (Eigen::Index j = 0; j < n; ++j) sum += S(i, j) * v[j];
    out[i] = sum;
  }
}

// One pair's Christoffel contribution to C(q,x)y, per unit beta:
// -1/2 sin(phi) [ (S y)(chi.x) + (S x)(chi.y) - chi (y' S x) ], chi = indicator of (k, l].
template <class Out>
void add_pair_coriolis(const PlanarArmModel::Pair& pair, double scale, double sin_phi,
                       const Eigen::Ref<const Eigen::VectorXd>& x,
                       const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::VectorXd& Sx,
                       Eigen::VectorXd& Sy, Out&& out) {
  pattern_product(pair.pattern, x, Sx);
  pattern_product(pair.pattern, y, Sy);
  double chi_x = 0.0, chi_y = 0.0;
  for (int m = pair.k + 1; m <= pair.l; ++m) {
    chi_x += x[m];
    chi_y += y[m];
  }
  const double ySx = y.dot(Sx);
  const double f = -0.5 * scale * sin_phi;
  for (int i = 0; i < int(out.size()); ++i) {
    const double chi_i = (i > pair.k && i <= pair.l) ? 1.0 : 0.0;
    out[i] += f * (Sy[i] * chi_x + Sx[i] * chi_y - chi_i * ySx);
  }
}
}  // namespace

void coriolis_product(const PlanarArmModel& model, PlanarArmData& data,
                      const Eigen::Ref<const Eigen::VectorXd>& a,
                      const Eigen::Ref<const Eigen::VectorXd>& x,
                      const Eigen::Ref<const Eigen::VectorXd>& y, Eigen::Ref<Eigen::VectorXd> out) {
  out.setZero();
  const auto& pairs = model.pairs();
  for (std::size_t p = 0; p < pairs.size(); ++p)
    add_pair_coriolis(pairs[p], a[pairs[p].parameter], data.pair_sin[p], x, y, data.scratch_a,
                      data.scratch_b, out);
}

void coriolis_matrix(const PlanarArmModel& model, PlanarArmData& data,
                     const Eigen::Ref<const Eigen::VectorXd>& a,
                     const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::MatrixXd> C) {
  const int n = model.dof();
  Eigen::VectorXd unit = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd column(n);
  for (int j = 0; j < n; ++j) {
    unit.setZero();
    unit[j] = 1.0;
    coriolis_product(model, data, a, x, unit, column);
    C.col(j) = column;
  }
}

void gravity_torque(const PlanarArmModel& model, const PlanarArmData& data,
                    const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> g) {
  g.setZero();
  if (!model.has_gravity()) return;
  // g_i = g0 sum_{j>=i} mu_j cos(theta_j): accumulate from the tip inwards.
  double tail = 0.0;
  for (int m = model.dof() - 1; m >= 0; --m) {
    tail += a[model.gravity_parameter(m)] * data.link_cos[m];
    g[m] = model.gravity() * tail;
  }
}

void regressor(const PlanarArmModel& model, PlanarArmData& data,
               const Eigen::Ref<const Eigen::VectorXd>& x,
               const Eigen::Ref<const Eigen::VectorXd>& zeta,
               const Eigen::Ref<const Eigen::VectorXd>& psi, Eigen::Ref<Eigen::MatrixXd> Y) {
  const int n = model.dof();
  Y.setZero();
  // d_m column: (D_m psi)_i with D_m_ij = [max(i,j) = m].
  for (int m = 0; m < n; ++m) {
    const int col = model.diagonal_parameter(m);
    for (int i = 0; i < m; ++i) Y(i, col) = psi[m];
    double head = 0.0;
    for (int j = 0; j <= m; ++j) head += psi[j];
    Y(m, col) = head;
  }
  const auto& pairs = model.pairs();
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    auto column = Y.col(pairs[p].parameter);
    pattern_product(pairs[p].pattern, psi, data.scratch_a);
    column = data.pair_cos[p] * data.scratch_a;
    add_pair_coriolis(pairs[p], 1.0, data.pair_sin[p], x, zeta, data.scratch_a, data.scratch_b,
                      column);
  }
  if (model.has_gravity())
    for (int m = 0; m < n; ++m)
      for (int i = 0; i <= m; ++i)
        Y(i, model.gravity_parameter(m)) = model.gravity() * data.link_cos[m];
}

}  // namespace consensus::plant
