#pragma once
/// Tungsten-anode tube spectrum of the Birch–Marshall family (docs/physics.md C.2), filtration (C.4).
///
/// Electrons slow by the Thomson–Whiddington law T² = T0² − C_TW ρx; the thin-target cross
/// section is Kramers' σ ∝ 1/(E T) for E < T (Z² and constants dropped: only the shape matters);
/// photons made at depth x leave at the take-off angle θ and are self-absorbed in the anode:
///   Φ0(E) ∝ ∫_E^{T0} σ(E,T) exp(−(μ/ρ)_W(E) (T0² − T²)/(C_TW sin θ)) (2T/C_TW) dT
///         = (2/(C_TW E)) ∫_E^{T0} exp(−a (T0² − T²)) dT,   a = (μ/ρ)_W(E)/(C_TW sin θ),
/// which is evaluated in closed form with Dawson's integral (GSL). Without absorption it reduces to
/// Kramers' law Φ0 ∝ (T0 − E)/E. W K lines (xpecgen's linear model) are added when T0 exceeds the
/// K edge (69.5 keV): 58.65, 67.244 and 69.067 keV with 0.1639 f, 0.03628 f and 0.01410 f times
/// the bremsstrahlung photons, f = fraction of the bremsstrahlung photons above 74 keV.
#include <optional>
#include <vector>

#include "layerscope/xray/material.hpp"

namespace layerscope::xray {

struct Layer {
  Material material;
  double thickness_um = 0;
};

struct TubeSettings {
  double kv = 50.0;                  ///< tube voltage (kVp): T0 = e·U
  double take_off_angle_deg = 20.0;  ///< between the exit ray and the anode surface
  /// C_TW in keV²·cm²/g; empty: Tucker's tungsten values (5.4e5 at 50 kV … 1.0e6 at 200 kV),
  /// linearly interpolated in kV and held constant outside 50–200 kV.
  std::optional<double> thomson_whiddington_kev2_cm2_g;
  bool self_absorption = true;
  bool characteristic_lines = true;
};

/// Quadrature nodes: ∫ f(E) Φ(E) dE ≈ Σ_k weight_k f(E_k). Continuous part: trapezoid rule on a
/// grid that has every absorption edge as a breakpoint (nodes just below and above); lines are
/// single nodes carrying their photon number.
struct Spectrum {
  std::vector<double> energy_kev;
  std::vector<double> weight;  ///< photons (arbitrary overall scale) per node
  std::vector<bool> is_line;
  double total() const;
};

struct EnergyGridSettings {
  double min_kev = 1.0;
  double step_kev = 0.25;
};

double tucker_c_tw(double kv);

/// Φ0(E): photons per keV (per electron and steradian, up to one constant factor) at E keV.
/// Zero for E ≥ T0.
double tube_intensity(const TubeSettings& tube, double e_kev);

/// Tube output at the anode (before any filter). `edges_kev` are extra breakpoints (the edges of
/// every material the beam meets). Throws ConfigError for kv ≤ 1, a grid starting at or above the
/// tube voltage, a step ≤ 0, or an angle outside (0, 90).
Spectrum tube_spectrum(const TubeSettings& tube, const EnergyGridSettings& grid,
                       const std::vector<double>& edges_kev);

/// Multiplies every node by Π exp(−μ_m(E) d_m).
Spectrum filtered(const Spectrum& s, const std::vector<Layer>& layers);

}  // namespace layerscope::xray
