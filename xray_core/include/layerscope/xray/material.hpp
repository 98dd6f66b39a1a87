#pragma once
/// Materials as element mass fractions plus a density (e.g. the powder lot's certificate).
/// Mass attenuation by the mixture rule (μ/ρ) = Σ w_el (μ/ρ)_el with the elemental total cross
/// section including coherent scattering, xraylib's CS_Total (cm²/g).
#include <string>
#include <vector>

namespace layerscope::xray {

struct ElementFraction {
  std::string symbol;
  int z = 0;
  double mass_fraction = 0;
};

struct Material {
  std::string name;
  std::vector<ElementFraction> elements;
  double density_g_cm3 = 0;

  /// (μ/ρ)(E) in cm²/g at photon energy E (keV).
  double mass_attenuation_cm2_g(double e_kev) const;
  /// μ(E) in 1/cm.
  double linear_attenuation_per_cm(double e_kev) const {
    return mass_attenuation_cm2_g(e_kev) * density_g_cm3;
  }
  /// K and L absorption edges (keV) of the constituent elements.
  std::vector<double> edges_kev() const;
};

/// Builds and validates a material. `where` names the config key in messages. Throws ConfigError
/// for an unknown element, a fraction ≤ 0, fractions not summing to 1 within ±1e-3, or a density
/// ≤ 0.
Material make_material(const std::string& where, const std::string& name,
                       const std::vector<std::pair<std::string, double>>& fractions,
                       double density_g_cm3);
/// A pure element at its xraylib density (g/cm³) unless `density_g_cm3` > 0.
Material pure_element(const std::string& where, const std::string& symbol,
                      double density_g_cm3 = 0);

/// Elemental (μ/ρ) from xraylib (cm²/g); throws ConfigError outside xraylib's range.
double element_mass_attenuation_cm2_g(int z, double e_kev);
int atomic_number(const std::string& where, const std::string& symbol);

}  // namespace layerscope::xray
