#pragma once
/// Polychromatic transmission of a powder layer of effective depth t (docs/physics.md C.1):
///   R(t) = Σ_k a_k exp(−μ_k t),   a_k = w_k Φ_k T_f,k D(E_k) / Σ_j (same),
/// with the spectrum after all filters (window, added filters, build platform), the detector
/// weight D, and μ_k the fully dense powder's linear attenuation at E_k. R(0) = 1; R decreases
/// strictly; the effective attenuation μ_eff(t) = −ln R(t)/t falls with t (beam hardening).
#include <vector>

#include "layerscope/xray/detector.hpp"
#include "layerscope/xray/spectrum.hpp"

namespace layerscope::xray {

class ForwardModel {
 public:
  /// `beam` is the spectrum reaching the sample (after window, filters and platform).
  ForwardModel(const Spectrum& beam, const Detector& detector, const Material& powder);
  /// Monochromatic model (one energy): R(t) = exp(−μ t).
  static ForwardModel monochromatic(double mu_per_um);

  double transmission(double t_um) const;
  /// dR/dt (1/µm).
  double dtransmission_dt(double t_um) const;
  /// −d ln R / dt (1/µm): the local slope used for noise propagation.
  double local_attenuation_per_um(double t_um) const;
  /// −ln R(t) / t (1/µm); at t = 0 the limit Σ a_k μ_k.
  double effective_attenuation_per_um(double t_um) const;
  /// Mean energy of the detector-weighted spectrum (keV).
  double mean_energy_kev() const { return mean_energy_kev_; }

  const std::vector<double>& weights() const { return a_; }
  const std::vector<double>& mu_per_um() const { return mu_; }

 private:
  ForwardModel() = default;
  std::vector<double> a_, mu_;
  double mean_energy_kev_ = 0;
};

/// T(d) densely sampled and inverted by monotone (Steffen) interpolation of t against −ln R.
/// Below t = 0 (R > 1, noise) the curve is extended linearly with the slope at 0, so negative
/// depths stay negative (never clipped); above the table's end the slope at the end is used and
/// the pixel is counted as beyond the table.
class DepthLut {
 public:
  DepthLut(const ForwardModel& model, double step_um, double max_um);
  ~DepthLut();
  DepthLut(const DepthLut&) = delete;
  DepthLut& operator=(const DepthLut&) = delete;

  /// Effective depth (µm) for a transmission T > 0; sets `beyond` when −ln T exceeds the table.
  double depth_um(double transmission, bool* beyond = nullptr) const;
  /// d(−ln R)/dt at depth t (1/µm), interpolated from the table.
  double slope_per_um(double t_um) const;
  double max_um() const { return t_.back(); }
  const std::vector<double>& depth_grid_um() const { return t_; }
  const std::vector<double>& neglog_transmission() const { return l_; }

 private:
  std::vector<double> t_, l_, slope_;
  struct Impl;
  Impl* impl_ = nullptr;
};

}  // namespace layerscope::xray
