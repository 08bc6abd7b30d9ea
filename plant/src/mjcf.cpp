#include "consensus/plant/mjcf.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace consensus::plant {

std::string planar_arm_mjcf(const std::vector<LinkParameters>& links, double gravity,
                            double timestep) {
  if (links.empty()) throw std::invalid_argument("planar_arm_mjcf: no links");
  if (!(std::isfinite(timestep) && timestep > 0.0))
    throw std::invalid_argument("planar_arm_mjcf: timestep must be finite and > 0");
  std::ostringstream xml;
  xml.precision(17);  // round-trip every double exactly
  xml << "<mujoco model=\"planar_arm\">\n"
      << "  <compiler angle=\"radian\" inertiafromgeom=\"false\" balanceinertia=\"false\"/>\n"
      << "  <option timestep=\"" << timestep << "\" integrator=\"RK4\" gravity=\"0 " << -gravity
      << " 0\">\n"
      << "    <flag contact=\"disable\"/>\n"
      << "  </option>\n"
      << "  <worldbody>\n";
  double x = 0.0;  // each body's origin sits at the previous link's tip
  for (std::size_t k = 0; k < links.size(); ++k) {
    const LinkParameters& L = links[k];
    xml << "    <body name=\"link" << k + 1 << "\" pos=\"" << x << " 0 0\">\n"
        << "      <joint name=\"q" << k + 1
        << "\" type=\"hinge\" axis=\"0 0 1\" pos=\"0 0 0\" damping=\"0\" armature=\"0\""
        << " stiffness=\"0\" frictionloss=\"0\" limited=\"false\"/>\n"
        // Off-plane entries only have to be positive (and satisfy the triangle inequality).
        << "      <inertial pos=\"" << L.com << " 0 0\" mass=\"" << L.mass << "\" diaginertia=\""
        << L.inertia << " " << L.inertia << " " << L.inertia << "\"/>\n";
    x = L.length;
  }
  for (std::size_t k = 0; k < links.size(); ++k) xml << "    </body>\n";
  xml << "  </worldbody>\n  <actuator>\n";
  for (std::size_t k = 0; k < links.size(); ++k)
    xml << "    <motor name=\"tau" << k + 1 << "\" joint=\"q" << k + 1
        << "\" gear=\"1\" ctrllimited=\"false\"/>\n";
  xml << "  </actuator>\n</mujoco>\n";
  return xml.str();
}

}  // namespace consensus::plant
