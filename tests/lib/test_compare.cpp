// Experiment-vs-simulation distances against closed forms (normal samples), block averaging and
// the best-match logic against hand-made sets.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "layerscope/compare.hpp"
#include "layerscope/error.hpp"
#include "test_util.hpp"

namespace layerscope {
namespace {

LayerMap normal_map(Eigen::Index n, double mean, double sd, unsigned seed, double pixel = 10.0) {
  LayerMap m = test::white_noise(n, n, seed, mean, sd);
  m.pixel_size_um = pixel;
  m.name = fmt::format("n{}", seed);
  return m;
}

double phi(double z) {
  return 0.5 * std::erfc(-z / std::sqrt(2.0));
}

CompareOptions fast() {
  CompareOptions o;
  o.bootstrap_resamples = 0;
  return o;
}

// Two normal samples N(μ, σ²) and N(μ + Δ, σ²): W1 = Δ and KS = 2Φ(Δ / 2σ) − 1 (the CDFs differ
// most at the midpoint). Sampling error of either is about σ·sqrt(2/N) and sqrt(2/N).
TEST(Compare, ShiftedNormalsGiveTheClosedFormW1AndKs) {
  const double sigma = 10.0, n = 400.0;
  for (double delta : {2.0, 5.0, 15.0}) {
    const LayerMap e = normal_map(400, 50.0, sigma, 1);
    const LayerMap s = normal_map(400, 50.0 + delta, sigma, 2);
    const CompareResult r = compare_layers({e}, {s}, {std::nullopt}, "", fast());
    const double tol_w1 = 4.0 * sigma * std::sqrt(2.0 / (n * n)) + r.grid_step_um;
    EXPECT_NEAR(r.layers[0].raw.w1_um, delta, tol_w1) << "delta " << delta;
    EXPECT_NEAR(r.layers[0].raw.ks, 2.0 * phi(delta / (2.0 * sigma)) - 1.0,
                4.0 * std::sqrt(2.0 / (n * n)) + 0.01)
        << "delta " << delta;
    EXPECT_TRUE(std::isnan(r.layers[0].raw.band_exit));  // J = 1: no band
    EXPECT_NEAR(r.layers[0].mean_um.value, delta, 0.2);
  }
}

// Noise-aware: the experiment is the simulation plus N(0, σn²) per pixel; blurring the simulation
// with the measured σ takes W1 from about |E|X+ε| − ...| > 0 down to the sampling error.
TEST(Compare, NoiseAwareDistanceRemovesTheDetectorNoise) {
  const double sn = 4.0;
  LayerMap s = normal_map(300, 40.0, 6.0, 3);
  std::vector<LayerMap> exp;
  for (unsigned j = 0; j < 3; ++j) {
    LayerMap e = s;
    e.name = fmt::format("e{}", j);
    std::mt19937_64 rng(10 + j);
    std::normal_distribution<double> noise(0.0, sn);
    for (Eigen::Index i = 0; i < e.depth_um.size(); ++i)
      e.depth_um.data()[i] += static_cast<float>(noise(rng));
    e.uncertainty_um = DepthGrid::Constant(e.rows(), e.cols(), static_cast<float>(sn));
    exp.push_back(e);
  }
  const CompareResult r = compare_layers(exp, {s}, {std::nullopt}, "", fast());
  ASSERT_TRUE(r.layers[0].noise_aware);
  // Raw: N(40, 36) against N(40, 52): W1 = (sqrt(52) − 6) · E|Z| · ... ≈ 1.21 · 0.798 = 0.97 µm.
  EXPECT_NEAR(r.layers[0].raw.w1_um, (std::sqrt(52.0) - 6.0) * std::sqrt(2.0 / M_PI), 0.1);
  EXPECT_LT(r.layers[0].noise_aware->w1_um, 0.1);
  EXPECT_LT(r.layers[0].noise_aware->band_exit, r.layers[0].raw.band_exit);
  ASSERT_TRUE(r.noise_mean_variance_um2);
  EXPECT_NEAR(*r.noise_mean_variance_um2, sn * sn, 1e-4);
  EXPECT_NEAR(r.layers[0].variance_noise_aware_um2->value, 0.0, 1.5);
}

TEST(Compare, BlockAverageKeepsTheMeanAndDividesIndependentNoise) {
  LayerMap m = normal_map(64, 30.0, 5.0, 4, 5.0);
  m.uncertainty_um = DepthGrid::Constant(64, 64, 2.0f);
  m.valid(3, 3) = 0;
  const LayerMap b = block_average(m, 4);
  EXPECT_EQ(b.rows(), 16);
  EXPECT_DOUBLE_EQ(b.pixel_size_um, 20.0);
  EXPECT_EQ(b.valid(0, 0), 0);  // the block holding the invalid pixel
  EXPECT_NEAR((*b.uncertainty_um)(5, 5), 2.0 / 4.0, 1e-6);
  double direct = 0;
  for (int a = 0; a < 4; ++a)
    for (int c = 0; c < 4; ++c)
      direct += m.depth_um(8 + a, 12 + c);
  EXPECT_NEAR(b.depth_um(2, 3), direct / 16.0, 1e-4);
  EXPECT_EQ(pixel_ratio(5.0, 20.0, "x"), 4);
  EXPECT_THROW(pixel_ratio(7.75, 20.0, "x"), InputError);
}

// A sweep of means 30, 35, 40, 45, 50 µm against an experiment at 41 µm: every CDF distance picks
// 40, and the parabola's vertex lies between 35 and 45 (here in log10 of the parameter).
TEST(Compare, BestMatchPicksTheNearestMemberAndInterpolates) {
  std::vector<LayerMap> exp, sim;
  for (unsigned j = 0; j < 4; ++j)
    exp.push_back(normal_map(120, 41.0, 8.0, 20 + j));
  std::vector<std::optional<double>> p;
  for (int i = 0; i < 5; ++i) {
    sim.push_back(normal_map(120, 30.0 + 5.0 * i, 8.0, 30 + i));
    p.push_back(0.02 * std::pow(2.0, i));  // the parameter grows with the mean
  }
  CompareOptions o;
  o.bootstrap_resamples = 50;
  const CompareResult r = compare_layers(exp, sim, p, "surface_energy_mj_m2", o);
  ASSERT_GE(r.best.size(), 3u);
  for (const auto& b : r.best) {
    if (b.distance.rfind("psd", 0) == 0) continue;
    EXPECT_EQ(b.index, 2u) << b.distance;
    EXPECT_FALSE(b.at_edge) << b.distance;
    ASSERT_TRUE(b.interpolated) << b.distance;
    EXPECT_GT(*b.interpolated, 0.04);
    EXPECT_LT(*b.interpolated, 0.16);
    EXPECT_EQ(b.resamples, 50u);
    EXPECT_LE(*b.lower_16, *b.upper_84);
  }
  // W1 against the closed form at the best member: |41 − 40| = 1 µm.
  EXPECT_NEAR(r.layers[2].raw.w1_um, 1.0, 0.3);
}

TEST(Compare, BestAtTheSmallestParameterIsAtTheEdge) {
  std::vector<LayerMap> exp = {normal_map(100, 20.0, 5.0, 40), normal_map(100, 20.0, 5.0, 41)};
  std::vector<LayerMap> sim;
  std::vector<std::optional<double>> p;
  for (int i = 0; i < 3; ++i) {
    sim.push_back(normal_map(100, 25.0 + 10.0 * i, 5.0, 50 + i));
    p.push_back(1.0 + i);
  }
  const CompareResult r = compare_layers(exp, sim, p, "x", fast());
  for (const auto& b : r.best) {
    if (b.distance.rfind("psd", 0) == 0) continue;
    EXPECT_TRUE(b.at_edge) << b.distance;
    EXPECT_EQ(b.index, 0u);
    EXPECT_FALSE(b.interpolated);
  }
}

TEST(Compare, BadInputIsRefusedNamingTheLayer) {
  const LayerMap a = normal_map(50, 20, 5, 1), b = normal_map(60, 20, 5, 2);
  EXPECT_THROW(compare_layers({}, {a}, {std::nullopt}, "", fast()), InputError);
  EXPECT_THROW(compare_layers({a}, {}, {}, "", fast()), InputError);
  EXPECT_THROW(compare_layers({a, b}, {a}, {std::nullopt}, "", fast()), InputError);  // shapes
  try {
    compare_layers({a}, {a, b}, {1.0, std::nullopt}, "gamma", fast());
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("n2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gamma"), std::string::npos) << e.what();
  }
  LayerMap c = normal_map(50, 20, 5, 3, 15.5);
  try {
    compare_layers({a}, {c}, {std::nullopt}, "", fast());
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ratio 1.55"), std::string::npos) << e.what();
  }
}

TEST(Compare, ParameterLookupBySuffixAndVaryingKey) {
  LayerMap a = normal_map(20, 20, 5, 1), b = normal_map(20, 20, 5, 2);
  a.info.parameters = {{"material.surface_energy_mj_m2", 0.04}, {"spreader.rpm", 0}};
  b.info.parameters = {{"material.surface_energy_mj_m2", 0.08}, {"spreader.rpm", 0}};
  EXPECT_EQ(layer_parameter(a, "surface_energy_mJ_m2"), 0.04);
  EXPECT_EQ(layer_parameter(a, "energy_mj_m2"), std::nullopt);  // only whole dotted parts
  EXPECT_EQ(varying_parameter({a, b}), "material.surface_energy_mj_m2");
}

}  // namespace
}  // namespace layerscope
