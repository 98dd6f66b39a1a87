#include "layerscope/xray/noise.hpp"

#include <fmt/format.h>
#include <gsl/gsl_fit.h>

#include <cmath>
#include <utility>

#include "layerscope/error.hpp"
#include "layerscope/parallel.hpp"

namespace layerscope::xray {

PhotonTransferFit photon_transfer(const std::string& dark, const std::vector<std::string>& flats,
                                  const AccumulateOptions& options) {
  if (flats.size() < 2) {
    throw InputError(fmt::format("photon transfer needs flat stacks at ≥ 2 exposure levels; got {}",
                                 flats.size()));
  }
  AccumulateOptions o = options;
  o.progress = {};
  const StackSums d = accumulate_stack(dark, "dark", o);
  PhotonTransferFit fit;
  std::vector<double> x, y;
  o.variance_frames = static_cast<std::size_t>(-1);
  for (const auto& f : flats) {
    // Every frame of the stack is read and validated (sizes, depths, truncation) and enters the
    // estimate: per pixel the unbiased temporal variance over the J frames, averaged over pixels
    // (fixed-pattern noise cancels), against the mean signal above the dark.
    const StackSums s = accumulate_stack(f, "flat", o);
    if (s.frames < 2) {
      throw InputError(fmt::format("flat stack {}: needs at least two frames", f));
    }
    if (s.width != d.width || s.height != d.height) {
      throw InputError(fmt::format("flat stack {}: frames are {}×{}, the dark stack's {}×{}", f,
                                   s.width, s.height, d.width, d.height));
    }
    double mean = 0.0, var = 0.0;
    const std::size_t n = s.sum.size();
    for (std::size_t i = 0; i < n; ++i) {
      mean += s.mean(i) - d.mean(i);
      var += s.variance(i);
    }
    mean /= static_cast<double>(n);
    var /= static_cast<double>(n);
    fit.points.push_back({f, mean, var});
    x.push_back(mean);
    y.push_back(var);
  }
  // Weighted least squares: a variance estimated from n pixels has a relative standard error of
  // sqrt(2/n) whatever its size, so weights 1/var² keep the low levels (which fix σ_read²) in play.
  std::vector<double> w(y.size());
  for (std::size_t i = 0; i < y.size(); ++i)
    w[i] = y[i] > 0 ? 1.0 / (y[i] * y[i]) : 0.0;
  double c0 = 0, c1 = 0, cov00 = 0, cov01 = 0, cov11 = 0, chisq = 0;
  gsl_fit_wlinear(x.data(), 1, w.data(), 1, y.data(), 1, x.size(), &c0, &c1, &cov00, &cov01, &cov11,
                  &chisq);
  double sumsq = 0.0;
  for (std::size_t i = 0; i < y.size(); ++i)
    sumsq += std::pow(y[i] - c0 - c1 * x[i], 2);
  fit.gain_dn_per_quantum = c1;
  fit.intercept_dn2 = c0;
  fit.read_noise_dn = c0 > 0 ? std::sqrt(c0) : 0.0;
  // The weights are relative (1/var²), so scale the covariance by the reduced chi-square.
  const double dof = x.size() > 2 ? static_cast<double>(x.size() - 2) : 1.0;
  fit.slope_stderr = std::sqrt(cov11 * chisq / dof);
  double ym = 0.0, ss = 0.0;
  for (double v : y)
    ym += v / static_cast<double>(y.size());
  for (double v : y)
    ss += (v - ym) * (v - ym);
  fit.r2 = ss > 0 ? 1.0 - sumsq / ss : 1.0;
  if (!(c1 > 0)) {
    throw AnalysisError(
        fmt::format("photon transfer: fitted gain {} DN/quantum is not positive; are "
                    "the exposure levels different?",
                    c1));
  }
  return fit;
}

double gain_from_stacks(const StackSums& dark, const StackSums& flat,
                        const std::vector<std::uint8_t>& good) {
  if (flat.variance_frames < 2 || dark.variance_frames < 2) {
    throw ConfigError(fmt::format(
        "cannot estimate the detector gain: need ≥ 2 baseline and ≥ 2 dark frames (have {} and "
        "{}); set noise.gain_dn_per_quantum (e.g. from `layerscope xray gain`)",
        flat.frames, dark.frames));
  }
  using Acc = std::pair<double, std::size_t>;  // Σ (σ²_flat − σ²_dark) / signal, pixels
  const auto [acc, n] = detail::block_reduce(
      static_cast<std::ptrdiff_t>(flat.sum.size()), 1 << 16, Acc{0.0, 0},
      [&](Acc& a, std::ptrdiff_t lo, std::ptrdiff_t hi) {
        for (auto i = static_cast<std::size_t>(lo); i < static_cast<std::size_t>(hi); ++i) {
          if (!good[i]) continue;
          const double signal = flat.mean(i) - dark.mean(i);
          if (!(signal > 0.0)) continue;
          a.first += (flat.variance(i) - dark.variance(i)) / signal;
          ++a.second;
        }
      },
      [](Acc& t, const Acc& p) { t.first += p.first, t.second += p.second; });
  if (n == 0) throw AnalysisError("cannot estimate the detector gain: no good pixel");
  const double k = acc / static_cast<double>(n);
  if (!(k > 0.0))
    throw AnalysisError(fmt::format("estimated gain {} DN/quantum is not positive", k));
  return k;
}

}  // namespace layerscope::xray
