// Defects on synthetic maps whose defects are known by construction: the streaks' lengths,
// widths and missing volumes, the bare disks' pixel counts and the tilt are all set by the test.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "layerscope/defects.hpp"
#include "layerscope/error.hpp"
#include "test_util.hpp"

namespace layerscope {
namespace {

constexpr double kPixelUm = 10.0;

/// A rough layer: depth N(mean, sd) per pixel, p = 10 µm.
LayerMap rough(Eigen::Index ny, Eigen::Index nx, unsigned seed, double mean = 50, double sd = 4) {
  auto m = test::make_map(ny, nx, kPixelUm);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> d(mean, sd);
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i)
    m.depth_um.data()[i] = static_cast<float>(d(rng));
  return m;
}

std::vector<DefectComponent> of_kind(const DefectReport& r, DefectKind k) {
  std::vector<DefectComponent> out;
  for (const auto& c : r.components)
    if (c.kind == k) out.push_back(c);
  return out;
}

struct StreakSpec {
  int row0, col0, length_px, width_px;
  double depth_um;  ///< the depth left in the streak
};

TEST(Defects, ThreeStreaksGiveTheirLengthsWidthsAndMissingVolumes) {
  auto m = rough(260, 700, 1);
  const StreakSpec streaks[] = {
      {30, 100, 200, 10, 5.0}, {110, 50, 300, 15, 12.0}, {190, 150, 450, 20, 0.0}};
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0.0, 3.0);
  for (const auto& s : streaks)
    for (int r = s.row0; r < s.row0 + s.width_px; ++r)
      for (int c = s.col0; c < s.col0 + s.length_px; ++c)
        m.depth_um(r, c) = static_cast<float>(std::max(0.0, s.depth_um + noise(rng)));
  const auto rep = find_defects(m);
  const auto found = of_kind(rep, DefectKind::streak);
  ASSERT_EQ(found.size(), 3u);
  const double p = kPixelUm * 1e-3;
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& s = streaks[i];
    const auto& f = found[i];  // components are in raster order of their first pixel
    EXPECT_NEAR(f.length_mm, s.length_px * p, 1.0 * p) << i;
    EXPECT_NEAR(f.mean_width_mm, s.width_px * p, 0.05 * s.width_px * p) << i;
    // Missing volume per length: (median − streak depth) × width, the streak's noise averaged.
    double sum = 0;
    for (int r = s.row0; r < s.row0 + s.width_px; ++r)
      for (int c = s.col0; c < s.col0 + s.length_px; ++c)
        sum += m.depth_um(r, c);
    const double streak_mean = sum / (s.length_px * s.width_px);
    const double expected = (rep.streaks.median_depth_um - streak_mean) * s.width_px * p;
    EXPECT_NEAR(f.deficit_um_mm, expected, 0.05 * expected) << i;
    EXPECT_NEAR(f.deficit_um_mm, (50.0 - s.depth_um) * s.width_px * p,
                0.05 * (50.0 - s.depth_um) * s.width_px * p)
        << i;
    EXPECT_NEAR(f.orientation_deg, 0.0, 0.5) << i;
    EXPECT_FALSE(f.touches_edge);
  }
  const double area_cm2 = 260 * 700 * p * p / 100;
  EXPECT_NEAR(rep.streaks.count_per_cm2, 3 / area_cm2, 1e-9);
  EXPECT_NEAR(rep.streaks.total_length_mm, (200 + 300 + 450) * p, 3 * p);
  EXPECT_EQ(of_kind(rep, DefectKind::bare_patch).size(), rep.bare.count);
}

TEST(Defects, BareDisksGiveTheirAreas) {
  auto m = rough(300, 600, 3);
  const int cx[] = {100, 300, 480}, cy[] = {150, 140, 160};
  const double radius_px[] = {12.0, 25.0, 40.0};
  std::size_t expected_px[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k)
    for (int r = 0; r < m.rows(); ++r)
      for (int c = 0; c < m.cols(); ++c)
        if (std::hypot(c - cx[k], r - cy[k]) <= radius_px[k]) {
          m.depth_um(r, c) = 0.0f;
          ++expected_px[k];
        }
  const auto rep = find_defects(m);
  const auto bare = of_kind(rep, DefectKind::bare_patch);
  ASSERT_EQ(bare.size(), 3u);
  const double p = kPixelUm * 1e-3;
  std::vector<double> areas;
  for (int k = 0; k < 3; ++k) {
    // Raster order of the first pixel: the disk reaching highest (lowest row) comes first.
    const DefectComponent* f = nullptr;
    for (const auto& b : bare)
      if (std::abs(b.centroid_x_mm - (cx[k] + 0.5) * p) < 2 * p) f = &b;
    ASSERT_NE(f, nullptr) << k;
    EXPECT_EQ(f->pixels, expected_px[k]) << k;
    EXPECT_NEAR(f->area_mm2, std::numbers::pi * std::pow(radius_px[k] * p, 2),
                0.03 * std::numbers::pi * std::pow(radius_px[k] * p, 2))
        << k;
    EXPECT_NEAR(f->centroid_y_mm, (cy[k] + 0.5) * p, 1e-9) << k;
    areas.push_back(f->area_mm2);
  }
  const double valid_mm2 = 300 * 600 * p * p;
  EXPECT_NEAR(rep.bare.area_fraction, (areas[0] + areas[1] + areas[2]) / valid_mm2, 1e-12);
  EXPECT_DOUBLE_EQ(rep.bare.largest_area_mm2, areas[2]);
  EXPECT_DOUBLE_EQ(rep.bare.median_area_mm2, areas[1]);
  EXPECT_NEAR(rep.bare.p90_area_mm2, areas[1] + 0.8 * (areas[2] - areas[1]), 1e-12);
  // Larger than 0.05 mm²: the disks of radius 0.25 and 0.4 mm, not the one of 0.12 mm (0.045 mm²).
  EXPECT_NEAR(rep.bare.fraction_in_large, (areas[1] + areas[2]) / valid_mm2, 1e-12);
  EXPECT_EQ(rep.bare.threshold_rule, "zero");
}

