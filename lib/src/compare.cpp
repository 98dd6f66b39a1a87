#include "layerscope/compare.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <random>

#include "layerscope/error.hpp"

namespace layerscope {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kSigmaQuantiles = 32;
constexpr std::size_t kDisplayPoints = 512;

/// The common depth grid: G bins of width h from lo; the CDF is evaluated at the right edges.
struct DepthBins {
  double lo = 0, h = 1;
  std::size_t count = 0;
  std::size_t of(double t) const {
    const double k = std::floor((t - lo) / h);
    if (!(k > 0)) return 0;
    return std::min(count - 1, static_cast<std::size_t>(k));
  }
};

/// A map's valid pixels as bin indices, grouped by square blocks (for the block bootstrap).
struct BinnedLayer {
  std::vector<std::uint16_t> bins;       ///< block by block
  std::vector<std::size_t> block_start;  ///< offsets into bins; back() = bins.size()
};

BinnedLayer bin_by_blocks(const LayerMap& m, const DepthBins& grid, Eigen::Index block) {
  BinnedLayer out;
  for (Eigen::Index r0 = 0; r0 < m.rows(); r0 += block) {
    for (Eigen::Index c0 = 0; c0 < m.cols(); c0 += block) {
      out.block_start.push_back(out.bins.size());
      for (Eigen::Index r = r0; r < std::min(m.rows(), r0 + block); ++r)
        for (Eigen::Index c = c0; c < std::min(m.cols(), c0 + block); ++c)
          if (m.is_valid(r, c))
            out.bins.push_back(static_cast<std::uint16_t>(grid.of(m.depth_um(r, c))));
    }
  }
  out.block_start.push_back(out.bins.size());
  return out;
}

std::vector<double> histogram(const LayerMap& m, const DepthBins& grid) {
  std::vector<double> h(grid.count, 0.0);
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c)
      if (m.is_valid(r, c)) h[grid.of(m.depth_um(r, c))] += 1.0;
  return h;
}

/// Cumulative sum normalised to 1 (the CDF at the bins' right edges).
std::vector<double> cdf_of(std::vector<double> h) {
  double total = 0;
  for (double& v : h) {
    total += v;
    v = total;
  }
  for (double& v : h)
    v = total > 0 ? v / total : 0.0;
  return h;
}

/// Probability mass per bin offset j of a mixture of centred Gaussians (equal weights):
/// K_j = (1/Q) Σ_q [Φ((j + ½)h/σ_q) − Φ((j − ½)h/σ_q)], |j| ≤ ⌈6 σ_max / h⌉.
std::vector<double> noise_kernel(const std::vector<double>& sigmas, double h) {
  const double smax = *std::max_element(sigmas.begin(), sigmas.end());
  const auto half = static_cast<std::ptrdiff_t>(std::ceil(6.0 * smax / h));
  std::vector<double> k(static_cast<std::size_t>(2 * half + 1), 0.0);
  auto phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  for (double s : sigmas) {
    for (std::ptrdiff_t j = -half; j <= half; ++j) {
      const double a = (static_cast<double>(j) - 0.5) * h, b = (static_cast<double>(j) + 0.5) * h;
      k[static_cast<std::size_t>(j + half)] +=
          (s > 0 ? phi(b / s) - phi(a / s) : (j == 0 ? 1.0 : 0.0)) /
          static_cast<double>(sigmas.size());
    }
  }
  return k;
}

/// The histogram convolved with the kernel (mass pushed beyond the grid is dropped; the grid is
/// widened by 6 σ_max so that this is below 1e-9).
std::vector<double> convolve(const std::vector<double>& hist, const std::vector<double>& kernel) {
  const auto n = static_cast<std::ptrdiff_t>(hist.size());
  const auto half = static_cast<std::ptrdiff_t>(kernel.size() / 2);
  std::vector<double> out(hist.size(), 0.0);
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    if (hist[static_cast<std::size_t>(i)] == 0) continue;
    for (std::ptrdiff_t j = std::max<std::ptrdiff_t>(-half, -i);
         j <= std::min<std::ptrdiff_t>(half, n - 1 - i); ++j)
      out[static_cast<std::size_t>(i + j)] +=
          hist[static_cast<std::size_t>(i)] * kernel[static_cast<std::size_t>(j + half)];
  }
  return out;
}

