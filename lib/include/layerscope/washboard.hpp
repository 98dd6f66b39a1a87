#pragma once
/// Washboard (roller runout) prediction and detection (docs/physics.md D.5).
///
/// Period λ (mm) = traverse (mm/s) / (rpm / 60); fundamental f0 = 1/λ (mm⁻¹), harmonics n·f0.
/// Runout: TIR = max − min over a revolution; gap modulation amplitude a = TIR / 2; effective-depth
/// amplitude A = φ · a; a sinusoid of amplitude A carries variance A² / 2.
#include <optional>
#include <string>
#include <vector>

#include "layerscope/psd.hpp"

namespace layerscope {

struct WashboardInput {
  double traverse_mm_s = 0;
  double rpm = 0;        ///< magnitude is used; the sign only says the sense of rotation
  double runout_um = 0;  ///< total indicated runout
  double packing_fraction = 0;
  int harmonics = 3;
};

struct WashboardPrediction {
  double period_mm = 0;
  double frequency_per_mm = 0;           ///< inverse dimension, f0
  std::vector<double> harmonics_per_mm;  ///< f0, 2 f0, ...
  double gap_amplitude_um = 0;           ///< TIR / 2
  double depth_amplitude_um = 0;         ///< A = φ · TIR / 2
  double variance_um2 = 0;               ///< A² / 2
};

/// Throws ConfigError for rpm = 0, traverse ≤ 0, runout < 0, φ outside (0, 1].
WashboardPrediction predict_washboard(const WashboardInput& in);

/// Roller speed that keeps the surface speed π·D·rpm when the diameter changes
/// (20 mm @ 250 rpm ↔ 10 mm @ 500 rpm in the seed's DEM).
double equivalent_rpm(double rpm, double diameter_from_mm, double diameter_to_mm);

struct WashboardDetection {
  bool resolvable = false;   ///< false when the map is shorter than one period along x
  std::string note;          ///< why not, or caveats (leakage when L < 3 λ)
  double map_length_mm = 0;  ///< along the spreading direction
  double band_lo_per_mm = 0, band_hi_per_mm = 0;
  std::size_t band_cells = 0;
  double band_variance_um2 = 0;        ///< Σ P in the spreading wedge within the band
  double band_noise_variance_um2 = 0;  ///< white-noise share (0 without uncertainty)
  double predicted_variance_um2 = 0;
  double ratio_measured_to_predicted = 0;
  double implied_amplitude_um = 0;  ///< sqrt(2 · (band − noise))
  double implied_runout_um = 0;     ///< 2 · A / φ
};

/// Band variance in the spreading wedge (± half_angle_deg) for |f| within
/// f0 ± band_halfwidth (default 1.5 / L, i.e. about three frequency cells), compared with the
/// prediction.
WashboardDetection detect_washboard(const Psd2D& psd, const WashboardInput& in,
                                    double half_angle_deg = 15.0,
                                    std::optional<double> band_halfwidth_per_mm = std::nullopt);

}  // namespace layerscope
