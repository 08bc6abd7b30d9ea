#include "consensus/plant/hardware_settings.hpp"

#include <algorithm>
#include <cmath>

namespace consensus::plant {

int physics_substeps(double period, double max_step) {
  // The slack keeps 1 ms / 0.5 ms at 2 steps rather than 3 despite rounding.
  const double ratio = period / max_step;
  return std::max(1, int(std::ceil(ratio * (1.0 - 1e-12))));
}

const char* backend_name(PlantBackend backend) {
  switch (backend) {
    case PlantBackend::Analytic:
      return "analytic";
    case PlantBackend::Mujoco:
      return "mujoco";
    case PlantBackend::Link:
      return "link";
  }
  return "?";
}

}  // namespace consensus::plant
