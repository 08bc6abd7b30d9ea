#pragma once
// Helpers shared by the plant tests.
#include <random>
#include <vector>

#include "consensus/plant/planar_arm.hpp"

namespace consensus::plant::test_support {

// Sensible physical ranges: com strictly inside the link, I a fraction of m l^2.
inline std::vector<LinkParameters> RandomLinks(std::mt19937& rng, int n) {
  std::uniform_real_distribution<double> mass(0.3, 3.0), length(0.3, 1.5), frac(0.1, 0.9),
      inertia_frac(0.01, 0.2);
  std::vector<LinkParameters> links(n);
  for (auto& link : links) {
    link.mass = mass(rng);
    link.length = length(rng);
    link.com = frac(rng) * link.length;
    link.inertia = inertia_frac(rng) * link.mass * link.length * link.length;
  }
  return links;
}

}  // namespace consensus::plant::test_support
