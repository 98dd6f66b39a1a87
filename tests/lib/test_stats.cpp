#include <gtest/gtest.h>

#include <omp.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "layerscope/error.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "test_util.hpp"

namespace layerscope {
namespace {

nlohmann::json reference() {
  std::ifstream in(std::string(LAYERSCOPE_FIXTURES) + "/maps/reference.json");
  return nlohmann::json::parse(in);
}

void expect_matches_reference(const Summary& s, const nlohmann::json& r) {
  EXPECT_EQ(s.valid_pixels, r["valid_pixels"].get<std::size_t>());
  EXPECT_NEAR(s.mean_um, r["mean_um"].get<double>(), 1e-11 * std::abs(r["mean_um"].get<double>()));
  EXPECT_NEAR(s.variance_um2, r["variance_um2"].get<double>(),
              1e-10 * r["variance_um2"].get<double>());
  EXPECT_NEAR(s.sample_variance_um2, r["sample_variance_um2"].get<double>(),
              1e-10 * r["sample_variance_um2"].get<double>());
  EXPECT_NEAR(s.skewness_g1, r["skewness_g1"].get<double>(), 1e-9);
  EXPECT_NEAR(s.skewness_G1, r["skewness_G1"].get<double>(), 1e-9);
  EXPECT_DOUBLE_EQ(s.min_um, r["min_um"].get<double>());
  EXPECT_DOUBLE_EQ(s.max_um, r["max_um"].get<double>());
  ASSERT_EQ(s.percentiles.size(), r["percentiles_um"].size());
  for (std::size_t i = 0; i < s.percentiles.size(); ++i) {
    EXPECT_NEAR(s.percentiles[i].value_um, r["percentiles_um"][i].get<double>(), 1e-9)
        << "p" << s.percentiles[i].p;
  }
  EXPECT_NEAR(*s.median_uncertainty_um, r["median_uncertainty_um"].get<double>(), 1e-12);
  EXPECT_NEAR(s.coverage_threshold_um, r["coverage_threshold_um"].get<double>(), 1e-12);
  EXPECT_DOUBLE_EQ(s.coverage, r["coverage"].get<double>());
  EXPECT_NEAR(*s.packing_fraction, r["packing_fraction"].get<double>(), 1e-12);
}

TEST(Summary, MatchesScipyAndNumpyOnFixtureLayers) {
  const auto ref = reference();
  const auto maps = load_maps(std::string(LAYERSCOPE_FIXTURES) + "/maps/ti64_set.h5");
  ASSERT_EQ(maps.size(), 3U);
  for (const auto& m : maps) {
    SCOPED_TRACE(m.name);
    expect_matches_reference(summarize(m), ref["layers"][m.name]);
  }
}

TEST(Summary, MaskedPixelsAreExcludedLikeNumpyBooleanIndexing) {
  const auto ref = reference();
  const auto maps = load_maps(std::string(LAYERSCOPE_FIXTURES) + "/maps/ti64_set.h5:layer_3");
  ASSERT_EQ(valid_count(maps[0]), 102400U - 240U);
  EXPECT_EQ(summarize(maps[0]).valid_pixels,
            ref["layers"]["layer_3"]["valid_pixels"].get<std::size_t>());
}

TEST(Summary, SmallSampleClosedForms) {
  // t = {0, 0, 0, 4}: mean 1, m2 = 3, m3 = (3·(−1)³ + 3³)/4 = 6, g1 = 6 / 3^1.5.
  auto m = test::make_map(4, 4);
  m.depth_um.setZero();
  m.valid.setZero();
  m.valid(0, 0) = m.valid(0, 1) = m.valid(0, 2) = m.valid(0, 3) = 1;
  m.depth_um(0, 3) = 4.0f;
  m.depth_um(3, 3) = 1000.0f;  // masked: must not count
  const auto s = summarize(m);
  EXPECT_EQ(s.valid_pixels, 4U);
  EXPECT_DOUBLE_EQ(s.mean_um, 1.0);
  EXPECT_DOUBLE_EQ(s.variance_um2, 3.0);
  EXPECT_DOUBLE_EQ(s.sample_variance_um2, 4.0);
  EXPECT_NEAR(s.skewness_g1, 6.0 / std::pow(3.0, 1.5), 1e-15);
  EXPECT_NEAR(s.skewness_G1, std::sqrt(12.0) / 2.0 * 6.0 / std::pow(3.0, 1.5), 1e-14);
  EXPECT_DOUBLE_EQ(s.coverage, 0.25);  // τ = 0 without uncertainty: only the 4 µm pixel
  EXPECT_EQ(s.coverage_threshold_rule, "zero");
  EXPECT_DOUBLE_EQ(s.max_um, 4.0);
}

TEST(Summary, PercentilesFollowNumpyLinear) {
  // numpy.percentile([1, 2, 3, 4], [0, 25, 50, 90, 100]) = [1, 1.75, 2.5, 3.7, 4]
  auto m = test::make_map(4, 4);
  m.valid.setZero();
  for (int i = 0; i < 4; ++i) {
    m.valid(1, i) = 1;
    m.depth_um(1, i) = static_cast<float>(4 - i);
  }
  const auto p = percentiles_linear(m, {90, 0, 50, 25, 100});
  EXPECT_NEAR(p[0].value_um, 3.7, 1e-12);
  EXPECT_DOUBLE_EQ(p[1].value_um, 1.0);
  EXPECT_DOUBLE_EQ(p[2].value_um, 2.5);
  EXPECT_DOUBLE_EQ(p[3].value_um, 1.75);
  EXPECT_DOUBLE_EQ(p[4].value_um, 4.0);
}

TEST(Summary, ZeroVarianceMapHasZeroSkewness) {
  auto m = test::make_map(5, 5);
  m.depth_um.setConstant(7.0f);
  const auto s = summarize(m);
  EXPECT_EQ(s.variance_um2, 0.0);
  EXPECT_EQ(s.skewness_g1, 0.0);
  EXPECT_EQ(s.skewness_G1, 0.0);
}

TEST(Summary, CoverageUsesKTimesMedianSigmaOrExplicitThreshold) {
  auto m = test::make_map(4, 4);
  for (int i = 0; i < 16; ++i)
    m.depth_um.data()[i] = static_cast<float>(i);  // 0..15
  m.uncertainty_um = DepthGrid::Constant(4, 4, 1.0f);
  auto s = summarize(m);
  EXPECT_DOUBLE_EQ(s.coverage_threshold_um, 3.0);
  EXPECT_DOUBLE_EQ(s.coverage, 12.0 / 16.0);  // 4..15 > 3
  SummaryOptions o;
  o.coverage.threshold_um = 10.0;
  s = summarize(m, o);
  EXPECT_DOUBLE_EQ(s.coverage, 5.0 / 16.0);  // 11..15
  EXPECT_EQ(s.coverage_threshold_rule, "explicit");
}

TEST(Summary, NoValidPixelIsAnAnalysisError) {
  auto m = test::make_map(4, 4);
  m.valid.setZero();
  EXPECT_THROW(summarize(m), AnalysisError);
}

TEST(Summary, IdenticalForOneAndTwoThreads) {
  const auto m = test::white_noise(300, 301, 7);
  omp_set_num_threads(1);
  const auto a = summarize(m);
  omp_set_num_threads(2);
  const auto b = summarize(m);
  EXPECT_EQ(a.mean_um, b.mean_um);  // bit-identical, not merely close
  EXPECT_EQ(a.variance_um2, b.variance_um2);
  EXPECT_EQ(a.skewness_g1, b.skewness_g1);
}

TEST(Cdf, CountsValuesAtOrBelowEachGridPoint) {
  auto m = test::make_map(4, 4);
  for (int i = 0; i < 16; ++i)
    m.depth_um.data()[i] = 0.5f * static_cast<float>(i % 4);  // 0,.5,1,1.5
  const auto c = empirical_cdf(m, {0.0, 0.5, 5});
  ASSERT_EQ(c.size(), 5U);
  EXPECT_DOUBLE_EQ(c[0], 0.25);  // t ≤ 0
  EXPECT_DOUBLE_EQ(c[1], 0.5);   // t ≤ 0.5 (ties count)
  EXPECT_DOUBLE_EQ(c[2], 0.75);
  EXPECT_DOUBLE_EQ(c[3], 1.0);
  EXPECT_DOUBLE_EQ(c[4], 1.0);
}

TEST(LayerSet, BandIsMeanPlusMinusThreeSampleSd) {
  // Layer j has all pixels equal to j (j = 1, 2, 3): at t = 2, F = {0, 1, 1}... use grid 0..3.
  std::vector<LayerMap> maps;
  for (int j = 1; j <= 3; ++j) {
    auto m = test::make_map(4, 4);
    m.depth_um.setConstant(static_cast<float>(j));
    maps.push_back(m);
  }
  LayerSetOptions o;
  o.grid = CdfGrid{0.0, 1.0, 4};
  const auto s = summarize_set(maps, {"a", "b", "c"}, o);
  EXPECT_EQ(s.layer_count, 3U);
  EXPECT_DOUBLE_EQ(s.mean_of_means_um, 2.0);
  EXPECT_DOUBLE_EQ(s.sd_of_means_um, 1.0);
  // t = 1: F = {1, 0, 0} → mean 1/3, sample sd = sqrt(1/3).
  EXPECT_NEAR(s.cdf_mean[1], 1.0 / 3.0, 1e-15);
  EXPECT_NEAR(s.cdf_sd[1], std::sqrt(1.0 / 3.0), 1e-15);
  EXPECT_DOUBLE_EQ(s.cdf_lower[1], 0.0);  // clipped
  EXPECT_DOUBLE_EQ(s.cdf_upper[1], 1.0);  // clipped
  EXPECT_DOUBLE_EQ(s.cdf_mean[3], 1.0);
  EXPECT_DOUBLE_EQ(s.cdf_sd[3], 0.0);
}

TEST(LayerSet, MixedShapesOrPixelSizesAreInputErrors) {
  std::vector<LayerMap> maps = {test::make_map(4, 4), test::make_map(4, 5)};
  EXPECT_THROW(summarize_set(maps, {"a", "b"}), InputError);
  maps = {test::make_map(4, 4, 15.5), test::make_map(4, 4, 10.0)};
  try {
    summarize_set(maps, {"a.h5:l1", "b.h5:l2"});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("b.h5:l2"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("pixel size"), std::string::npos);
  }
}

}  // namespace
}  // namespace layerscope
