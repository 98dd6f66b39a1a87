#include "layerscope/xray/detector.hpp"

#include <cmath>

namespace layerscope::xray {

double Detector::response(double e_kev) const {
  const double od = scintillator.linear_attenuation_per_cm(e_kev) * thickness_um * 1e-4;
  return e_kev * (-std::expm1(-od));
}

Material csi(double density_g_cm3) {
  // Mass fractions from the atomic weights of Cs (132.905) and I (126.904).
  const double cs = 132.90545, i = 126.90447;
  return make_material("detector.scintillator", "CsI", {{"Cs", cs / (cs + i)}, {"I", i / (cs + i)}},
                       density_g_cm3);
}

}  // namespace layerscope::xray