/// The experiment's mean CDF and band from per-layer CDFs.
struct Band {
  std::vector<double> mean, lower, upper;
  std::size_t layers = 0;
};

Band band_of(const std::vector<std::vector<double>>& cdfs, double band_sigma) {
  CdfBand c = cdf_band(cdfs, band_sigma);
  return {std::move(c.mean), std::move(c.lower), std::move(c.upper), cdfs.size()};
}

CdfDistances distances(const std::vector<double>& fs, const Band& e, double h) {
  constexpr double eps = 1e-12;
  CdfDistances d;
  std::size_t support = 0, outside = 0;
  for (std::size_t k = 0; k < fs.size(); ++k) {
    const double diff = std::abs(fs[k] - e.mean[k]);
    d.w1_um += diff * h;
    d.ks = std::max(d.ks, diff);
    const bool inside_support =
        (e.mean[k] > eps && e.mean[k] < 1 - eps) || (fs[k] > eps && fs[k] < 1 - eps);
    if (!inside_support) continue;
    ++support;
    if (fs[k] < e.lower[k] - eps || fs[k] > e.upper[k] + eps) ++outside;
  }
  d.band_exit = e.layers < 2 || support == 0
                    ? kNaN
                    : static_cast<double>(outside) / static_cast<double>(support);
  return d;
}

double sample_sd(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  double ss = 0;
  for (double x : v)
    ss += (x - m) * (x - m);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

Difference difference(double sim, double exp_mean, std::optional<double> sd) {
  Difference d{sim - exp_mean, std::nullopt};
  if (sd && *sd > 0) d.in_sd = d.value / *sd;
  return d;
}

std::string lower(std::string s) {
  for (char& c : s)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

/// The coarsest pixel size, every map block-averaged to it; `factors` gets each map's factor.
std::vector<LayerMap> to_common_pixel(const std::vector<LayerMap>& maps, double coarse,
                                      const std::string& side, std::vector<int>& factors) {
  std::vector<LayerMap> out;
  for (const auto& m : maps) {
    const int r = pixel_ratio(m.pixel_size_um, coarse, fmt::format("{} layer {}", side, m.name));
    factors.push_back(r);
    out.push_back(r == 1 ? m : block_average(m, r));
  }
  return out;
}

/// Per parameter value, the mean of a distance over the layers at that value.
std::vector<double> per_parameter(const std::vector<double>& d,
                                  const std::vector<std::size_t>& layer_to_param,
                                  std::size_t params) {
  std::vector<double> sum(params, 0.0), n(params, 0.0);
  for (std::size_t i = 0; i < d.size(); ++i) {
    sum[layer_to_param[i]] += d[i];
    n[layer_to_param[i]] += 1.0;
  }
  for (std::size_t p = 0; p < params; ++p)
    sum[p] /= n[p];
  return sum;
}

struct Optimum {
  std::size_t index = 0;
  bool at_edge = false;
  std::optional<double> interpolated;
};

/// The minimum of y over x (NaN values skipped) and the vertex of the parabola through it and
/// its two neighbours, clamped to the neighbours; xs are log10 of the parameter when `log`.
Optimum optimum(const std::vector<double>& params, const std::vector<double>& y, bool log) {
  Optimum o;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < y.size(); ++i)
    if (y[i] < best) best = y[i], o.index = i;
  o.at_edge = o.index == 0 || o.index + 1 == y.size();
  if (o.at_edge) return o;
  auto X = [&](std::size_t i) { return log ? std::log10(params[i]) : params[i]; };
  const std::size_t i = o.index;
  const double x0 = X(i - 1), x1 = X(i), x2 = X(i + 1);
  const double y0 = y[i - 1], y1 = y[i], y2 = y[i + 1];
  const double num = (x1 - x0) * (x1 - x0) * (y1 - y2) - (x1 - x2) * (x1 - x2) * (y1 - y0);
  const double den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0);
  double xv = x1;
  if (std::isfinite(y0) && std::isfinite(y2) && std::abs(den) > 0) xv = x1 - 0.5 * num / den;
  xv = std::clamp(xv, x0, x2);
  o.interpolated = log ? std::pow(10.0, xv) : xv;
  return o;
}

