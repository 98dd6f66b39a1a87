#pragma once
/// Experiment against simulation: distances between each simulated layer and a set of J measured
/// layers, and the simulation parameter that matches best (docs/compare.md).
///
/// Every distribution is binned on one common depth grid of G equal bins spanning every valid
/// depth of every map (widened by 6 σ_max when noise is added); F(t_k) is the fraction of valid
/// pixels in bins 0..k. The experiment's CDF is F̄_E = (1/J) Σ_j F_j (each layer weighs the same),
/// its band F̄_E ± band_sigma · s_F with s_F the sample sd (J − 1) of F_j at fixed t.
///   W1 (µm)   = h Σ_k |F_S(t_k) − F̄_E(t_k)|  (the area between the CDFs = 1-D Wasserstein-1;
///               binning moves each value by less than the bin width h, so |error| ≤ h);
///   KS        = max_k |F_S(t_k) − F̄_E(t_k)|;
///   band exit = the fraction of the grid points where either CDF is strictly between 0 and 1 at
///               which F_S lies outside the band (undefined for J < 2).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/stats.hpp"

namespace layerscope {

/// The integer factor r with coarse = r · fine (to 1e-6 relative). InputError naming `what` and
/// both pixel sizes when the ratio is not an integer.
int pixel_ratio(double fine_um, double coarse_um, const std::string& what);

/// Block average by r × r pixels (r ≥ 1); a remainder of fewer than r rows or columns is dropped.
/// A block is valid when all of its pixels are; its depth is their mean and its uncertainty
/// sqrt(Σ σ²) / r² (independent pixel noise).
LayerMap block_average(const LayerMap& map, int factor);

/// How the simulated depth is blurred by the detector's noise before the noise-aware distances.
enum class NoiseModel {
  off,                 ///< no noise-aware figures
  median_sigma,        ///< Gaussian of the experiment's median σ
  sigma_distribution,  ///< mixture of Gaussians over 32 quantiles of the experiment's σ values
};
const char* to_string(NoiseModel m);
NoiseModel noise_model_from_string(const std::string& s);  ///< throws ConfigError

struct CompareOptions {
  double band_sigma = 3.0;
  /// Used only when every experimental layer has an uncertainty grid.
  NoiseModel noise = NoiseModel::sigma_distribution;
  std::size_t grid_bins = 4096;           ///< G, at least 64, at most 65 536
  std::size_t bootstrap_resamples = 200;  ///< 0: no interval
  Eigen::Index bootstrap_block_px = 16;   ///< side of the pixel blocks resampled
  std::uint64_t seed = 1;                 ///< of the bootstrap
  int psd_bins_per_decade = 8;
  Window psd_window = Window::none;
  SummaryOptions summary;
};

struct CdfDistances {
  double w1_um = 0;
  double ks = 0;
  double band_exit = 0;  ///< NaN for J < 2
};

/// A simulated minus the experimental value, and the same in units of the experiment's
/// layer-to-layer sample sd (empty when J < 2 or the sd is 0).
struct Difference {
  double value = 0;
  std::optional<double> in_sd;
};

struct LayerComparison {
  std::string name;
  std::optional<double> parameter;
  Summary summary;  ///< of the simulated layer (at the common pixel size)
  int block_factor = 1;
  CdfDistances raw;
  std::optional<CdfDistances> noise_aware;
  Difference mean_um, variance_um2, skewness_g1, coverage;
  std::optional<Difference> variance_noise_aware_um2;  ///< simulated variance + mean(σ²)
  std::optional<Difference> packing_fraction;
  /// RMS of log10(S_b / Ē_b) over the radial PSD bins both sides resolve (NaN if none);
  /// noise-aware: S_b + the experiment's white-noise density.
  double psd_log_rms = 0;
  std::optional<double> psd_log_rms_noise_aware;
  std::size_t psd_bins = 0;
  std::vector<double> cdf_raw, cdf_noise_aware;  ///< on CompareResult::display_t_um
};

/// The best member along the parameter for one distance.
struct BestMatch {
  std::string distance;   ///< e.g. "w1_um", "ks_noise_aware"
  std::size_t index = 0;  ///< into CompareResult::parameters
  double parameter = 0;
  double distance_value = 0;
  std::vector<double> curve;  ///< the distance at each CompareResult::parameters value
  bool at_edge = false;
  /// Vertex of the parabola through the minimum and its two neighbours (in log10 of the
  /// parameter when every value is > 0, else linear), clamped to the neighbours; empty at an edge.
  std::optional<double> interpolated;
  std::optional<double> lower_16, upper_84;  ///< bootstrap percentiles of the optimum
  /// Bootstrap percentiles of the best member's parameter (how stable the choice of member is;
  /// the interpolated optimum's interval does not include the interpolation's own error).
  std::optional<double> member_lower_16, member_upper_84;
  std::size_t resamples = 0;
  std::size_t resamples_at_edge = 0;
};

struct CompareResult {
  double pixel_size_um = 0;  ///< common (the coarsest) pixel size
  std::vector<int> experiment_block_factors;
  LayerSetStats experiment;  ///< summaries, means and sds of the experimental set
  std::vector<std::string> experiment_names;
  std::optional<double> sd_skewness, sd_coverage, sd_packing;  ///< across experimental layers
  NoiseModel noise = NoiseModel::off;
  std::optional<double> noise_median_sigma_um, noise_mean_variance_um2;
  double grid_start_um = 0, grid_step_um = 0;
  std::size_t grid_bins = 0;
  double psd_f_lo_per_mm = 0, psd_f_hi_per_mm = 0;
  /// A thinned copy of the grid for figures (at most 512 points): t, F̄_E and its band.
  std::vector<double> display_t_um, display_mean, display_lower, display_upper;
  std::vector<LayerComparison> layers;
  std::string parameter_name;
  std::vector<double> parameters;  ///< distinct, increasing
  bool log_parameter = false;
  std::vector<BestMatch> best;  ///< empty without a parameter or with fewer than 2 values
  std::size_t bootstrap_block_px = 0;
};

/// Compares every simulated layer with the experimental set. `parameter` holds each simulated
/// layer's value (all present or all empty; `parameter_name` names it in messages). Distances
/// at one parameter value are averaged over the layers sharing it before the best match. The
/// bootstrap resamples J layers with replacement and, inside each, blocks of pixels with
/// replacement, and recomputes the CDF distances and the optimum; the interval is the 16th–84th
/// percentile of the optimum (the edge value when a resample's minimum is at an edge; those are
/// counted). Throws InputError for empty sets, mixed shapes in the experimental set, non-integer
/// pixel ratios, or a parameter missing on some layers (naming the layer).
CompareResult compare_layers(const std::vector<LayerMap>& experiment,
                             const std::vector<LayerMap>& simulation,
                             const std::vector<std::optional<double>>& parameter,
                             const std::string& parameter_name, const CompareOptions& options = {});

/// The parameter of a layer: LayerInfo::parameters[key] for the key equal to `name` or ending in
/// "." + name (case-insensitive). Empty when there is none; InputError if several keys match.
std::optional<double> layer_parameter(const LayerMap& map, const std::string& name);

/// The one parameter that varies across the layers' LayerInfo::parameters, if exactly one does.
std::optional<std::string> varying_parameter(const std::vector<LayerMap>& maps);

}  // namespace layerscope
