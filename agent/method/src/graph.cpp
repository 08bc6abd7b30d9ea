#include "consensus/method/graph.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace consensus::method {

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

// out[j]: the nodes that receive from j (edges j -> i, W(i, j) > 0), ascending. One O(N^2)
// scan of the dense matrix; every graph search below is then O(N + E).
std::vector<std::vector<int>> out_lists(const Eigen::MatrixXd& w) {
  const int n = int(w.rows());
  std::vector<std::vector<int>> out(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (w(i, j) > 0.0) out[std::size_t(j)].push_back(i);
  return out;
}

// Tarjan's strongly connected components, iterative (no recursion depth limit at any N).
// Returns a component label per node, in no particular order.
std::vector<int> tarjan_components(const std::vector<std::vector<int>>& out) {
  const int n = int(out.size());
  std::vector<int> index(std::size_t(n), -1), low(std::size_t(n), 0), label(std::size_t(n), -1);
  std::vector<bool> on_stack(std::size_t(n), false);
  std::vector<int> stack;
  std::vector<std::pair<int, std::size_t>> calls;  // node, next out-edge to visit
  int next_index = 0, next_label = 0;
  for (int root = 0; root < n; ++root) {
    if (index[std::size_t(root)] >= 0) continue;
    calls.push_back({root, 0});
    while (!calls.empty()) {
      auto& [v, edge] = calls.back();
      const std::size_t uv = std::size_t(v);
      if (edge == 0 && index[uv] < 0) {
        index[uv] = low[uv] = next_index++;
        stack.push_back(v);
        on_stack[uv] = true;
      }
      if (edge < out[uv].size()) {
        const int w = out[uv][edge++];
        const std::size_t uw = std::size_t(w);
        if (index[uw] < 0) {
          calls.push_back({w, 0});  // invalidates v and edge: they are not used below
        } else if (on_stack[uw]) {
          low[uv] = std::min(low[uv], index[uw]);
        }
        continue;
      }
      if (low[uv] == index[uv]) {
        int w;
        do {
          w = stack.back();
          stack.pop_back();
          on_stack[std::size_t(w)] = false;
          label[std::size_t(w)] = next_label;
        } while (w != v);
        ++next_label;
      }
      const int finished = v;
      calls.pop_back();
      if (!calls.empty()) {
        const std::size_t parent = std::size_t(calls.back().first);
        low[parent] = std::min(low[parent], low[std::size_t(finished)]);
      }
    }
  }
  return label;
}

/// Above this many roots gamma comes from a sparse solve: the dense full-pivoting LU is O(m^3)
/// (6 s for 2000 roots), the graphs of scenarios are sparse. Below it, the dense solve keeps the
/// figures of the paper's scenarios exactly as they were.
constexpr int kMaxRootsForDenseSolve = 500;

// gamma on the roots of a large graph: Lr^T g = 0 with g(m-1) pinned to 1. Lr is the
// Laplacian of a strongly connected graph, an irreducible singular M-matrix, so every proper
// principal submatrix is a nonsingular M-matrix: A x = -b (A: Lr^T without its last row and
// column, b: its last column without the last row) has one solution, and the last equation
// holds with it (rank m-1).
Eigen::VectorXd sparse_root_null_vector(const Eigen::MatrixXd& l, const std::vector<int>& roots) {
  const int m = int(roots.size());
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m - 1);
  for (int c = 0; c < m; ++c)
    for (int r = 0; r < m; ++r) {
      const double value = l(roots[std::size_t(c)], roots[std::size_t(r)]);  // (Lr^T)(r, c)
      if (value == 0.0 || r == m - 1) continue;
      if (c == m - 1)
        rhs(r) = -value;
      else
        entries.emplace_back(r, c, value);
    }
  Eigen::SparseMatrix<double> a(m - 1, m - 1);
  a.setFromTriplets(entries.begin(), entries.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(a);
  if (lu.info() != Eigen::Success)
    throw std::logic_error("Digraph::left_null_vector: the reduced sparse system is singular");
  Eigen::VectorXd g(m);
  g.head(m - 1) = lu.solve(rhs);
  g(m - 1) = 1.0;
  return g;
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
  // A root reaches every node, so the roots are exactly the members of the only strong
  // component that no other component sends to (with two such source components there are none:
  // neither reaches the other).
  const std::vector<int> component = strong_components();
  const int components = 1 + *std::max_element(component.begin(), component.end());
  std::vector<bool> receives(std::size_t(components), false);
  for (int i = 0; i < size(); ++i)
    for (int j = 0; j < size(); ++j)
      if (adjacency_(i, j) > 0.0 && component[std::size_t(i)] != component[std::size_t(j)])
        receives[std::size_t(component[std::size_t(i)])] = true;
  if (std::count(receives.begin(), receives.end(), false) != 1) return {};
  const int source = int(std::find(receives.begin(), receives.end(), false) - receives.begin());
  std::vector<int> out;
  for (int r = 0; r < size(); ++r)
    if (component[std::size_t(r)] == source) out.push_back(r);
  return out;
}

bool Digraph::strongly_connected() const {
  const std::vector<int> component = strong_components();
  return std::all_of(component.begin(), component.end(), [](int c) { return c == 0; });
}

std::vector<int> Digraph::strong_components() const {
  // Renumbered in the order of each component's smallest node.
  const std::vector<int> label = tarjan_components(out_lists(adjacency_));
  std::vector<int> number(label.size(), -1), component(label.size());
  int next = 0;
  for (std::size_t a = 0; a < label.size(); ++a) {
    int& c = number[std::size_t(label[a])];
    if (c < 0) c = next++;
    component[a] = c;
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
  Eigen::VectorXd g;
  if (m > kMaxRootsForDenseSolve) {
    g = sparse_root_null_vector(l, root_set);
  } else {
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
    g = lu.solve(rhs);
  }
  for (int r = 0; r < m; ++r) {
    if (std::abs(g(r)) < 1e-12) g(r) = 0.0;  // Round-off only; true entries are > 0.
  }
  g /= g.sum();

  Eigen::VectorXd gamma = Eigen::VectorXd::Zero(size());
  for (int r = 0; r < m; ++r) gamma(root_set[r]) = g(r);
  return gamma;
}

}  // namespace consensus::method
