#include "layerscope/dem/size_distribution.hpp"

#include <fmt/format.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_fit.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "layerscope/error.hpp"

namespace layerscope::dem {

void LogNormalRadius::validate() const {
  if (!(median_m > 0))
    throw ConfigError(fmt::format("particles.radius.median_m = {}; expected > 0", median_m));
  if (!(sigma >= 0))
    throw ConfigError(fmt::format("particles.radius.sigma = {}; expected >= 0", sigma));
  if (!(min_m > 0) || !(max_m > min_m)) {
    throw ConfigError(fmt::format(
        "particles.radius: min_m = {}, max_m = {}; expected 0 < min < max", min_m, max_m));
  }
  if (mode == CutoffMode::truncate &&
      (gsl_cdf_ugaussian_P(std::log(max_m / median_m) / sigma) -
       gsl_cdf_ugaussian_P(std::log(min_m / median_m) / sigma)) < 1e-6) {
    throw ConfigError(
        "particles.radius: [min_m, max_m] holds almost no probability; truncation cannot draw");
  }
}

std::vector<double> LogNormalRadius::sample(std::size_t n, unsigned long seed) const {
  validate();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> z(std::log(median_m), sigma);
  std::vector<double> r(n);
  for (auto& v : r) {
    double x = std::exp(z(rng));
    if (mode == CutoffMode::clamp) {
      x = std::clamp(x, min_m, max_m);
    } else {
      while (x < min_m || x > max_m)
        x = std::exp(z(rng));
    }
    v = x;
  }
  return r;
}

double LogNormalRadius::quantile_m(double p) const {
  return median_m * std::exp(sigma * gsl_cdf_ugaussian_Pinv(p));
}

LogNormalFit fit_lognormal_d10_d50_d90(double d10, double d50, double d90) {
  if (!(d10 > 0 && d50 > d10 && d90 > d50)) {
    throw ConfigError(
        fmt::format("D10/D50/D90 = {}/{}/{}; expected 0 < D10 < D50 < D90", d10, d50, d90));
  }
  const double z[3] = {gsl_cdf_ugaussian_Pinv(0.1), 0.0, gsl_cdf_ugaussian_Pinv(0.9)};
  const double y[3] = {std::log(d10), std::log(d50), std::log(d90)};
  double c0 = 0, c1 = 0, cov00 = 0, cov01 = 0, cov11 = 0, sumsq = 0;
  gsl_fit_linear(z, 1, y, 1, 3, &c0, &c1, &cov00, &cov01, &cov11, &sumsq);
  LogNormalFit f;
  f.median_diameter = std::exp(c0);
  f.sigma = c1;
  f.d10 = std::exp(c0 + c1 * z[0]);
  f.d50 = std::exp(c0);
  f.d90 = std::exp(c0 + c1 * z[2]);
  return f;
}

}  // namespace layerscope::dem
