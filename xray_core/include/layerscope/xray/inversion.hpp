#pragma once
/// From detector stacks to an effective-depth map with a per-pixel uncertainty (docs/physics.md C):
///   T = (S̄ − D̄) / (B̄ − D̄)  per pixel (S sample, B baseline = platform only, D dark),
///   t = R⁻¹(T) through the polychromatic forward model (DepthLut), negative t kept,
///   σ_t = σ(ln T) / (−d ln R/dt)(t), with σ²(ln T) from shot noise (gain K), the dark/read noise
///   and the shared dark correction (first-order propagation).
/// Masked and counted, never clamped: saturated pixels, hot/noisy dark pixels, dead pixels,
/// baseline ≤ dark, T ≤ 0 or T > transmission_max, T beyond the depth table.
#include <map>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/xray/config.hpp"
#include "layerscope/xray/stack.hpp"

namespace layerscope::xray {

struct InversionInputs {
  std::vector<std::string> dark, baseline, sample;  ///< one spec per block (periodic darks)
  /// Every input file's XXH3-128 digest (xxh128_file) into the provenance, taken while its frames
  /// are summed (AccumulateOptions::hash_files).
  bool checksums = true;
};

struct InversionReport {
  std::size_t dark_frames = 0, baseline_frames = 0, sample_frames = 0;
  std::map<std::string, std::size_t> masked;  ///< reason → pixel count
  std::size_t valid_pixels = 0, total_pixels = 0;
  double gain_dn_per_quantum = 0;
  std::string gain_source;  ///< "config" or "baseline stack"
  double read_noise_dn = 0;
  double median_uncertainty_um = 0;
  double mean_energy_kev = 0;  ///< detector-weighted beam reaching the sample
  double mu_eff_at_0_per_um = 0;
  std::vector<std::string> dark_match;  ///< "baseline[0] → dark[0]" ...
  /// Wall time of each phase, in order (s): "model", "read + sum" (and hash), "masks + noise",
  /// "invert".
  std::vector<std::pair<std::string, double>> phase_s;
};

/// Runs the whole chain. Progress: (frames done, frames total) over all stacks.
LayerMap invert_stacks(const XrayConfig& config, const InversionInputs& inputs,
                       InversionReport& report,
                       const std::function<void(std::size_t, std::size_t)>& progress = {});

/// Index of the dark block for each of `n` blocks: nearest TIFF DateTime when every block has
/// one, otherwise by position (block i of n → dark round(i (k − 1)/(n − 1))).
std::vector<std::size_t> match_darks(const std::vector<StackSums>& darks,
                                     const std::vector<StackSums>& blocks);

}  // namespace layerscope::xray
