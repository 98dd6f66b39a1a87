#pragma once
/// Calibration of assumed inputs against a step wedge (docs/xray.md, "Calibration"): transmissions
/// measured through known thicknesses of the fully dense powder alloy, T_i ± σ_i at t_i, fitted by
/// weighted least squares, χ² = Σ ((R_p(t_i) − T_i)/σ_i)², over the chosen parameters p with GSL's
/// trust-region solver (Levenberg–Marquardt steps, finite-difference Jacobian). The covariance is
/// (JᵀJ)⁻¹ of the σ-weighted residuals at the optimum, not rescaled by χ²/dof (the σ are taken
/// as stated; χ²/dof says whether they are). The take-off angle θ is fitted as 1/sin θ (how it
/// enters the anode's self-absorption), its covariance carried back to degrees to first order.
#include <string>
#include <vector>

#include "layerscope/xray/config.hpp"

namespace layerscope::xray {

struct WedgePoint {
  double thickness_um = 0, transmission = 0, sigma = 0;
  int line = 0;  ///< in the CSV file
};

/// Reads a CSV with the header thickness_um,transmission,sigma ('#' lines skipped). InputError
/// naming the file and line for a bad number, σ ≤ 0, T ≤ 0, a negative thickness or no row.
std::vector<WedgePoint> read_step_wedge(const std::string& path);

/// Parameters a calibration can fit: every budget input (xray/budget.hpp) and "filter.al_um", an
/// added aluminium filter (the "effective filter" standing in for whatever else hardens the beam).
XrayConfig with_parameter(const XrayConfig& c, const std::string& key, double value);
double parameter_value(const XrayConfig& c, const std::string& key);

struct Calibration {
  std::vector<std::string> keys;
  std::vector<double> start, value, sd;
  std::vector<double> covariance;  ///< row-major p × p
  double chi2 = 0;
  std::size_t dof = 0;
  std::vector<double> residual;  ///< (R(t_i) − T_i)/σ_i at the optimum
  std::size_t iterations = 0;
  bool converged = false;
  XrayConfig fitted;
};

/// Fits `keys` from their values in `c`. Throws ConfigError for an unknown or repeated key, and
/// InputError when the wedge has fewer than p + 1 points.
Calibration calibrate(const XrayConfig& c, const std::vector<WedgePoint>& wedge,
                      const std::vector<std::string>& keys);

}  // namespace layerscope::xray