/// The PSD's radial bins between f_lo and f_hi, `per_decade` to a decade.
SpectrumBins band_bins(double f_lo, double f_hi, int per_decade) {
  const int n = std::max(1, static_cast<int>(std::ceil(per_decade * std::log10(f_hi / f_lo))));
  std::vector<double> edges;
  for (int i = 0; i < n; ++i)
    edges.push_back(f_lo * std::pow(f_hi / f_lo, static_cast<double>(i) / n));
  edges.push_back(f_hi);
  return explicit_bins(edges, true);
}

struct BandDensity {
  std::vector<double> density, noise;  ///< per bin; NaN where a map has no cell
};

BandDensity radial_density(const LayerMap& m, const SpectrumBins& bins, Window window) {
  const Psd2D p = psd_2d(m, {Detrend::mean, window, SpreadingAxis::x, FftPlanning::estimate});
  const Spectrum1D s = psd_radial_sum(p, bins);
  BandDensity d;
  for (const auto& b : s.bins) {
    d.density.push_back(b.cells ? b.density_um2_mm : kNaN);
    d.noise.push_back(b.cells ? b.noise_variance_um2 / (b.f_hi_per_mm - b.f_lo_per_mm) : kNaN);
  }
  return d;
}

double log_rms(const std::vector<double>& s, const std::vector<double>& e, std::size_t& used) {
  double ss = 0;
  used = 0;
  for (std::size_t b = 0; b < s.size(); ++b) {
    if (!(s[b] > 0) || !(e[b] > 0)) continue;
    const double r = std::log10(s[b] / e[b]);
    ss += r * r;
    ++used;
  }
  return used ? std::sqrt(ss / static_cast<double>(used)) : kNaN;
}

/// Every valid pixel's σ of the experimental set, sorted.
std::vector<float> pooled_sigmas(const std::vector<LayerMap>& exp) {
  std::vector<float> all;
  for (const auto& m : exp)
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c)
        if (m.is_valid(r, c)) all.push_back((*m.uncertainty_um)(r, c));
  std::sort(all.begin(), all.end());
  return all;
}

/// The pooled σ's quantile p (the element at rank ⌊p N⌋).
double sigma_quantile(const std::vector<float>& sorted, double p) {
  return static_cast<double>(sorted[std::min(
      sorted.size() - 1, static_cast<std::size_t>(p * static_cast<double>(sorted.size())))]);
}

/// The σ values the noise model blurs with: the median, or 32 quantiles of the pooled σ.
std::vector<double> noise_sigmas(const std::vector<float>& sorted, NoiseModel model) {
  if (model == NoiseModel::median_sigma) return {sigma_quantile(sorted, 0.5)};
  std::vector<double> s;
  for (std::size_t i = 0; i < kSigmaQuantiles; ++i)
    s.push_back(sigma_quantile(
        sorted, (static_cast<double>(i) + 0.5) / static_cast<double>(kSigmaQuantiles)));
  return s;
}

