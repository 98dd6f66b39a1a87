#pragma once
/// Power spectral density of effective-depth maps (docs/physics.md D).
///
/// 2-D periodogram normalised to the variance: with u the detrended (and optionally windowed) map
/// and U its unnormalised DFT, each frequency cell holds P[k,l] = |U[k,l]|² / N² (µm²), so the
/// sum of P over all N cells equals the population variance of u (Parseval). Frequencies are
/// cyclic, in cycles per mm: f_x = l'/L_x, f_y = k'/L_y with signed FFT indices.
///
/// Names say what is done over a bin: psd_radial_sum / psd_wedge_sum *integrate* (sum) P over the
/// cells of a bin; they never average. Density = band variance / bin width (µm²·mm).
#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"

namespace layerscope {

enum class Detrend { mean, plane };  ///< removed before the FFT (mean removal is mandatory)
enum class Window { none, hann };    ///< Hann: separable, scaled so that mean(w²) = 1
enum class SpreadingAxis { x, y };   ///< which map axis is the spreading direction
enum class FftPlanning { estimate, measure };

const char* to_string(Detrend d);
const char* to_string(Window w);
const char* to_string(SpreadingAxis a);

struct PsdOptions {
  Detrend detrend = Detrend::mean;
  Window window = Window::none;
  SpreadingAxis spreading_axis = SpreadingAxis::x;
  /// FFTW planner rigour; plans are cached per shape for the life of the process either way.
  FftPlanning planning = FftPlanning::estimate;
};

/// The 2-D periodogram of a map. Stored as the non-redundant half plane of the real-to-complex
/// transform: rows k = 0..N_y−1 (FFT order), columns l = 0..⌊N_x/2⌋. Cell (k, l) with
/// 0 < l < N_x − l stands for itself and its conjugate (−k, −l), which carries the same P.
struct Psd2D {
  Eigen::Index ny = 0, nx = 0;              ///< shape of the analysed region
  Eigen::Index crop_row = 0, crop_col = 0;  ///< origin of the analysed region in the map
  double pixel_size_um = 0;
  double df_x_per_mm = 0, df_y_per_mm = 0;  ///< 1/L_x, 1/L_y
  Detrend detrend = Detrend::mean;
  Window window = Window::none;
  SpreadingAxis spreading_axis = SpreadingAxis::x;
  std::vector<double> half;  ///< P, row-major ny × (nx/2 + 1)
  double variance_um2 = 0;   ///< population variance of the detrended map before windowing
  /// Mean of σ² over the analysed region when the map has an uncertainty grid.
  std::optional<double> noise_variance_um2;

  Eigen::Index half_cols() const { return nx / 2 + 1; }
  /// Number of full-plane cells that half-plane column l represents (1 or 2).
  int multiplicity(Eigen::Index l) const { return (l == 0 || 2 * l == nx) ? 1 : 2; }
  double fx_per_mm(Eigen::Index l) const { return static_cast<double>(l) * df_x_per_mm; }
  double fy_per_mm(Eigen::Index k) const {
    const Eigen::Index ks = (k <= (ny - 1) / 2) ? k : k - ny;  // signed index, FFT order
    return static_cast<double>(ks) * df_y_per_mm;
  }
  /// Σ P over the full plane (= variance_um2 without a window).
  double total_um2() const;
  /// Full plane, fft-shifted for display: row ny/2 and column nx/2 hold f = 0 (rows = f_y).
  DepthGrid full_shifted() const;
};

/// Computes the periodogram. Invalid pixels: the largest all-valid rectangle is analysed (crop
/// origin recorded); AnalysisError if it is smaller than 4 × 4.
Psd2D psd_2d(const LayerMap& map, const PsdOptions& options = {});

/// Bin edges in |f| (mm⁻¹), strictly increasing. Bins are [edge_i, edge_{i+1}).
struct SpectrumBins {
  std::vector<double> edges_per_mm;
  bool log_spaced = true;  ///< centre = geometric mean of the edges if true, arithmetic otherwise
};

/// 8 per decade (default) from 1/max(L_x, L_y) up to just beyond the largest |f| on the grid
/// (√2 f_Nyq for even sizes), so that the bins hold every cell but DC.
SpectrumBins log_bins(const Psd2D& psd, int per_decade = 8);
/// Linear bins of the given width from 0 up to just beyond the largest |f|.
SpectrumBins linear_bins(const Psd2D& psd, double width_per_mm);
/// Explicit edges; throws ConfigError unless strictly increasing, ≥ 0 and at least two.
SpectrumBins explicit_bins(std::vector<double> edges_per_mm, bool log_spaced);

struct SpectrumBin {
  double f_lo_per_mm = 0, f_hi_per_mm = 0, f_centre_per_mm = 0;
  std::size_t cells = 0;      ///< full-plane cells whose centre lies in the bin (and wedge)
  double variance_um2 = 0;    ///< Σ P over those cells; NaN when cells == 0
  double density_um2_mm = 0;  ///< variance / (f_hi − f_lo); NaN when cells == 0
  /// White-noise share: cells(non-DC) · mean(σ²)/N; NaN without an uncertainty grid.
  double noise_variance_um2 = 0;
};

enum class SpectrumRegion { radial, spreading_wedge, transverse_wedge };
const char* to_string(SpectrumRegion r);

struct Spectrum1D {
  SpectrumRegion region = SpectrumRegion::radial;
  double half_angle_deg = 0;  ///< wedges only
  std::vector<SpectrumBin> bins;
  double below_variance_um2 = 0;  ///< cells with |f| < first edge (DC among them)
  std::size_t below_cells = 0;
  double beyond_variance_um2 = 0;  ///< corner remainder: cells with |f| ≥ last edge
  std::size_t beyond_cells = 0;
  double total_variance_um2 = 0;  ///< Σ over all cells of the region (bins + below + beyond)
};

/// Radially integrated PSD: Σ P over annuli of |f|. Σ bins + below + beyond = Σ P = variance.
Spectrum1D psd_radial_sum(const Psd2D& psd, const SpectrumBins& bins);

/// Wedge-integrated PSD: Σ P over the cells of an annulus whose direction lies within
/// ±half_angle_deg of the spreading direction (region spreading_wedge) or of the transverse
/// direction (transverse_wedge), folding f → −f so that the wedge at θ and θ ± 180° is one.
/// A cell belongs to the wedge if its centre does (no fractional weights).
Spectrum1D psd_wedge_sum(const Psd2D& psd, const SpectrumBins& bins, SpectrumRegion region,
                         double half_angle_deg = 15.0);

/// Radial + both wedges in one pass over the half plane (what the CLI and benchmark use).
struct PsdSpectra {
  Spectrum1D radial, spreading, transverse;
  /// Noise-corrected total: variance − mean(σ²)(N − r)/N with r = 1 (mean) or 3 (plane removed);
  /// NaN without an uncertainty grid.
  double noise_total_um2 = 0;
  double noise_corrected_variance_um2 = 0;
};
PsdSpectra psd_spectra(const Psd2D& psd, const SpectrumBins& bins, double half_angle_deg = 15.0);

}  // namespace layerscope
