#pragma once
/// Photon-transfer gain (docs/physics.md C.6): Var[S] = K · E[S] + σ_read², K in DN per effective
/// quantum; N_eff = E[S]/K effective quanta per pixel.
#include <string>
#include <vector>

#include "layerscope/xray/stack.hpp"

namespace layerscope::xray {

struct PhotonTransferPoint {
  std::string stack;
  double mean_dn = 0;       ///< mean of (F1 + F2)/2 − dark over the region
  double variance_dn2 = 0;  ///< Var(F1 − F2)/2 over the region (fixed pattern removed)
};

struct PhotonTransferFit {
  std::vector<PhotonTransferPoint> points;
  double gain_dn_per_quantum = 0;  ///< slope K
  double read_noise_dn = 0;        ///< sqrt(intercept) (0 if the intercept is negative)
  double intercept_dn2 = 0;
  double slope_stderr = 0;
  double r2 = 0;
};

/// Flat series: one stack per exposure level, each with at least two frames, every frame read,
/// validated and used: per pixel the unbiased temporal variance over the stack's J frames,
/// averaged over the pixels, against the mean signal above the dark (`dark`, mean subtracted).
/// Needs ≥ 2 levels (InputError).
PhotonTransferFit photon_transfer(const std::string& dark, const std::vector<std::string>& flats,
                                  const AccumulateOptions& options);

/// Gain from one flat (baseline) stack and the dark stack: K = mean over good pixels of
/// (temporal Var(B) − temporal Var(D)) / (mean B − mean D). Needs ≥ 2 frames in each.
double gain_from_stacks(const StackSums& dark, const StackSums& flat,
                        const std::vector<std::uint8_t>& good);

}  // namespace layerscope::xray