void check_inputs(const std::vector<LayerMap>& experiment, const std::vector<LayerMap>& simulation,
                  const std::vector<std::optional<double>>& parameter,
                  const std::string& parameter_name, const CompareOptions& o) {
  if (experiment.empty()) throw InputError("compare: the experimental set is empty");
  if (simulation.empty()) throw InputError("compare: the simulated set is empty");
  if (parameter.size() != simulation.size())
    throw InputError("compare: one parameter value per simulated layer is needed");
  if (!parameter_name.empty()) {
    for (std::size_t i = 0; i < simulation.size(); ++i) {
      if (!parameter[i] || !std::isfinite(*parameter[i]))
        throw InputError(fmt::format("compare: simulated layer {} has no parameter '{}'",
                                     simulation[i].name, parameter_name));
    }
  }
  if (o.grid_bins < 64 || o.grid_bins > 65536)
    throw ConfigError(fmt::format("compare: grid_bins = {} is outside 64..65536", o.grid_bins));
  if (!(o.band_sigma > 0) || !std::isfinite(o.band_sigma))
    throw ConfigError(fmt::format("compare: band_sigma = {} must be > 0", o.band_sigma));
  if (o.bootstrap_block_px < 1) throw ConfigError("compare: bootstrap_block_px must be at least 1");
  if (o.bootstrap_resamples > 100000)
    throw ConfigError(
        fmt::format("compare: bootstrap_resamples = {} is above 100000", o.bootstrap_resamples));
}

}  // namespace

const char* to_string(NoiseModel m) {
  switch (m) {
    case NoiseModel::off:
      return "off";
    case NoiseModel::median_sigma:
      return "median-sigma";
    case NoiseModel::sigma_distribution:
      return "sigma-distribution";
  }
  return "?";
}

NoiseModel noise_model_from_string(const std::string& s) {
  for (auto m : {NoiseModel::off, NoiseModel::median_sigma, NoiseModel::sigma_distribution})
    if (s == to_string(m)) return m;
  throw ConfigError(
      fmt::format("noise model '{}': expected off, median-sigma or sigma-distribution", s));
}

int pixel_ratio(double fine_um, double coarse_um, const std::string& what) {
  const double r = coarse_um / fine_um;
  const double n = std::round(r);
  if (!(n >= 1) || std::abs(r - n) > 1e-6 * r)
    throw InputError(fmt::format(
        "{}: pixel size {} µm does not divide the common pixel size {} µm (ratio {:.6g}); "
        "only integer block averages are done",
        what, fine_um, coarse_um, r));
  return static_cast<int>(n);
}

LayerMap block_average(const LayerMap& m, int factor) {
  if (factor < 1) throw ConfigError(fmt::format("block factor {} must be >= 1", factor));
  const Eigen::Index r = factor, ny = m.rows() / r, nx = m.cols() / r;
  if (ny < 1 || nx < 1)
    throw InputError(fmt::format("{}: {}×{} pixels cannot be block-averaged by {}", m.name,
                                 m.rows(), m.cols(), factor));
  LayerMap out;
  out.name = m.name;
  out.info = m.info;
  out.pixel_size_um = m.pixel_size_um * static_cast<double>(r);
  out.depth_um = DepthGrid::Zero(ny, nx);
  out.valid = MaskGrid::Ones(ny, nx);
  if (m.uncertainty_um) out.uncertainty_um = DepthGrid::Zero(ny, nx);
  for (Eigen::Index i = 0; i < ny; ++i) {
    for (Eigen::Index j = 0; j < nx; ++j) {
      double sum = 0, var = 0;
      bool ok = true;
      for (Eigen::Index a = 0; a < r; ++a) {
        for (Eigen::Index b = 0; b < r; ++b) {
          ok = ok && m.is_valid(i * r + a, j * r + b);
          sum += m.depth_um(i * r + a, j * r + b);
          if (m.uncertainty_um) var += std::pow((*m.uncertainty_um)(i * r + a, j * r + b), 2);
        }
      }
      const double n = static_cast<double>(r * r);
      out.valid(i, j) = ok ? 1 : 0;
      out.depth_um(i, j) = static_cast<float>(ok ? sum / n : 0.0);
      if (m.uncertainty_um) (*out.uncertainty_um)(i, j) = static_cast<float>(std::sqrt(var) / n);
    }
  }
  return out;
}

