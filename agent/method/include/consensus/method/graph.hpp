#pragma once
// Weighted directed communication graph. Convention of the paper: w_ij > 0 iff agent i
// receives from agent j (edge j -> i). Nodes are dense indices 0..N-1; scenario robot ids are
// mapped to indices by the caller.
#include <Eigen/Core>
#include <complex>
#include <vector>

namespace consensus::method {

class Digraph {
 public:
  explicit Digraph(int num_nodes);

  /// Adds edge from -> to with weight w > 0 (so W(to, from) = w). Throws std::invalid_argument
  /// on a self loop, an index out of range, a non-positive or non-finite weight, or a duplicate.
  void add_edge(int from, int to, double weight);

  int size() const { return int(adjacency_.rows()); }
  /// W(i, j) = w_ij, the weight with which i receives from j.
  const Eigen::MatrixXd& adjacency() const { return adjacency_; }
  /// d_i = sum_j w_ij (the paper calls it the out-degree of node i).
  Eigen::VectorXd degrees() const;
  /// D = max_i d_i (Lemma 2).
  double max_degree() const;
  /// L = diag(d) - W.
  Eigen::MatrixXd laplacian() const;
  /// Eigenvalues of L, sorted by real part then imaginary part.
  std::vector<std::complex<double>> laplacian_eigenvalues() const;

  /// In-neighbours of i (the j with w_ij > 0), ascending.
  std::vector<int> in_neighbours(int i) const;
  /// Roots: nodes from which every node can be reached along directed edges.
  std::vector<int> roots() const;
  bool has_spanning_tree() const { return !roots().empty(); }
  bool strongly_connected() const;
  /// Strongly connected component of every node: c[a] == c[b] iff a and b reach each other.
  /// Components are numbered 0, 1, ... in the order of their smallest node.
  std::vector<int> strong_components() const;
  /// True iff some directed cycle passes through i (its component has another node).
  bool on_cycle(int i) const;

  /// gamma >= 0 with gamma' L = 0 and sum(gamma) = 1 (Lemma 1). Requires a spanning tree
  /// (throws std::logic_error otherwise); positive everywhere iff strongly connected.
  Eigen::VectorXd left_null_vector() const;

 private:
  Eigen::MatrixXd adjacency_;
};

}  // namespace consensus::method
