#pragma once
/// Layer statistics (docs/physics.md E). All moments are computed over the valid pixels in float64
/// with a two-pass algorithm.
#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"

namespace layerscope {

struct CoverageOptions {
  /// Explicit threshold τ (µm). When empty: τ = k · median(uncertainty) over the valid pixels for
  /// maps with an uncertainty grid (X-ray), τ = 0 otherwise (DEM maps have exactly empty columns).
  std::optional<double> threshold_um;
  double k_sigma = 3.0;
};

struct SummaryOptions {
  CoverageOptions coverage;
  /// Percentiles in [0, 100]; numpy's default "linear" definition (Hyndman–Fan type 7):
  /// position h = (N−1)·p/100 in the sorted values, linear interpolation between neighbours.
  std::vector<double> percentiles = {1, 5, 10, 25, 50, 75, 90, 95, 99};
  /// Nominal layer thickness h0 (µm) for the packing fraction; overrides the map's LayerInfo.
  std::optional<double> nominal_thickness_um;
};

struct Percentile {
  double p;  ///< in percent
  double value_um;
};

/// Summary statistics of one map. Conventions:
///  mean = (1/N) Σ t;  m_k = (1/N) Σ (t − mean)^k;
///  variance_um2 = m2 (population, matches the PSD sum);  sample_variance_um2 = N m2 / (N − 1);
///  skewness_g1 = m3 / m2^{3/2} (biased Fisher–Pearson, SciPy skew(bias=True));
///  skewness_G1 = sqrt(N (N − 1)) / (N − 2) · g1 (SciPy bias=False);  both 0 when m2 = 0;
///  coverage = #{t > τ} / N over valid pixels;  packing_fraction = mean / h0.
struct Summary {
  std::size_t valid_pixels = 0;
  std::size_t total_pixels = 0;
  double mean_um = 0;
  double variance_um2 = 0;
  double sample_variance_um2 = 0;
  double std_um = 0;  ///< sqrt(population variance)
  double skewness_g1 = 0;
  double skewness_G1 = 0;
  double min_um = 0;
  double max_um = 0;
  std::vector<Percentile> percentiles;
  double coverage = 0;
  double coverage_threshold_um = 0;
  std::string coverage_threshold_rule;  ///< "explicit", "k*median(sigma)" or "zero"
  std::optional<double> packing_fraction;
  std::optional<double> nominal_thickness_um;
  std::optional<double> median_uncertainty_um;
  /// Standard error of the mean from the per-pixel σ, sqrt(Σ σ²)/N (independent pixels).
  std::optional<double> mean_statistical_um;
  /// Bound of the mean's systematic error: the mean of the per-pixel systematic bounds b(t_i)
  /// (|mean δ(t_i)| ≤ mean b(t_i)); for maps with a systematic grid.
  std::optional<double> mean_systematic_um;
  double pixel_size_um = 0;
};

/// Throws AnalysisError when the map has no valid pixel.
Summary summarize(const LayerMap& map, const SummaryOptions& options = {});

/// The coverage threshold τ of CoverageOptions and the rule that gave it ("explicit",
/// "k*median(sigma)" or "zero"); shared by the summary and the defect detector.
struct CoverageThreshold {
  double tau_um = 0;
  std::string rule;
};
CoverageThreshold coverage_threshold(const LayerMap& map, const CoverageOptions& options);

/// One numpy "linear" percentile (Hyndman–Fan type 7) of unsorted values, p in percent; for short
/// lists (it sorts a copy). Throws AnalysisError when `v` is empty.
double percentile_of_values(std::vector<double> v, double p);

/// Percentiles (numpy "linear") of the valid pixels; p in percent.
std::vector<Percentile> percentiles_linear(const LayerMap& map, const std::vector<double>& p);

inline constexpr std::size_t kMaxCdfPoints = 1000000;

/// A uniform grid of depths t_0 .. t_0 + (n−1)·step (µm).
struct CdfGrid {
  double start_um = 0;
  double step_um = 0.5;
  std::size_t count = 0;
  double at(std::size_t i) const { return start_um + step_um * static_cast<double>(i); }
};

/// Empirical CDF F(t) = (1/N) #{valid t_i ≤ t} evaluated on the grid.
std::vector<double> empirical_cdf(const LayerMap& map, const CdfGrid& grid);

/// Pointwise band of J CDFs on one grid: mean F̄(t), sample sd s_F(t) (J − 1; 0 when J = 1) and
/// clip(F̄ ± band_sigma · s_F, 0, 1).
struct CdfBand {
  std::vector<double> mean, sd, lower, upper;
};
CdfBand cdf_band(const std::vector<std::vector<double>>& cdfs, double band_sigma);

/// Several maps of one condition (repeated layers j = 1..J).
struct LayerSetStats {
  std::vector<Summary> layers;
  std::size_t layer_count = 0;  ///< J
  double mean_of_means_um = 0;
  double sd_of_means_um = 0;  ///< sample sd (J − 1) across layers; 0 when J = 1
  double mean_of_variances_um2 = 0;
  double sd_of_variances_um2 = 0;
  CdfGrid grid;
  std::vector<double> cdf_mean;   ///< F̄(t): mean over layers at fixed t
  std::vector<double> cdf_sd;     ///< s_F(t): sample sd (J − 1) across layers at fixed t
  std::vector<double> cdf_lower;  ///< clip(F̄ − band_sigma · s_F, 0, 1)
  std::vector<double> cdf_upper;  ///< clip(F̄ + band_sigma · s_F, 0, 1)
  double band_sigma = 3.0;
};

struct LayerSetOptions {
  SummaryOptions summary;
  /// Common CDF grid. When empty: 0 .. 2 h0 in 0.5 µm steps when every layer has a nominal
  /// thickness, otherwise min .. max over all layers in 400 steps.
  std::optional<CdfGrid> grid;
  double band_sigma = 3.0;
};

/// Pointwise CDF band across layers (docs/physics.md E). Throws InputError if the maps differ in
/// shape or pixel size (names in `names` are used in the message).
LayerSetStats summarize_set(const std::vector<LayerMap>& maps,
                            const std::vector<std::string>& names,
                            const LayerSetOptions& options = {});

}  // namespace layerscope