std::optional<double> layer_parameter(const LayerMap& map, const std::string& name) {
  const std::string want = lower(name);
  std::optional<double> found;
  std::string found_key;
  for (const auto& [k, v] : map.info.parameters) {
    const std::string key = lower(k);
    const bool match =
        key == want || (key.size() > want.size() &&
                        key.compare(key.size() - want.size(), want.size(), want) == 0 &&
                        key[key.size() - want.size() - 1] == '.');
    if (!match) continue;
    if (found)
      throw InputError(fmt::format("layer {}: parameter '{}' matches both '{}' and '{}'", map.name,
                                   name, found_key, k));
    found = v;
    found_key = k;
  }
  return found;
}

std::optional<std::string> varying_parameter(const std::vector<LayerMap>& maps) {
  std::vector<std::string> varying;
  if (maps.empty()) return std::nullopt;
  for (const auto& [k, v] : maps[0].info.parameters) {
    bool all = true, differs = false;
    for (const auto& m : maps) {
      const auto it = m.info.parameters.find(k);
      if (it == m.info.parameters.end()) {
        all = false;
        break;
      }
      differs = differs || it->second != v;
    }
    if (all && differs) varying.push_back(k);
  }
  if (varying.size() != 1) return std::nullopt;
  return varying[0];
}

