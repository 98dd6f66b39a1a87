#pragma once
/// Energy-integrating scintillator detector (docs/physics.md C.5): absorbed energy per incident photon
/// D(E) = E · (1 − exp(−(μ/ρ)(E) ρ t)) (local deposition, no fluorescence escape).
#include "layerscope/xray/material.hpp"

namespace layerscope::xray {

struct Detector {
  Material scintillator;      ///< default CsI, 4.51 g/cm³
  double thickness_um = 600;  ///< scintillator thickness
  double saturation_dn = 65535;
  double response(double e_kev) const;
};

Material csi(double density_g_cm3 = 4.51);

}  // namespace layerscope::xray
