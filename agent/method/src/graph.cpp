#include "consensus/graph.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace consensus {

namespace {

// Validated before adjacency_ is built, so a bad size never allocates a matrix.
int checked_size(int num_nodes) {
  if (num_nodes < 1) {
    throw std::invalid_argument("Digraph: number of nodes must be >= 1, got " +
                                std::to_string(num_nodes));
  }
  return num_nodes;
}

void check_index(int index, int n, const char* what) {
  if (index < 0 || index >= n) {
    throw std::invalid_argument(std::string("Digraph: ") + what + " index " +
                                std::to_string(index) + " out of range [0, " +
                                std::to_string(n - 1) + "]");
  }
}

// Nodes reachable from `source` following edge direction (j -> i whenever W(i, j) > 0).
std::vector<bool> reachable_from(const Eigen::MatrixXd& w, int source) {
  const int n = int(w.rows());
  std::vector<bool> seen(n, false);
  std::vector<int> stack{source};
  seen[source] = true;
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    for (int i = 0; i < n; ++i) {
      if (w(i, j) > 0.0 && !seen[i]) {
        seen[i] = true;
        stack.push_back(i);
      }
    }
  }
  return seen;
}

}  // namespace

Digraph::Digraph(int num_nodes)
    : adjacency_(Eigen::MatrixXd::Zero(checked_size(num_nodes), num_nodes)) {}

void Digraph::add_edge(int from, int to, double weight) {
  const int n = size();
  check_index(from, n, "source");
  check_index(to, n, "target");
  if (from == to) {
    throw std::invalid_argument("Digraph: self loop on node " + std::to_string(from) +
                                " is not allowed");
  }
  if (!std::isfinite(weight) || weight <= 0.0) {
    throw std::invalid_argument("Digraph: edge " + std::to_string(from) + " -> " +
                                std::to_string(to) + " needs a finite positive weight, got " +
                                std::to_string(weight));
  }
  if (adjacency_(to, from) != 0.0) {
    throw std::invalid_argument("Digraph: duplicate edge " + std::to_string(from) + " -> " +
                                std::to_string(to));
  }
  adjacency_(to, from) = weight;  // i = to receives from j = from: W(i, j) = w_ij.
}

Eigen::VectorXd Digraph::degrees() const { return adjacency_.rowwise().sum(); }

double Digraph::max_degree() const { return degrees().maxCoeff(); }

Eigen::MatrixXd Digraph::laplacian() const {
  Eigen::MatrixXd l = -adjacency_;
  l.diagonal() = degrees();  // W has a zero diagonal (no self loops).
  return l;
}

std::vector<std::complex<double>> Digraph::laplacian_eigenvalues() const {
  // L is not symmetric for a directed graph, so the general (complex) solver is needed.
  Eigen::EigenSolver<Eigen::MatrixXd> solver(laplacian(), /*computeEigenvectors=*/false);
  if (solver.info() != Eigen::Success) {
    throw std::runtime_error("Digraph: eigenvalue computation of the Laplacian failed");
  }
  const Eigen::VectorXcd& ev = solver.eigenvalues();
  std::vector<std::complex<double>> out(ev.data(), ev.data() + ev.size());
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.real() != b.real() ? a.real() < b.real() : a.imag() < b.imag();
  });
  return out;
}

std::vector<int> Digraph::in_neighbours(int i) const {
  check_index(i, size(), "node");
  std::vector<int> out;
  for (int j = 0; j < size(); ++j) {
    if (adjacency_(i, j) > 0.0) out.push_back(j);
  }
  return out;
}

std::vector<int> Digraph::roots() const {
  // O(N^3) reachability is plenty for the handful of robots in a scenario.
  std::vector<int> out;
  for (int r = 0; r < size(); ++r) {
    const std::vector<bool> seen = reachable_from(adjacency_, r);
    if (std::all_of(seen.begin(), seen.end(), [](bool s) { return s; })) out.push_back(r);
  }
  return out;
}

bool Digraph::strongly_connected() const { return int(roots().size()) == size(); }

std::vector<int> Digraph::strong_components() const {
  const int n = size();
  std::vector<std::vector<bool>> reach(n);
  for (int a = 0; a < n; ++a) reach[a] = reachable_from(adjacency_, a);
  std::vector<int> component(n, -1);
  int next = 0;
  for (int a = 0; a < n; ++a) {
    if (component[a] >= 0) continue;
    for (int b = a; b < n; ++b)
      if (reach[a][b] && reach[b][a]) component[b] = next;
    ++next;
  }
  return component;
}

bool Digraph::on_cycle(int i) const {
  check_index(i, size(), "node");
  const std::vector<int> component = strong_components();
  return std::count(component.begin(), component.end(), component[i]) > 1;
}

Eigen::VectorXd Digraph::left_null_vector() const {
  const std::vector<int> root_set = roots();
  if (root_set.empty()) {
    throw std::logic_error(
        "Digraph::left_null_vector: graph has no directed spanning tree, so the left null space "
        "of L is not one-dimensional and gamma is not unique");
  }
  // The roots form the unique source strongly connected component: a root receives only from
  // other roots (a non-root sender would itself be a root). Hence gamma vanishes exactly off the
  // roots, and on them it is the left null vector of the root subgraph's own Laplacian, which is
  // strictly positive. Solving only there gives exact zeros instead of round-off noise.
  const int m = int(root_set.size());
  const Eigen::MatrixXd l = laplacian();
  Eigen::MatrixXd lr(m, m);
  for (int r = 0; r < m; ++r) {
    for (int c = 0; c < m; ++c) lr(r, c) = l(root_set[r], root_set[c]);
  }
  // Lr has rank m-1 with right null vector 1, so any m-1 of the equations Lr^T g = 0 are
  // independent and 1^T g = 1 is not in their span: replacing one equation by the normalisation
  // yields a nonsingular square system.
  Eigen::MatrixXd a = lr.transpose();
  a.row(m - 1).setOnes();
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m);
  rhs(m - 1) = 1.0;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(a);
  if (!lu.isInvertible()) {
    throw std::logic_error("Digraph::left_null_vector: normalised system is singular");
  }
  Eigen::VectorXd g = lu.solve(rhs);
  for (int r = 0; r < m; ++r) {
    if (std::abs(g(r)) < 1e-12) g(r) = 0.0;  // Round-off only; true entries are > 0.
  }
  g /= g.sum();

  Eigen::VectorXd gamma = Eigen::VectorXd::Zero(size());
  for (int r = 0; r < m; ++r) gamma(root_set[r]) = g(r);
  return gamma;
}

}  // namespace consensus