CompareResult compare_layers(const std::vector<LayerMap>& experiment_in,
                             const std::vector<LayerMap>& simulation_in,
                             const std::vector<std::optional<double>>& parameter,
                             const std::string& parameter_name, const CompareOptions& o) {
  check_inputs(experiment_in, simulation_in, parameter, parameter_name, o);
  CompareResult res;
  res.parameter_name = parameter_name;
  res.bootstrap_block_px = static_cast<std::size_t>(o.bootstrap_block_px);
  for (const auto& m : experiment_in)
    res.pixel_size_um = std::max(res.pixel_size_um, m.pixel_size_um);
  for (const auto& m : simulation_in)
    res.pixel_size_um = std::max(res.pixel_size_um, m.pixel_size_um);
  std::vector<int> sim_factors;
  const auto exp = to_common_pixel(experiment_in, res.pixel_size_um, "experimental",
                                   res.experiment_block_factors);
  const auto sim = to_common_pixel(simulation_in, res.pixel_size_um, "simulated", sim_factors);
  for (const auto& m : exp)
    res.experiment_names.push_back(m.name);

  LayerSetOptions so;
  so.summary = o.summary;
  so.band_sigma = o.band_sigma;
  res.experiment = summarize_set(exp, res.experiment_names, so);  // checks shapes
  const std::size_t J = exp.size();
  auto exp_sd = [&](auto get) -> std::optional<double> {
    std::vector<double> v;
    for (const auto& s : res.experiment.layers) {
      const std::optional<double> x = get(s);
      if (!x) return std::nullopt;
      v.push_back(*x);
    }
    if (J < 2) return std::nullopt;
    return sample_sd(v);
  };
  auto exp_mean = [&](auto get) {
    double m = 0;
    for (const auto& s : res.experiment.layers)
      m += *get(s);
    return m / static_cast<double>(J);
  };
  auto get_mean = [](const Summary& s) -> std::optional<double> { return s.mean_um; };
  auto get_var = [](const Summary& s) -> std::optional<double> { return s.variance_um2; };
  auto get_skew = [](const Summary& s) -> std::optional<double> { return s.skewness_g1; };
  auto get_cov = [](const Summary& s) -> std::optional<double> { return s.coverage; };
  auto get_pack = [](const Summary& s) { return s.packing_fraction; };
  res.sd_skewness = exp_sd(get_skew);
  res.sd_coverage = exp_sd(get_cov);
  res.sd_packing = exp_sd(get_pack);

  // The noise model applies when every experimental layer carries an uncertainty grid.
  bool have_sigma = true;
  for (const auto& m : exp)
    have_sigma = have_sigma && m.uncertainty_um.has_value();
  res.noise = have_sigma ? o.noise : NoiseModel::off;
  std::vector<double> sigmas;
  if (res.noise != NoiseModel::off) {
    const std::vector<float> pooled = pooled_sigmas(exp);
    sigmas = noise_sigmas(pooled, res.noise);
    res.noise_median_sigma_um = sigma_quantile(pooled, 0.5);
    double v = 0;
    for (double s : sigmas)
      v += s * s;
    res.noise_mean_variance_um2 = v / static_cast<double>(sigmas.size());
  }

  // The common grid.
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& s : res.experiment.layers)
    lo = std::min(lo, s.min_um), hi = std::max(hi, s.max_um);
  std::vector<Summary> sim_summary;
  for (const auto& m : sim) {
    sim_summary.push_back(summarize(m, o.summary));
    lo = std::min(lo, sim_summary.back().min_um);
    hi = std::max(hi, sim_summary.back().max_um);
  }
  if (!sigmas.empty()) {
    const double pad = 6.0 * *std::max_element(sigmas.begin(), sigmas.end());
    lo -= pad;
    hi += pad;
  }
  if (!(hi > lo)) hi = lo + 1.0;
  DepthBins grid{lo, (hi - lo) / static_cast<double>(o.grid_bins), o.grid_bins};
  res.grid_start_um = grid.lo;
  res.grid_step_um = grid.h;
  res.grid_bins = grid.count;

  std::vector<BinnedLayer> exp_binned;
  std::vector<std::vector<double>> exp_cdfs;
  for (const auto& m : exp) {
    exp_binned.push_back(bin_by_blocks(m, grid, o.bootstrap_block_px));
    exp_cdfs.push_back(cdf_of(histogram(m, grid)));
  }
  const Band band = band_of(exp_cdfs, o.band_sigma);
  const std::size_t stride = (grid.count + kDisplayPoints - 1) / kDisplayPoints;
  for (std::size_t k = stride - 1; k < grid.count; k += stride) {
    res.display_t_um.push_back(grid.lo + static_cast<double>(k + 1) * grid.h);
    res.display_mean.push_back(band.mean[k]);
    res.display_lower.push_back(band.lower[k]);
    res.display_upper.push_back(band.upper[k]);
  }
  auto thin = [&](const std::vector<double>& f) {
    std::vector<double> out;
    for (std::size_t k = stride - 1; k < f.size(); k += stride)
      out.push_back(f[k]);
    return out;
  };

  // The PSD band both sides resolve: from the largest 1/min(L_x, L_y) to the Nyquist frequency.
  const double f_hi = 1000.0 / (2.0 * res.pixel_size_um);
  double f_lo = 0;
  for (const auto* set : {&exp, &sim})
    for (const auto& m : *set)
      f_lo = std::max(f_lo, 1.0 / std::min(m.length_x_mm(), m.length_y_mm()));
  res.psd_f_lo_per_mm = f_lo;
  res.psd_f_hi_per_mm = f_hi;
  const bool psd_ok = f_hi > f_lo;
  std::vector<double> exp_density, exp_noise;
  SpectrumBins bins;
  if (psd_ok) {
    bins = band_bins(f_lo, f_hi, o.psd_bins_per_decade);
    const std::size_t nb = bins.edges_per_mm.size() - 1;
    exp_density.assign(nb, 0.0);
    exp_noise.assign(nb, 0.0);
    for (const auto& m : exp) {
      const BandDensity d = radial_density(m, bins, o.psd_window);
      for (std::size_t b = 0; b < nb; ++b) {
        exp_density[b] += d.density[b] / static_cast<double>(J);
        exp_noise[b] += d.noise[b] / static_cast<double>(J);
      }
    }
  }

  const std::vector<double> kernel =
      sigmas.empty() ? std::vector<double>{} : noise_kernel(sigmas, grid.h);
  std::vector<std::vector<double>> sim_raw, sim_noisy;
  const double e_mean = exp_mean(get_mean), e_var = exp_mean(get_var), e_skew = exp_mean(get_skew),
               e_cov = exp_mean(get_cov);
  for (std::size_t i = 0; i < sim.size(); ++i) {
    LayerComparison c;
    c.name = sim[i].name;
    c.parameter = parameter_name.empty() ? std::nullopt : parameter[i];
    c.summary = sim_summary[i];
    c.block_factor = sim_factors[i];
    const std::vector<double> hist = histogram(sim[i], grid);
    sim_raw.push_back(cdf_of(hist));
    c.raw = distances(sim_raw.back(), band, grid.h);
    c.cdf_raw = thin(sim_raw.back());
    if (!kernel.empty()) {
      sim_noisy.push_back(cdf_of(convolve(hist, kernel)));
      c.noise_aware = distances(sim_noisy.back(), band, grid.h);
      c.cdf_noise_aware = thin(sim_noisy.back());
    }
    const Summary& s = c.summary;
    c.mean_um = difference(s.mean_um, e_mean, res.experiment.sd_of_means_um);
    c.variance_um2 = difference(s.variance_um2, e_var, res.experiment.sd_of_variances_um2);
    if (res.noise_mean_variance_um2)
      c.variance_noise_aware_um2 =
          difference(s.variance_um2 + *res.noise_mean_variance_um2, e_var,
                     J < 2 ? std::nullopt : std::optional(res.experiment.sd_of_variances_um2));
    c.skewness_g1 = difference(s.skewness_g1, e_skew, res.sd_skewness);
    c.coverage = difference(s.coverage, e_cov, res.sd_coverage);
    bool packing = s.packing_fraction.has_value();
    for (const auto& es : res.experiment.layers)
      packing = packing && es.packing_fraction;
    if (packing)
      c.packing_fraction = difference(*s.packing_fraction, exp_mean(get_pack), res.sd_packing);
    c.psd_log_rms = kNaN;
    if (psd_ok) {
      const BandDensity d = radial_density(sim[i], bins, o.psd_window);
      c.psd_log_rms = log_rms(d.density, exp_density, c.psd_bins);
      if (res.noise != NoiseModel::off) {
        std::vector<double> with_noise(d.density);
        for (std::size_t b = 0; b < with_noise.size(); ++b)
          with_noise[b] += exp_noise[b];
        std::size_t used = 0;
        c.psd_log_rms_noise_aware = log_rms(with_noise, exp_density, used);
      }
    }
    res.layers.push_back(std::move(c));
  }

  if (parameter_name.empty()) return res;
  // Distinct parameter values, increasing.
  for (const auto& p : parameter)
    res.parameters.push_back(*p);
  std::sort(res.parameters.begin(), res.parameters.end());
  res.parameters.erase(std::unique(res.parameters.begin(), res.parameters.end()),
                       res.parameters.end());
  if (res.parameters.size() < 2) return res;
  res.log_parameter = res.parameters.front() > 0;
  std::vector<std::size_t> to_param;
  for (const auto& p : parameter)
    to_param.push_back(static_cast<std::size_t>(
        std::lower_bound(res.parameters.begin(), res.parameters.end(), *p) -
        res.parameters.begin()));
  const std::size_t P = res.parameters.size();

  // Distances by name: the bootstrapped CDF distances first, then the PSD ones.
  struct Named {
    std::string name;
    std::function<double(const LayerComparison&)> get;
    bool bootstrap;
  };
  std::vector<Named> named = {{"w1_um", [](const auto& c) { return c.raw.w1_um; }, true},
                              {"ks", [](const auto& c) { return c.raw.ks; }, true}};
  if (J >= 2) named.push_back({"band_exit", [](const auto& c) { return c.raw.band_exit; }, true});
  if (!kernel.empty()) {
    named.push_back(
        {"w1_um_noise_aware", [](const auto& c) { return c.noise_aware->w1_um; }, true});
    named.push_back({"ks_noise_aware", [](const auto& c) { return c.noise_aware->ks; }, true});
    if (J >= 2)
      named.push_back(
          {"band_exit_noise_aware", [](const auto& c) { return c.noise_aware->band_exit; }, true});
  }
  if (psd_ok) {
    named.push_back({"psd_log_rms", [](const auto& c) { return c.psd_log_rms; }, false});
    if (!kernel.empty())
      named.push_back({"psd_log_rms_noise_aware",
                       [](const auto& c) { return c.psd_log_rms_noise_aware.value_or(kNaN); },
                       false});
  }
  for (const auto& n : named) {
    std::vector<double> d;
    for (const auto& c : res.layers)
      d.push_back(n.get(c));
    const auto y = per_parameter(d, to_param, P);
    const Optimum op = optimum(res.parameters, y, res.log_parameter);
    BestMatch b;
    b.distance = n.name;
    b.index = op.index;
    b.parameter = res.parameters[op.index];
    b.distance_value = y[op.index];
    b.curve = y;
    b.at_edge = op.at_edge;
    b.interpolated = op.interpolated;
    res.best.push_back(b);
  }

  // Block bootstrap of the experimental set for the CDF distances.
  if (o.bootstrap_resamples == 0) return res;
  std::mt19937_64 rng(o.seed);
  std::vector<std::vector<double>> optima(named.size()), members(named.size());
  std::vector<std::size_t> at_edge(named.size(), 0);
  std::vector<std::vector<double>> cdfs(J);
  for (std::size_t r = 0; r < o.bootstrap_resamples; ++r) {
    for (std::size_t j = 0; j < J; ++j) {
      const BinnedLayer& L = exp_binned[std::uniform_int_distribution<std::size_t>(0, J - 1)(rng)];
      const std::size_t blocks = L.block_start.size() - 1;
      std::uniform_int_distribution<std::size_t> pick(0, blocks - 1);
      std::vector<double> h(grid.count, 0.0);
      for (std::size_t b = 0; b < blocks; ++b) {
        const std::size_t k = pick(rng);
        for (std::size_t i = L.block_start[k]; i < L.block_start[k + 1]; ++i)
          h[L.bins[i]] += 1.0;
      }
      cdfs[j] = cdf_of(std::move(h));
    }
    const Band rb = band_of(cdfs, o.band_sigma);
    std::vector<CdfDistances> raw, noisy;
    for (std::size_t i = 0; i < sim.size(); ++i) {
      raw.push_back(distances(sim_raw[i], rb, grid.h));
      if (!kernel.empty()) noisy.push_back(distances(sim_noisy[i], rb, grid.h));
    }
    for (std::size_t n = 0; n < named.size(); ++n) {
      if (!named[n].bootstrap) continue;
      std::vector<double> d;
      for (std::size_t i = 0; i < sim.size(); ++i) {
        LayerComparison c;
        c.raw = raw[i];
        if (!kernel.empty()) c.noise_aware = noisy[i];
        d.push_back(named[n].get(c));
      }
      const Optimum op = optimum(res.parameters, per_parameter(d, to_param, P), res.log_parameter);
      if (op.at_edge) ++at_edge[n];
      optima[n].push_back(op.interpolated.value_or(res.parameters[op.index]));
      members[n].push_back(res.parameters[op.index]);
    }
  }
  for (std::size_t n = 0; n < named.size(); ++n) {
    if (!named[n].bootstrap) continue;
    res.best[n].resamples = optima[n].size();
    res.best[n].resamples_at_edge = at_edge[n];
    res.best[n].lower_16 = percentile_of_values(optima[n], 16.0);
    res.best[n].upper_84 = percentile_of_values(optima[n], 84.0);
    res.best[n].member_lower_16 = percentile_of_values(members[n], 16.0);
    res.best[n].member_upper_84 = percentile_of_values(members[n], 84.0);
  }
  return res;
}

}  // namespace layerscope
