#include <gtest/gtest.h>

#include <random>

#include "layerscope/error.hpp"
#include "layerscope/washboard.hpp"
#include "test_util.hpp"

namespace layerscope {
namespace {

TEST(WashboardPrediction, SeedPaperNumbers) {
  // docs/physics.md D.5: 50 mm/s, 250 rpm → λ = 12 mm, f0 = 1/12 mm⁻¹; TIR 15 µm, φ 0.5 →
  // A = 3.75 µm, A²/2 = 7.03125 µm².
  const auto p = predict_washboard({50.0, 250.0, 15.0, 0.5, 3});
  EXPECT_DOUBLE_EQ(p.period_mm, 12.0);
  EXPECT_DOUBLE_EQ(p.frequency_per_mm, 1.0 / 12.0);
  EXPECT_DOUBLE_EQ(p.gap_amplitude_um, 7.5);
  EXPECT_DOUBLE_EQ(p.depth_amplitude_um, 3.75);
  EXPECT_DOUBLE_EQ(p.variance_um2, 7.03125);
  ASSERT_EQ(p.harmonics_per_mm.size(), 3U);
  EXPECT_DOUBLE_EQ(p.harmonics_per_mm[2], 0.25);
  // Table of D.5.
  EXPECT_DOUBLE_EQ(predict_washboard({5.0, 500.0, 15.0, 0.5, 1}).period_mm, 0.6);
  EXPECT_DOUBLE_EQ(predict_washboard({5.0, 250.0, 15.0, 0.5, 1}).period_mm, 1.2);
  EXPECT_DOUBLE_EQ(predict_washboard({50.0, -500.0, 15.0, 0.5, 1}).period_mm, 6.0);
}

TEST(WashboardPrediction, EqualSurfaceSpeedScaling) {
  EXPECT_DOUBLE_EQ(equivalent_rpm(250.0, 20.0, 10.0), 500.0);
  EXPECT_THROW(equivalent_rpm(250.0, 0.0, 10.0), ConfigError);
}

TEST(WashboardPrediction, RejectsImpossibleInput) {
  EXPECT_THROW(predict_washboard({50.0, 0.0, 15.0, 0.5, 3}), ConfigError);
  EXPECT_THROW(predict_washboard({0.0, 250.0, 15.0, 0.5, 3}), ConfigError);
  EXPECT_THROW(predict_washboard({50.0, 250.0, -1.0, 0.5, 3}), ConfigError);
  EXPECT_THROW(predict_washboard({50.0, 250.0, 15.0, 1.5, 3}), ConfigError);
}

TEST(WashboardDetection, FindsAnExactWashboardAndTheRunoutItImplies) {
  // 15 µm pixels, 1600 columns = 24 mm = 4 periods of 6 mm (50 mm/s, 500 rpm).
  const WashboardInput in{50.0, 500.0, 15.0, 0.5, 3};
  const double A = 3.75;
  auto m = test::plane_wave(32, 1600, 4, 0, A, 0.0, 15.0);
  const auto d = detect_washboard(psd_2d(m), in);
  ASSERT_TRUE(d.resolvable);
  EXPECT_TRUE(d.note.empty());
  EXPECT_NEAR(d.band_variance_um2, A * A / 2.0, 1e-6 * A * A);  // float32 map
  EXPECT_NEAR(d.ratio_measured_to_predicted, 1.0, 1e-6);
  EXPECT_NEAR(d.implied_runout_um, 15.0, 1e-5);
}

TEST(WashboardDetection, NoiseAddsOnlyItsBandShare) {
  const WashboardInput in{50.0, 500.0, 15.0, 0.5, 3};
  auto m = test::plane_wave(64, 1600, 4, 0, 3.75, 50.0, 15.0);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i)
    m.depth_um.data()[i] += static_cast<float>(n(rng));
  m.uncertainty_um = DepthGrid::Constant(64, 1600, 1.0f);
  const auto d = detect_washboard(psd_2d(m), in);
  EXPECT_GT(d.band_noise_variance_um2, 0.0);
  EXPECT_NEAR(d.implied_runout_um, 15.0, 0.3);
}

TEST(WashboardDetection, SaysWhenTheMapIsShorterThanOnePeriod) {
  // The DEM's 7 mm window cannot resolve the 12 mm washboard (docs/physics.md D.5).
  auto m = test::white_noise(64, 451, 1);  // 451 × 15.5 µm = 6.99 mm
  const auto d = detect_washboard(psd_2d(m), {50.0, 250.0, 15.0, 0.5, 3});
  EXPECT_FALSE(d.resolvable);
  EXPECT_NE(d.note.find("shorter"), std::string::npos);
}

}  // namespace
}  // namespace layerscope
