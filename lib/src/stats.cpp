#include "layerscope/stats.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>

#include "layerscope/error.hpp"
#include "layerscope/parallel.hpp"

namespace layerscope {
namespace {

/// The valid depths: a view of the map itself when every pixel is valid, else a packed copy.
struct ValidValues {
  std::vector<float> copy;
  std::span<const float> view;
};
ValidValues valid_values(const LayerMap& map) {
  ValidValues out;
  const float* d = map.depth_um.data();
  const auto n = static_cast<std::size_t>(map.depth_um.size());
  const std::size_t nvalid = valid_count(map);
  if (nvalid == n) {
    out.view = std::span<const float>(d, n);
    return out;
  }
  out.copy.reserve(nvalid);
  const std::uint8_t* ok = map.valid.data();
  for (std::size_t i = 0; i < n; ++i) {
    if (ok[i]) out.copy.push_back(d[i]);
  }
  out.view = out.copy;
  return out;
}

/// Exact order statistics by histogram selection (two O(N) passes instead of one nth_element per
/// percentile): values are binned by a monotone map of their value, the bin holding each wanted
/// rank is found from the cumulative counts, and only those bins' elements are sorted.
std::vector<double> order_statistics(std::span<const float> v,
                                     const std::vector<std::size_t>& ranks) {
  std::vector<double> out(ranks.size());
  if (ranks.empty()) return out;
  const auto [lo_it, hi_it] = std::minmax_element(v.begin(), v.end());
  const double lo = *lo_it, hi = *hi_it;
  if (!(hi > lo)) {
    std::fill(out.begin(), out.end(), lo);
    return out;
  }
  constexpr std::size_t kBins = 1 << 16;
  const double scale = static_cast<double>(kBins) / (hi - lo);
  auto bin_of = [&](float x) {
    const auto b = static_cast<std::size_t>((static_cast<double>(x) - lo) * scale);
    return b < kBins ? b : kBins - 1;
  };
  std::vector<std::size_t> count(kBins, 0);
  for (float x : v)
    ++count[bin_of(x)];
  std::vector<std::size_t> first(kBins + 1, 0);  // first rank in each bin
  for (std::size_t b = 0; b < kBins; ++b)
    first[b + 1] = first[b] + count[b];
  std::vector<std::size_t> bin_of_rank(ranks.size());
  std::vector<std::int32_t> slot(kBins, -1);
  std::vector<std::vector<float>> gathered;
  for (std::size_t i = 0; i < ranks.size(); ++i) {
    const std::size_t b =
        static_cast<std::size_t>(std::upper_bound(first.begin(), first.end(), ranks[i]) -
                                 first.begin()) -
        1;
    bin_of_rank[i] = b;
    if (slot[b] < 0) {
      slot[b] = static_cast<std::int32_t>(gathered.size());
      gathered.emplace_back();
      gathered.back().reserve(count[b]);
    }
  }
  for (float x : v) {
    const auto s = slot[bin_of(x)];
    if (s >= 0) gathered[static_cast<std::size_t>(s)].push_back(x);
  }
  for (auto& g : gathered)
    std::sort(g.begin(), g.end());
  for (std::size_t i = 0; i < ranks.size(); ++i) {
    const std::size_t b = bin_of_rank[i];
    out[i] = gathered[static_cast<std::size_t>(slot[b])][ranks[i] - first[b]];
  }
  return out;
}

/// numpy "linear" percentiles (Hyndman–Fan type 7) of v.
std::vector<Percentile> percentiles_of(std::span<const float> v, const std::vector<double>& p) {
  std::vector<Percentile> out;
  if (v.empty()) return out;
  const double n1 = static_cast<double>(v.size() - 1);
  std::vector<std::size_t> ranks;
  for (double q : p) {
    if (!(q >= 0.0 && q <= 100.0)) {
      throw ConfigError(fmt::format("percentile {} is outside [0, 100]", q));
    }
    const auto i = static_cast<std::size_t>(std::floor(n1 * q / 100.0));
    ranks.push_back(i);
    ranks.push_back(std::min(i + 1, v.size() - 1));
  }
  const auto x = order_statistics(v, ranks);
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double h = n1 * p[k] / 100.0;
    const double frac = h - std::floor(h);
    const double a = x[2 * k], b = x[2 * k + 1];
    out.push_back({p[k], frac > 0.0 ? a + frac * (b - a) : a});
  }
  return out;
}

CoverageThreshold coverage_threshold_given(const CoverageOptions& options,
                                           std::optional<double> median_sigma_um) {
  if (options.threshold_um) return {*options.threshold_um, "explicit"};
  if (median_sigma_um) {
    return {options.k_sigma * *median_sigma_um, fmt::format("{}*median(sigma)", options.k_sigma)};
  }
  return {0.0, "zero"};
}

}  // namespace

