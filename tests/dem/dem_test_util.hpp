#pragma once
// Helpers shared by the DEM engine's tests: the seed case's material (Ti-6Al-4V, Table S1), sphere
// masses and the seed contact law.
#include <numbers>

#include "layerscope/dem/contact/law.hpp"

namespace layerscope::dem::test {

inline constexpr double kR = 13.4968e-6;  // median Ti-6Al-4V radius (Table S1)
inline constexpr double kRho = 4430.0;
inline constexpr double kPi = std::numbers::pi;

inline double sphere_mass(double r) {
  return kRho * 4.0 / 3.0 * kPi * r * r * r;
}

inline ContactLaw seed_law() {
  ContactLaw law;  // Table S1 defaults: k_N 0.34 N/m, e 0.4, ν 0.342, μ 0.4, μ_R 0.07
  return law;
}

}  // namespace layerscope::dem::test
