// Tests of the communication-graph algorithms on the two graphs of Wang & Meng's simulation
// section plus hand-made counterexamples. Edges are written receiver <- sender with 1-based robot
// ids, as in the paper's figures; node index = robot id - 1.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

#include "consensus/method/graph.hpp"

using consensus::method::Digraph;

namespace consensus {
namespace {

using Cplx = std::complex<double>;

// {receiver, sender} pairs with 1-based robot ids, all weights 1.
Digraph paper_graph(int n, const std::vector<std::pair<int, int>>& receiver_sender) {
  Digraph g(n);
  for (const auto& [receiver, sender] : receiver_sender) g.add_edge(sender - 1, receiver - 1, 1.0);
  return g;
}

// Case 1: robot 5 is the only root, the graph is not strongly connected.
Digraph case1() { return paper_graph(6, {{1, 5}, {4, 5}, {2, 1}, {2, 6}, {3, 2}, {3, 4}, {6, 3}}); }

// Case 2: strongly connected.
Digraph case2() {
  return paper_graph(6, {{2, 1}, {3, 2}, {4, 3}, {5, 4}, {6, 5}, {1, 6}, {1, 3}, {3, 5}, {6, 2}});
}

void expect_vector_near(const Eigen::VectorXd& actual, const std::vector<double>& expected,
                        double tol) {
  ASSERT_EQ(actual.size(), Eigen::Index(expected.size()));
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_NEAR(actual(Eigen::Index(i)), expected[i], tol) << "entry " << i;
  }
}

void expect_eigenvalues_near(const std::vector<Cplx>& actual, const std::vector<Cplx>& expected,
                             double tol) {
  ASSERT_EQ(actual.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_NEAR(actual[i].real(), expected[i].real(), tol) << "eigenvalue " << i;
    EXPECT_NEAR(actual[i].imag(), expected[i].imag(), tol) << "eigenvalue " << i;
  }
}

// Lemma 1 properties every gamma must satisfy: gamma' L = 0, sum = 1, gamma >= 0.
void expect_valid_left_null_vector(const Digraph& g, const Eigen::VectorXd& gamma) {
  ASSERT_EQ(gamma.size(), g.size());
  EXPECT_LT((gamma.transpose() * g.laplacian()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(gamma.sum(), 1.0, 1e-12);
  EXPECT_GE(gamma.minCoeff(), 0.0);
}

// Lemma 2: every eigenvalue of L lies in the closed disk centred at D with radius D.
void expect_eigenvalues_in_gershgorin_disk(const Digraph& g) {
  const double d = g.max_degree();
  for (const Cplx& lambda : g.laplacian_eigenvalues()) {
    EXPECT_LE(std::abs(lambda - Cplx(d, 0.0)), d + 1e-9) << "lambda = " << lambda;
  }
}

// ---------------------------------------------------------------------------------------------
// Paper case 1

TEST(GraphCase1, AdjacencyMatchesEdges) {
  const Digraph g = case1();
  EXPECT_EQ(g.size(), 6);
  EXPECT_DOUBLE_EQ(g.adjacency()(0, 4), 1.0);  // 1 <- 5
  EXPECT_DOUBLE_EQ(g.adjacency()(4, 0), 0.0);  // not 5 <- 1
  EXPECT_DOUBLE_EQ(g.adjacency().sum(), 7.0);
  EXPECT_DOUBLE_EQ(g.adjacency().diagonal().cwiseAbs().sum(), 0.0);
}

TEST(GraphCase1, Degrees) {
  const Digraph g = case1();
  expect_vector_near(g.degrees(), {1, 2, 2, 1, 0, 1}, 0.0);
  EXPECT_DOUBLE_EQ(g.max_degree(), 2.0);
}

TEST(GraphCase1, LaplacianRowsSumToZero) {
  const Digraph g = case1();
  const Eigen::MatrixXd l = g.laplacian();
  EXPECT_LT(l.rowwise().sum().cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_DOUBLE_EQ(l(1, 1), 2.0);
  EXPECT_DOUBLE_EQ(l(1, 0), -1.0);
  EXPECT_DOUBLE_EQ(l(1, 5), -1.0);
  EXPECT_DOUBLE_EQ(l(4, 4), 0.0);
}

TEST(GraphCase1, InNeighboursAscending) {
  const Digraph g = case1();
  EXPECT_EQ(g.in_neighbours(0), std::vector<int>({4}));
  EXPECT_EQ(g.in_neighbours(1), std::vector<int>({0, 5}));
  EXPECT_EQ(g.in_neighbours(2), std::vector<int>({1, 3}));
  EXPECT_EQ(g.in_neighbours(4), std::vector<int>{});
}

TEST(GraphCase1, OnlyRootIsRobot5) {
  const Digraph g = case1();
  EXPECT_EQ(g.roots(), std::vector<int>({4}));
  EXPECT_TRUE(g.has_spanning_tree());
  EXPECT_FALSE(g.strongly_connected());
}

TEST(GraphCase1, OnlyRobots236FormACycle) {
  // 2 <- 6 <- 3 <- 2 is the only cycle; robots 1, 4, 5 each form their own component.
  const Digraph g = case1();
  EXPECT_EQ(g.strong_components(), std::vector<int>({0, 1, 1, 2, 3, 1}));
  for (int i : {1, 2, 5}) EXPECT_TRUE(g.on_cycle(i)) << "node " << i;
  for (int i : {0, 3, 4}) EXPECT_FALSE(g.on_cycle(i)) << "node " << i;
}

TEST(GraphCase1, LeftNullVectorIsUnitVectorOfRoot) {
  const Digraph g = case1();
  const Eigen::VectorXd gamma = g.left_null_vector();
  expect_valid_left_null_vector(g, gamma);
  expect_vector_near(gamma, {0, 0, 0, 0, 1, 0}, 1e-12);
}

TEST(GraphCase1, LaplacianEigenvalues) {
  const Digraph g = case1();
  expect_eigenvalues_near(g.laplacian_eigenvalues(),
                          {{0, 0}, {0.534, 0}, {1, 0}, {1, 0}, {2.233, -0.793}, {2.233, 0.793}},
                          1e-3);
}

TEST(GraphCase1, EigenvaluesInLemma2Disk) { expect_eigenvalues_in_gershgorin_disk(case1()); }

// ---------------------------------------------------------------------------------------------
// Paper case 2

TEST(GraphCase2, Degrees) {
  const Digraph g = case2();
  expect_vector_near(g.degrees(), {2, 1, 2, 1, 1, 2}, 0.0);
  EXPECT_DOUBLE_EQ(g.max_degree(), 2.0);
}

TEST(GraphCase2, InNeighboursAscending) {
  const Digraph g = case2();
  EXPECT_EQ(g.in_neighbours(0), std::vector<int>({2, 5}));  // 1 <- 3, 1 <- 6
  EXPECT_EQ(g.in_neighbours(2), std::vector<int>({1, 4}));  // 3 <- 2, 3 <- 5
  EXPECT_EQ(g.in_neighbours(5), std::vector<int>({1, 4}));  // 6 <- 2, 6 <- 5
  EXPECT_EQ(g.in_neighbours(3), std::vector<int>({2}));
}

TEST(GraphCase2, StronglyConnectedAndEveryNodeIsRoot) {
  const Digraph g = case2();
  EXPECT_TRUE(g.strongly_connected());
  EXPECT_TRUE(g.has_spanning_tree());
  EXPECT_EQ(g.roots(), std::vector<int>({0, 1, 2, 3, 4, 5}));
}

TEST(GraphCase2, OneComponentEveryNodeOnACycle) {
  const Digraph g = case2();
  EXPECT_EQ(g.strong_components(), std::vector<int>(6, 0));
  for (int i = 0; i < 6; ++i) EXPECT_TRUE(g.on_cycle(i)) << "node " << i;
}

TEST(GraphCase2, LeftNullVectorPositive) {
  const Digraph g = case2();
  const Eigen::VectorXd gamma = g.left_null_vector();
  expect_valid_left_null_vector(g, gamma);
  expect_vector_near(gamma, {0.1111, 0.2222, 0.1667, 0.2222, 0.2222, 0.0556}, 1e-4);
  // Exact values are {2, 4, 3, 4, 4, 1} / 18.
  expect_vector_near(gamma * 18.0, {2, 4, 3, 4, 4, 1}, 1e-12);
  EXPECT_GT(gamma.minCoeff(), 0.0);
}

TEST(GraphCase2, LaplacianEigenvalues) {
  const Digraph g = case2();
  expect_eigenvalues_near(g.laplacian_eigenvalues(),
                          {{0, 0}, {1, 0}, {1.318, 0}, {2, 0}, {2.341, -1.162}, {2.341, 1.162}},
                          1e-3);
}

TEST(GraphCase2, EigenvaluesInLemma2Disk) { expect_eigenvalues_in_gershgorin_disk(case2()); }

// ---------------------------------------------------------------------------------------------
// Hand-made counterexamples

TEST(GraphCounterexample, DisconnectedHasNoSpanningTree) {
  // Two components {1 <- 2} and {3 <- 4}: no node reaches the other component.
  const Digraph g = paper_graph(4, {{1, 2}, {3, 4}});
  EXPECT_TRUE(g.roots().empty());
  EXPECT_FALSE(g.has_spanning_tree());
  EXPECT_FALSE(g.strongly_connected());
  EXPECT_THROW(g.left_null_vector(), std::logic_error);
  expect_eigenvalues_in_gershgorin_disk(g);
}

TEST(GraphCounterexample, TwoCycleFeedingThirdHasTwoRoots) {
  // 1 <-> 2, 3 <- 2: robots 1 and 2 reach everything, robot 3 reaches nobody.
  const Digraph g = paper_graph(3, {{1, 2}, {2, 1}, {3, 2}});
  EXPECT_EQ(g.roots(), std::vector<int>({0, 1}));
  EXPECT_TRUE(g.has_spanning_tree());
  EXPECT_FALSE(g.strongly_connected());
  const Eigen::VectorXd gamma = g.left_null_vector();
  expect_valid_left_null_vector(g, gamma);
  expect_vector_near(gamma, {0.5, 0.5, 0.0}, 1e-12);
  EXPECT_EQ(gamma(2), 0.0);  // exactly zero off the roots
}

TEST(GraphCounterexample, DirectedChainHasOneRoot) {
  // 1 -> 2 -> 3 -> 4.
  const Digraph g = paper_graph(4, {{2, 1}, {3, 2}, {4, 3}});
  EXPECT_EQ(g.roots(), std::vector<int>({0}));
  EXPECT_TRUE(g.has_spanning_tree());
  EXPECT_FALSE(g.strongly_connected());
  expect_vector_near(g.left_null_vector(), {1, 0, 0, 0}, 1e-12);
  expect_eigenvalues_near(g.laplacian_eigenvalues(), {{0, 0}, {1, 0}, {1, 0}, {1, 0}}, 1e-4);
}

TEST(GraphCounterexample, ComponentsOfTwoCyclesJoinedOneWay) {
  // {1 <-> 2} -> {3 <-> 4} -> 5: three components, numbered by their smallest node.
  const Digraph g = paper_graph(5, {{1, 2}, {2, 1}, {3, 2}, {3, 4}, {4, 3}, {5, 4}});
  EXPECT_EQ(g.strong_components(), std::vector<int>({0, 0, 1, 1, 2}));
  EXPECT_TRUE(g.on_cycle(0));
  EXPECT_TRUE(g.on_cycle(3));
  EXPECT_FALSE(g.on_cycle(4));
  EXPECT_THROW(g.on_cycle(5), std::invalid_argument);
}

TEST(GraphCounterexample, SingleNode) {
  const Digraph g(1);
  EXPECT_EQ(g.size(), 1);
  EXPECT_EQ(g.roots(), std::vector<int>({0}));
  EXPECT_TRUE(g.has_spanning_tree());
  EXPECT_TRUE(g.strongly_connected());
  expect_vector_near(g.left_null_vector(), {1.0}, 0.0);
  EXPECT_DOUBLE_EQ(g.max_degree(), 0.0);
  EXPECT_TRUE(g.in_neighbours(0).empty());
  const std::vector<Cplx> ev = g.laplacian_eigenvalues();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0], Cplx(0.0, 0.0));
}

TEST(GraphCounterexample, WeightedDegreesAndLeftNullVector) {
  // 1 <-(2.5)- 2, 1 <-(0.5)- 3, 2 <-(1.5)- 1, 3 <-(4)- 2.
  Digraph g(3);
  g.add_edge(1, 0, 2.5);
  g.add_edge(2, 0, 0.5);
  g.add_edge(0, 1, 1.5);
  g.add_edge(1, 2, 4.0);
  EXPECT_DOUBLE_EQ(g.adjacency()(0, 1), 2.5);
  expect_vector_near(g.degrees(), {3.0, 1.5, 4.0}, 1e-15);
  EXPECT_DOUBLE_EQ(g.max_degree(), 4.0);
  EXPECT_DOUBLE_EQ(g.laplacian()(0, 2), -0.5);
  EXPECT_TRUE(g.strongly_connected());
  const Eigen::VectorXd gamma = g.left_null_vector();
  expect_valid_left_null_vector(g, gamma);
  EXPECT_GT(gamma.minCoeff(), 0.0);
  expect_eigenvalues_in_gershgorin_disk(g);
}

// ---------------------------------------------------------------------------------------------
// Input validation

TEST(GraphValidation, ConstructorRejectsNonPositiveSize) {
  EXPECT_THROW(Digraph(0), std::invalid_argument);
  EXPECT_THROW(Digraph(-3), std::invalid_argument);
}

TEST(GraphValidation, AddEdgeRejectsSelfLoop) {
  Digraph g(3);
  EXPECT_THROW(g.add_edge(1, 1, 1.0), std::invalid_argument);
}

TEST(GraphValidation, AddEdgeRejectsOutOfRangeIndex) {
  Digraph g(3);
  EXPECT_THROW(g.add_edge(-1, 0, 1.0), std::invalid_argument);
  EXPECT_THROW(g.add_edge(0, 3, 1.0), std::invalid_argument);
  EXPECT_THROW(g.add_edge(3, 0, 1.0), std::invalid_argument);
}

TEST(GraphValidation, AddEdgeRejectsBadWeight) {
  Digraph g(3);
  EXPECT_THROW(g.add_edge(0, 1, 0.0), std::invalid_argument);
  EXPECT_THROW(g.add_edge(0, 1, -1.0), std::invalid_argument);
  EXPECT_THROW(g.add_edge(0, 1, std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_THROW(g.add_edge(0, 1, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_DOUBLE_EQ(g.adjacency().cwiseAbs().sum(), 0.0);  // rejected edges leave no trace
}

TEST(GraphValidation, AddEdgeRejectsDuplicate) {
  Digraph g(3);
  g.add_edge(0, 1, 1.0);
  EXPECT_THROW(g.add_edge(0, 1, 2.0), std::invalid_argument);
  EXPECT_DOUBLE_EQ(g.adjacency()(1, 0), 1.0);
  g.add_edge(1, 0, 1.0);  // the reverse direction is a different edge
  EXPECT_DOUBLE_EQ(g.adjacency()(0, 1), 1.0);
}

TEST(GraphValidation, InNeighboursRejectsOutOfRangeIndex) {
  const Digraph g(2);
  EXPECT_THROW(g.in_neighbours(2), std::invalid_argument);
  EXPECT_THROW(g.in_neighbours(-1), std::invalid_argument);
}

// The graph searches (Tarjan's components, roots from the condensation) against the
// definitions, by brute-force reachability, on random graphs of every density.
std::vector<bool> reaches(const Digraph& g, int source) {
  std::vector<bool> seen(std::size_t(g.size()), false);
  std::vector<int> stack{source};
  seen[std::size_t(source)] = true;
  while (!stack.empty()) {
    const int j = stack.back();
    stack.pop_back();
    for (int i = 0; i < g.size(); ++i)
      if (g.adjacency()(i, j) > 0.0 && !seen[std::size_t(i)]) {
        seen[std::size_t(i)] = true;
        stack.push_back(i);
      }
  }
  return seen;
}

TEST(Digraph, GraphSearchesMatchReachabilityOnRandomGraphs) {
  std::mt19937 random(12);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + int(random() % 25);
    const double density = double(random() % 100) / 100.0 * 3.0 / n;
    Digraph g(n);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        if (i != j && double(random() % 1000) / 1000.0 < density) g.add_edge(j, i, 1.0);
    std::vector<std::vector<bool>> reach;
    for (int a = 0; a < n; ++a) reach.push_back(reaches(g, a));
    std::vector<int> roots;
    for (int a = 0; a < n; ++a)
      if (std::all_of(reach[std::size_t(a)].begin(), reach[std::size_t(a)].end(),
                      [](bool b) { return b; }))
        roots.push_back(a);
    EXPECT_EQ(g.roots(), roots) << "trial " << trial;
    EXPECT_EQ(g.strongly_connected(), int(roots.size()) == n) << "trial " << trial;
    const std::vector<int> component = g.strong_components();
    int next = 0;
    for (int a = 0; a < n; ++a) {
      // Numbered in the order of their smallest node.
      bool first = true;
      for (int b = 0; b < a; ++b)
        if (component[std::size_t(b)] == component[std::size_t(a)]) first = false;
      if (first) {
        EXPECT_EQ(component[std::size_t(a)], next++) << "trial " << trial;
      }
      for (int b = 0; b < n; ++b)
        EXPECT_EQ(component[std::size_t(a)] == component[std::size_t(b)],
                  reach[std::size_t(a)][std::size_t(b)] && reach[std::size_t(b)][std::size_t(a)])
            << "trial " << trial << " nodes " << a << ", " << b;
    }
  }
}

// Above 500 roots gamma comes from a sparse solve: still gamma' L = 0, sum 1, positive.
TEST(Digraph, LeftNullVectorOfALargeSparseGraph) {
  const int n = 1200;
  Digraph g(n);
  std::mt19937 random(3);
  for (int i = 0; i < n; ++i) g.add_edge(i, (i + 1) % n, 1.0 + double(random() % 4));
  for (int k = 0; k < n / 2; ++k) {
    const int from = int(random() % n), to = int(random() % n);
    if (from != to && g.adjacency()(to, from) == 0.0) g.add_edge(from, to, 0.5);
  }
  const Eigen::VectorXd gamma = g.left_null_vector();
  EXPECT_NEAR(gamma.sum(), 1.0, 1e-12);
  EXPECT_GT(gamma.minCoeff(), 0.0);
  EXPECT_LT((gamma.transpose() * g.laplacian()).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace consensus