TEST(Defects, ALayerWithoutDefectsHasNone) {
  const auto m = rough(300, 500, 4);
  const auto rep = find_defects(m);
  EXPECT_EQ(rep.bare.count, 0u);
  EXPECT_EQ(rep.streaks.count, 0u);
  EXPECT_EQ(rep.clumps.count, 0u);
  EXPECT_TRUE(rep.components.empty());
}

TEST(Defects, ATiltedStreakReportsItsAngle) {
  auto m = rough(400, 800, 5);
  const double angle = 10.0 * std::numbers::pi / 180.0;
  const double x0 = 100, y0 = 120, length = 500, half_width = 8;
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) {
      const double dx = c - x0, dy = r - y0;
      const double along = dx * std::cos(angle) + dy * std::sin(angle);
      const double across = -dx * std::sin(angle) + dy * std::cos(angle);
      if (along >= 0 && along < length && std::abs(across) <= half_width) m.depth_um(r, c) = 2.0f;
    }
  const auto streaks = of_kind(find_defects(m), DefectKind::streak);
  ASSERT_EQ(streaks.size(), 1u);
  EXPECT_NEAR(streaks[0].orientation_deg, 10.0, 1.0);
  EXPECT_NEAR(streaks[0].length_mm, length * kPixelUm * 1e-3, 3 * kPixelUm * 1e-3);
}

TEST(Defects, InvalidPixelsDoNotMergeTwoPatches) {
  auto m = rough(100, 200, 6);
  for (int r = 40; r < 60; ++r)
    for (int c = 50; c < 150; ++c)
      m.depth_um(r, c) = 0.0f;
  for (int r = 30; r < 70; ++r)
    m.valid(r, 100) = 0;  // an invalid column through the patch
  const auto bare = of_kind(find_defects(m), DefectKind::bare_patch);
  ASSERT_EQ(bare.size(), 2u);
  EXPECT_EQ(bare[0].pixels, 20u * 50u);
  EXPECT_EQ(bare[1].pixels, 20u * 49u);
}

TEST(Defects, ClumpsAndEdgeFlags) {
  auto m = rough(200, 300, 7);
  // A 20 × 20 px clump (0.04 mm²) 60 µm above the layer, and a bare strip at the map's edge.
  for (int r = 80; r < 100; ++r)
    for (int c = 100; c < 120; ++c)
      m.depth_um(r, c) += 60.0f;
  for (int r = 0; r < 10; ++r)
    for (int c = 0; c < 30; ++c)
      m.depth_um(r, c) = 0.0f;
  const auto rep = find_defects(m);
  const auto clumps = of_kind(rep, DefectKind::clump);
  ASSERT_EQ(clumps.size(), 1u);
  EXPECT_EQ(clumps[0].pixels, 400u);
  EXPECT_FALSE(clumps[0].touches_edge);
  EXPECT_NEAR(clumps[0].peak_depth_um, 110.0, 15.0);
  const auto bare = of_kind(rep, DefectKind::bare_patch);
  ASSERT_EQ(bare.size(), 1u);
  EXPECT_TRUE(bare[0].touches_edge);
  EXPECT_GE(bare[0].outline_x_mm.size(), 5u);  // a closed rectangle
  EXPECT_DOUBLE_EQ(bare[0].outline_x_mm.front(), bare[0].outline_x_mm.back());
}

TEST(Defects, OptionsOutOfRangeNameTheOption) {
  const auto m = rough(50, 50, 8);
  DefectOptions o;
  o.streak_depth_fraction = 1.5;
  try {
    find_defects(m, o);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("--streak-depth-fraction"), std::string::npos);
  }
  o = {};
  o.clump_k_sd = -1;
  EXPECT_THROW(find_defects(m, o), ConfigError);
  auto empty = m;
  empty.valid.setZero();
  EXPECT_THROW(find_defects(empty), AnalysisError);
}

}  // namespace
}  // namespace layerscope
