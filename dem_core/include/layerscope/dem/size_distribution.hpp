#pragma once
/// Log-normal particle radii (docs/physics.md A.9): ln R ~ N(ln R_med, σ²), σ the standard
/// deviation of ln R, with cut-offs [R_min, R_max] applied by clamping (4C, default) or by
/// redrawing (truncate). Seeded and reproducible (std::mt19937_64 and libstdc++'s normal sampler).
#include <string>
#include <vector>

namespace layerscope::dem {

enum class CutoffMode { clamp, truncate };

struct LogNormalRadius {
  double median_m = 13.4968e-6;
  double sigma = 0.2253;
  double min_m = 10.1117e-6;
  double max_m = 22e-6;
  CutoffMode mode = CutoffMode::clamp;
  void validate() const;  ///< ConfigError naming the key
  std::vector<double> sample(std::size_t n, unsigned long seed) const;
  /// Radius at cumulative probability p of the uncut distribution.
  double quantile_m(double p) const;
};

/// Least-squares log-normal through measured D10/D50/D90 (diameters, any unit): fits
/// ln D_p = ln D50 + z_p σ at z = Φ⁻¹(p) with GSL's linear least squares. Returns the median
/// diameter and σ; the fitted quantiles are exp(ln D50 + z_p σ).
struct LogNormalFit {
  double median_diameter = 0, sigma = 0;
  double d10 = 0, d50 = 0, d90 = 0;  ///< fitted
};
LogNormalFit fit_lognormal_d10_d50_d90(double d10, double d50, double d90);

}  // namespace layerscope::dem