CoverageThreshold coverage_threshold(const LayerMap& map, const CoverageOptions& options) {
  std::optional<double> median_sigma;
  if (map.uncertainty_um) {
    std::vector<float> sig;
    sig.reserve(valid_count(map));
    const float* sd = map.uncertainty_um->data();
    for (Eigen::Index i = 0; i < map.depth_um.size(); ++i)
      if (map.is_valid(i / map.cols(), i % map.cols())) sig.push_back(sd[i]);
    if (!sig.empty()) median_sigma = percentiles_of(sig, {50.0})[0].value_um;
  }
  return coverage_threshold_given(options, median_sigma);
}

double percentile_of_values(std::vector<double> v, double p) {
  if (v.empty()) throw AnalysisError("percentile of no values");
  std::sort(v.begin(), v.end());
  const double pos = (static_cast<double>(v.size()) - 1.0) * p / 100.0;
  const auto i = static_cast<std::size_t>(std::floor(pos));
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

std::vector<Percentile> percentiles_linear(const LayerMap& map, const std::vector<double>& p) {
  return percentiles_of(valid_values(map).view, p);
}

Summary summarize(const LayerMap& map, const SummaryOptions& options) {
  Summary s;
  s.total_pixels = static_cast<std::size_t>(map.depth_um.size());
  s.pixel_size_um = map.pixel_size_um;
  const auto values = valid_values(map);
  const auto v = values.view;
  const std::size_t n = v.size();
  if (n == 0) throw AnalysisError(fmt::format("map '{}' has no valid pixel", map.name));
  s.valid_pixels = n;
  const auto nn = static_cast<std::ptrdiff_t>(n);
  const float* x = v.data();

  // Corrected two-pass central moments in float64, deterministic for any thread count.
  constexpr std::ptrdiff_t kBlock = 1 << 15;
  struct First {
    double sum = 0.0;
    float lo = std::numeric_limits<float>::infinity();
    float hi = -std::numeric_limits<float>::infinity();
  };
  const First f = detail::block_reduce(
      nn, kBlock, First{},
      [x](First& a, std::ptrdiff_t b, std::ptrdiff_t e) {
        for (std::ptrdiff_t i = b; i < e; ++i) {
          a.sum += x[i];
          a.lo = std::min(a.lo, x[i]);
          a.hi = std::max(a.hi, x[i]);
        }
      },
      [](First& t, const First& a) {
        t.sum += a.sum;
        t.lo = std::min(t.lo, a.lo);
        t.hi = std::max(t.hi, a.hi);
      });
  const double nd = static_cast<double>(n);
  const double mean = f.sum / nd;
  struct Second {
    double d1 = 0.0, d2 = 0.0, d3 = 0.0;
  };
  const Second m = detail::block_reduce(
      nn, kBlock, Second{},
      [x, mean](Second& a, std::ptrdiff_t b, std::ptrdiff_t e) {
        for (std::ptrdiff_t i = b; i < e; ++i) {
          const double d = x[i] - mean;
          a.d1 += d;
          a.d2 += d * d;
          a.d3 += d * d * d;
        }
      },
      [](Second& t, const Second& a) {
        t.d1 += a.d1;
        t.d2 += a.d2;
        t.d3 += a.d3;
      });
  const double corr = m.d1 / nd;  // compensates the rounding of the mean
  const double m2 = m.d2 / nd - corr * corr;
  const double m3 = m.d3 / nd - 3.0 * corr * m2 - corr * corr * corr;
  const float lo = f.lo, hi = f.hi;
  s.mean_um = mean;
  s.variance_um2 = std::max(m2, 0.0);
  s.sample_variance_um2 = n > 1 ? s.variance_um2 * nd / (nd - 1.0) : 0.0;
  s.std_um = std::sqrt(s.variance_um2);
  if (s.variance_um2 > 0.0) {
    s.skewness_g1 = m3 / std::pow(s.variance_um2, 1.5);
    s.skewness_G1 = n > 2 ? std::sqrt(nd * (nd - 1.0)) / (nd - 2.0) * s.skewness_g1 : 0.0;
  }
  s.min_um = lo;
  s.max_um = hi;

  // Coverage threshold.
  if (map.uncertainty_um) {
    std::vector<float> sig;
    sig.reserve(n);
    const float* sd = map.uncertainty_um->data();
    for (Eigen::Index i = 0; i < map.depth_um.size(); ++i) {
      if (map.valid.size() == 0 || map.valid.data()[i]) sig.push_back(sd[i]);
    }
    s.median_uncertainty_um = percentiles_of(sig, {50.0})[0].value_um;
    double ss = 0;
    for (float sv : sig)
      ss += static_cast<double>(sv) * sv;
    s.mean_statistical_um = std::sqrt(ss) / static_cast<double>(sig.size());
  }
  if (map.systematic_um) {
    double sum = 0;
    std::size_t k = 0;
    const float* b = map.systematic_um->data();
    for (Eigen::Index i = 0; i < map.depth_um.size(); ++i)
      if (map.valid.size() == 0 || map.valid.data()[i]) sum += b[i], ++k;
    s.mean_systematic_um = sum / static_cast<double>(k);
  }
  const auto threshold = coverage_threshold_given(options.coverage, s.median_uncertainty_um);
  s.coverage_threshold_um = threshold.tau_um;
  s.coverage_threshold_rule = threshold.rule;
  const double tau = s.coverage_threshold_um;
  const std::size_t covered = detail::block_reduce(
      nn, kBlock, std::size_t{0},
      [x, tau](std::size_t& a, std::ptrdiff_t b, std::ptrdiff_t e) {
        for (std::ptrdiff_t i = b; i < e; ++i)
          a += (x[i] > tau) ? 1U : 0U;
      },
      [](std::size_t& t, std::size_t a) { t += a; });
  s.coverage = static_cast<double>(covered) / nd;

  s.nominal_thickness_um =
      options.nominal_thickness_um ? options.nominal_thickness_um : map.info.nominal_thickness_um;
  if (s.nominal_thickness_um) {
    if (!(*s.nominal_thickness_um > 0.0)) {
      throw ConfigError(
          fmt::format("nominal thickness is {} µm; expected > 0", *s.nominal_thickness_um));
    }
    s.packing_fraction = s.mean_um / *s.nominal_thickness_um;
  }
  s.percentiles = percentiles_of(v, options.percentiles);
  return s;
}

std::vector<double> empirical_cdf(const LayerMap& map, const CdfGrid& grid) {
  if (grid.count == 0 || !(grid.step_um > 0.0)) {
    throw ConfigError("CDF grid needs a positive step and at least one point");
  }
  if (grid.count > kMaxCdfPoints) {
    throw ConfigError(fmt::format("CDF grid of {} points; at most {} allowed (use a larger step)",
                                  grid.count, kMaxCdfPoints));
  }
  if (valid_count(map) == 0)
    throw AnalysisError(fmt::format("map '{}' has no valid pixel", map.name));
  // Histogram of the grid index j(t) = min{ j : t ≤ grid(j) }, then a cumulative sum: O(N).
  std::vector<std::size_t> hist(grid.count + 1, 0);
  std::size_t n = 0;
  const auto last = static_cast<std::ptrdiff_t>(grid.count);
  for (Eigen::Index i = 0; i < map.depth_um.size(); ++i) {
    if (map.valid.size() != 0 && !map.valid.data()[i]) continue;
    const double t = map.depth_um.data()[i];
    ++n;
    double q = std::ceil((t - grid.start_um) / grid.step_um);
    auto j = static_cast<std::ptrdiff_t>(std::clamp(q, -1.0, static_cast<double>(last)));
    j = std::max<std::ptrdiff_t>(j, 0);
    while (j > 0 && t <= grid.at(static_cast<std::size_t>(j - 1)))
      --j;
    while (j < last && t > grid.at(static_cast<std::size_t>(j)))
      ++j;
    ++hist[static_cast<std::size_t>(j)];  // j == count: above the grid
  }
  std::vector<double> cdf(grid.count);
  std::size_t acc = 0;
  for (std::size_t j = 0; j < grid.count; ++j) {
    acc += hist[j];
    cdf[j] = n ? static_cast<double>(acc) / static_cast<double>(n) : 0.0;
  }
  return cdf;
}

CdfBand cdf_band(const std::vector<std::vector<double>>& cdfs, double band_sigma) {
  CdfBand b;
  if (cdfs.empty()) return b;
  const std::size_t G = cdfs[0].size();
  const double J = static_cast<double>(cdfs.size());
  b.mean.assign(G, 0.0);
  b.sd.assign(G, 0.0);
  b.lower.assign(G, 0.0);
  b.upper.assign(G, 0.0);
  for (std::size_t g = 0; g < G; ++g) {
    double mu = 0.0;
    for (const auto& c : cdfs)
      mu += c[g];
    mu /= J;
    double ss = 0.0;
    for (const auto& c : cdfs)
      ss += (c[g] - mu) * (c[g] - mu);
    const double sd = cdfs.size() > 1 ? std::sqrt(ss / (J - 1.0)) : 0.0;
    b.mean[g] = mu;
    b.sd[g] = sd;
    b.lower[g] = std::clamp(mu - band_sigma * sd, 0.0, 1.0);
    b.upper[g] = std::clamp(mu + band_sigma * sd, 0.0, 1.0);
  }
  return b;
}

LayerSetStats summarize_set(const std::vector<LayerMap>& maps,
                            const std::vector<std::string>& names, const LayerSetOptions& options) {
  if (maps.empty()) throw InputError("layer set is empty; expected at least one map");
  auto name = [&](std::size_t i) { return i < names.size() ? names[i] : maps[i].name; };
  for (std::size_t i = 1; i < maps.size(); ++i) {
    if (maps[i].rows() != maps[0].rows() || maps[i].cols() != maps[0].cols()) {
      throw InputError(fmt::format("layer set mixes shapes: {} is {}×{} but {} is {}×{}", name(i),
                                   maps[i].rows(), maps[i].cols(), name(0), maps[0].rows(),
                                   maps[0].cols()));
    }
    if (std::abs(maps[i].pixel_size_um - maps[0].pixel_size_um) >
        1e-9 * std::abs(maps[0].pixel_size_um)) {
      throw InputError(fmt::format("layer set mixes pixel sizes: {} has {} µm but {} has {} µm",
                                   name(i), maps[i].pixel_size_um, name(0), maps[0].pixel_size_um));
    }
  }
  LayerSetStats st;
  st.band_sigma = options.band_sigma;
  st.layer_count = maps.size();
  for (const auto& m : maps)
    st.layers.push_back(summarize(m, options.summary));
  const double J = static_cast<double>(maps.size());
  auto mean_sd = [&](auto get, double& mean, double& sd) {
    mean = 0.0;
    for (const auto& s : st.layers)
      mean += get(s);
    mean /= J;
    double ss = 0.0;
    for (const auto& s : st.layers)
      ss += (get(s) - mean) * (get(s) - mean);
    sd = maps.size() > 1 ? std::sqrt(ss / (J - 1.0)) : 0.0;
  };
  mean_sd([](const Summary& s) { return s.mean_um; }, st.mean_of_means_um, st.sd_of_means_um);
  mean_sd([](const Summary& s) { return s.variance_um2; }, st.mean_of_variances_um2,
          st.sd_of_variances_um2);

  if (options.grid) {
    st.grid = *options.grid;
  } else {
    bool all_nominal = true;
    double h0 = 0.0;
    for (const auto& s : st.layers) {
      if (!s.nominal_thickness_um)
        all_nominal = false;
      else
        h0 = std::max(h0, *s.nominal_thickness_um);
    }
    if (all_nominal) {
      if (!(2.0 * h0 / 0.5 + 1.0 <= static_cast<double>(kMaxCdfPoints))) {
        throw ConfigError(fmt::format(
            "nominal thickness {} um gives a CDF grid of more than {} points", h0, kMaxCdfPoints));
      }
      st.grid = {0.0, 0.5, static_cast<std::size_t>(std::llround(2.0 * h0 / 0.5)) + 1};
    } else {
      double lo = st.layers[0].min_um, hi = st.layers[0].max_um;
      for (const auto& s : st.layers)
        lo = std::min(lo, s.min_um), hi = std::max(hi, s.max_um);
      const std::size_t count = 400;
      const double step = hi > lo ? (hi - lo) / static_cast<double>(count - 1) : 1.0;
      st.grid = {lo, step, count};
    }
  }
  std::vector<std::vector<double>> cdfs;
  for (const auto& m : maps)
    cdfs.push_back(empirical_cdf(m, st.grid));
  CdfBand band = cdf_band(cdfs, st.band_sigma);
  st.cdf_mean = std::move(band.mean);
  st.cdf_sd = std::move(band.sd);
  st.cdf_lower = std::move(band.lower);
  st.cdf_upper = std::move(band.upper);
  return st;
}

}  // namespace layerscope
