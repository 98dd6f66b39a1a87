#pragma once
/// X-ray configuration (TOML). Every key is documented in fixtures/xray/*.toml. Unknown keys and
/// missing required keys are ConfigErrors naming the key path; to_toml() writes the fully
/// resolved configuration (defaults filled in) that every output stores.
#include <array>
#include <optional>
#include <string>

#include "layerscope/xray/detector.hpp"
#include "layerscope/xray/spectrum.hpp"

namespace layerscope::xray {

struct MaskSettings {
  double hot_dark_mad = 10.0;       ///< hot: dark mean > median + k·1.4826·MAD
  double noisy_dark_mad = 10.0;     ///< noisy: dark temporal variance > median + k·1.4826·MAD
  double dead_flat_fraction = 0.5;  ///< dead: (baseline − dark) < fraction · median
};

struct FrameSettings {
  double pixel_size_um = 15.5;             ///< at the object
  std::optional<std::array<int, 4>> crop;  ///< x0, y0, width, height (detector pixels)
  int binning = 1;                         ///< b × b pixel sums after cropping
};

struct NoiseSettings {
  double gain_dn_per_quantum = 0;  ///< 0: estimate from the baseline stack (photon transfer)
  double read_noise_dn = 0;        ///< 0: estimate from the dark stack's temporal variance
};

struct InversionSettings {
  double depth_step_um = 0.25;
  double depth_max_um = 1000.0;
  double transmission_max = 1.5;  ///< pixels with T above this (or T ≤ 0) are masked and counted
};

struct LayerSettings {
  std::optional<double> nominal_thickness_um, traverse_mm_s, roller_rpm, roller_diameter_mm,
      runout_um;
};

/// A range of an uncertain input, from the [uncertainty] table (xray/budget.hpp).
struct UncertaintyRange {
  std::string key;  ///< config key path, e.g. "source.take_off_angle_deg", "powder.composition.O"
  double lo = 0, hi = 0;
};

struct XrayConfig {
  TubeSettings tube;
  double air_path_mm = 0;      ///< air between tube and detector (dry air, 1.205 mg/cm³)
  double current_ua = 200.0;   ///< recorded only
  Layer window;                ///< tube exit window
  std::vector<Layer> filters;  ///< added filtration
  Layer platform;              ///< build platform (in baseline and sample)
  EnergyGridSettings energy;
  Detector detector;
  Material powder;  ///< fully dense powder alloy (required)
  InversionSettings inversion;
  FrameSettings frames;
  MaskSettings masks;
  NoiseSettings noise;
  LayerSettings layer;
  std::vector<UncertaintyRange> uncertainty;  ///< [uncertainty]: ranges for the budget
  std::string source_file;                    ///< where it was read from ("" for defaults)

  /// Window, air (when air_path_mm > 0), filters and platform in beam order.
  std::vector<Layer> beam_layers() const;
  /// Absorption edges of everything in the beam (breakpoints for the energy grid).
  std::vector<double> edges_kev() const;
  std::string to_toml() const;
};

XrayConfig load_xray_config(const std::string& path);
XrayConfig parse_xray_config(const std::string& toml_text, const std::string& source_name);

/// The spectrum reaching the sample plane (after window, filters and platform).
Spectrum beam_spectrum(const XrayConfig& c);

}  // namespace layerscope::xray
