#include "layerscope/xray/material.hpp"

#include <fmt/format.h>
#include <xraylib.h>

#include <cmath>

#include "layerscope/error.hpp"

namespace layerscope::xray {

namespace {
/// Runs an xraylib call, turning its error object into an exception.
template <class F>
double xrl(F&& call, const std::string& what) {
  xrl_error* err = nullptr;
  const double v = call(&err);
  if (err) {
    const std::string msg = err->message ? err->message : "unknown error";
    xrl_error_free(err);
    throw ConfigError(fmt::format("{}: xraylib: {}", what, msg));
  }
  return v;
}
}  // namespace

int atomic_number(const std::string& where, const std::string& symbol) {
  xrl_error* err = nullptr;
  const int z = SymbolToAtomicNumber(symbol.c_str(), &err);
  if (err) xrl_error_free(err);
  if (z <= 0) {
    throw ConfigError(fmt::format("{}: unknown element '{}' (expected a symbol such as Ti, Al, V)",
                                  where, symbol));
  }
  return z;
}

double element_mass_attenuation_cm2_g(int z, double e_kev) {
  return xrl([&](xrl_error** e) { return CS_Total(z, e_kev, e); },
             fmt::format("CS_Total(Z={}, E={} keV)", z, e_kev));
}

double Material::mass_attenuation_cm2_g(double e_kev) const {
  double mu = 0.0;
  for (const auto& el : elements)
    mu += el.mass_fraction * element_mass_attenuation_cm2_g(el.z, e_kev);
  return mu;
}

std::vector<double> Material::edges_kev() const {
  std::vector<double> edges;
  for (const auto& el : elements) {
    for (int shell : {K_SHELL, L1_SHELL, L2_SHELL, L3_SHELL, M1_SHELL, M2_SHELL, M3_SHELL, M4_SHELL,
                      M5_SHELL}) {
      xrl_error* err = nullptr;
      const double e = EdgeEnergy(el.z, shell, &err);
      if (err) {
        xrl_error_free(err);
        continue;
      }
      if (e > 0.0) edges.push_back(e);
    }
  }
  return edges;
}

Material make_material(const std::string& where, const std::string& name,
                       const std::vector<std::pair<std::string, double>>& fractions,
                       double density_g_cm3) {
  if (fractions.empty()) throw ConfigError(fmt::format("{}: composition is empty", where));
  Material m;
  m.name = name;
  double sum = 0.0;
  for (const auto& [sym, w] : fractions) {
    if (!(w > 0.0) || !std::isfinite(w)) {
      throw ConfigError(fmt::format("{}.{}: mass fraction {}; expected > 0", where, sym, w));
    }
    m.elements.push_back({sym, atomic_number(where, sym), w});
    sum += w;
  }
  if (std::abs(sum - 1.0) > 1e-3) {
    throw ConfigError(
        fmt::format("{}: mass fractions sum to {:.6f}; expected 1 ± 0.001", where, sum));
  }
  if (!(density_g_cm3 > 0.0) || !std::isfinite(density_g_cm3)) {
    throw ConfigError(fmt::format("{}: density {} g/cm³; expected > 0", where, density_g_cm3));
  }
  m.density_g_cm3 = density_g_cm3;
  return m;
}

Material pure_element(const std::string& where, const std::string& symbol, double density_g_cm3) {
  const int z = atomic_number(where, symbol);
  const double rho = density_g_cm3 > 0.0 ? density_g_cm3
                                         : xrl([&](xrl_error** e) { return ElementDensity(z, e); },
                                               fmt::format("{}: density of {}", where, symbol));
  return make_material(where, symbol, {{symbol, 1.0}}, rho);
}

}  // namespace layerscope::xray
