// The log-normal particle size distribution: cut-offs, seeding and the fit to D10/D50/D90.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "layerscope/dem/size_distribution.hpp"

namespace layerscope::dem {
namespace {

TEST(SizeDistribution, ClampPutsTenPercentAtTheLowerCutoff) {
  // R_min = 10.1117 µm is the 10th percentile (docs/physics.md A.9): 10 % of the clamped draws sit on
  // it.
  LogNormalRadius d;
  const auto r = d.sample(200000, 42);
  const auto at_min = std::count(r.begin(), r.end(), d.min_m);
  EXPECT_NEAR(static_cast<double>(at_min) / 200000.0, 0.100, 0.003);
  EXPECT_NEAR(d.quantile_m(0.1), 10.1117e-6, 0.001e-6);
  d.mode = CutoffMode::truncate;
  const auto t = d.sample(20000, 42);
  EXPECT_EQ(std::count_if(t.begin(), t.end(), [&](double x) { return x < d.min_m || x > d.max_m; }),
            0);
  EXPECT_EQ(d.sample(100, 7), d.sample(100, 7));  // seeded
}

TEST(SizeDistribution, FitReproducesTable1Ti64CoarseWithin1Percent) {
  // Seed paper Table 1, Ti-6Al-4V 15–45 µm: D10 23.4, D50 31.5, D90 43.4 µm.
  const auto f = fit_lognormal_d10_d50_d90(23.4, 31.5, 43.4);
  EXPECT_NEAR(f.d10, 23.4, 0.01 * 23.4);
  EXPECT_NEAR(f.d50, 31.5, 0.01 * 31.5);
  EXPECT_NEAR(f.d90, 43.4, 0.01 * 43.4);
  // Least squares in log space has the closed form σ = Σ z ln D / Σ z², ln D50 = mean ln D.
  const double z = 1.2815515655446004;
  EXPECT_NEAR(f.sigma, (std::log(43.4) - std::log(23.4)) / (2 * z), 1e-12);
  EXPECT_NEAR(std::log(f.median_diameter), (std::log(23.4) + std::log(31.5) + std::log(43.4)) / 3,
              1e-12);
}

TEST(SizeDistribution, FitOfTheOtherTable1PowdersIsTheLeastSquaresOptimum) {
  // Seed paper Table 1, Ti-6Al-4V 0–20 µm (9.3 / 14.0 / 19.1) and Al-10Si-Mg 20–63 µm
  // (32.7 / 44.7 / 64.9). Their D50² is 10 % and 6 % off D10·D90, so no log-normal meets all three
  // to 1 %: the least-squares optimum in log space misses them by +1.65 / −3.23 / +1.65 % and
  // −1.00 / +2.03 / −1.00 %. References: scipy.optimize.least_squares on ln D(z) − ln D_measured
  // (Debian's python3-scipy, z from scipy.stats.norm.ppf), not this code.
  struct Ref {
    double d10, d50, d90, sigma, median, f10, f50, f90;
  };
  for (const Ref& r :
       {Ref{9.3, 14.0, 19.1, 0.2807822776, 13.5481953634, 9.4538, 13.5482, 19.4159},
        Ref{32.7, 44.7, 64.9, 0.2674385347, 45.6071909821, 32.3731, 45.6072, 64.2513}}) {
    const auto f = fit_lognormal_d10_d50_d90(r.d10, r.d50, r.d90);
    EXPECT_NEAR(f.sigma, r.sigma, 1e-9);
    EXPECT_NEAR(f.median_diameter, r.median, 1e-8);
    EXPECT_NEAR(f.d10, r.f10, 1e-4);
    EXPECT_NEAR(f.d50, r.f50, 1e-4);
    EXPECT_NEAR(f.d90, r.f90, 1e-4);
  }
}

}  // namespace
}  // namespace layerscope::dem
