#pragma once
/// Synthetic detector stacks from a truth map with the same forward model (issue "X-ray core"):
///   dark     DN = offset + N(0, σ_read)
///   baseline DN = offset + K · Poisson(q0 · f(x, y)) + N(0, σ_read)
///   sample   DN = offset + K · Poisson(q0 · f(x, y) · R(t_true)) + N(0, σ_read)
/// rounded to integers and clamped to [0, saturation] (pixels at saturation are then masked by
/// the inversion). q0 = flat level / K effective quanta per frame; f a gentle ±5 % heel-effect
/// gradient along x that the flat-field ratio cancels. Seeded (one std::mt19937_64 per stack,
/// frame and row, with libstdc++'s Poisson and normal samplers; GSL's Poisson sampler was 5×
/// slower at the ~10⁴ quanta of a flat): the same seed gives the same stacks for any thread count
/// with the same standard library.
#include <string>

#include "layerscope/layer_map.hpp"
#include "layerscope/xray/config.hpp"

namespace layerscope::xray {

struct SimulationSettings {
  std::size_t dark_frames = 10, baseline_frames = 52, sample_frames = 52;
  double gain_dn_per_quantum = 2.0;
  double flat_level_dn = 52000;  ///< mean baseline signal above the offset (~80 % of 16 bit)
  double dark_offset_dn = 100;
  double read_noise_dn = 5;
  unsigned long seed = 1;
  bool heel_gradient = true;
};

struct SimulationOutput {
  std::string dark, baseline, sample;  ///< written files
};

/// Writes dark.tif, baseline.tif, sample.tif into `out_dir` (atomically each; refuses existing
/// files unless `force`). The truth map's pixel grid is the detector grid (pixel size ignored).
SimulationOutput simulate_stacks(
    const XrayConfig& config, const LayerMap& truth, const SimulationSettings& sim,
    const std::string& out_dir, bool force,
    const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace layerscope::xray
