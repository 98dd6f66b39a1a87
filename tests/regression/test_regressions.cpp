// One test per fixed bug (tests/regression/); each names what went wrong.
#include <gtest/gtest.h>
#include <tiffio.h>

#include "../lib/test_util.hpp"
#include "layerscope/error.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/washboard.hpp"
#include "tiff_test_util.hpp"

namespace layerscope {
namespace {

TEST(Regression, PercentilesRepeatedAtTheSameRankDoNotReorderEarlierResults) {
  auto m = test::make_map(4, 4);
  for (int i = 0; i < 16; ++i)
    m.depth_um.data()[i] = static_cast<float>(15 - i);
  const auto p = percentiles_linear(m, {50, 50, 0, 100});
  EXPECT_DOUBLE_EQ(p[0].value_um, 7.5);
  EXPECT_DOUBLE_EQ(p[1].value_um, 7.5);
  EXPECT_DOUBLE_EQ(p[2].value_um, 0.0);
  EXPECT_DOUBLE_EQ(p[3].value_um, 15.0);
}

TEST(Regression, PsdCropIgnoresThinStripsWhenA4x4RegionExists) {
  // Was: the largest-area rectangle (3 × 100) was chosen and then rejected as < 4 × 4.
  auto m = test::white_noise(7, 100, 1);
  for (int c = 0; c < 100; c += 5)
    m.valid(3, c) = 0;
  const auto psd = psd_2d(m);
  EXPECT_GE(psd.ny, 4);
  EXPECT_GE(psd.nx, 4);
}

TEST(Regression, DcStaysBelowTheBinsEvenWhenTheFirstEdgeIsZero) {
  // Was: with linear bins starting at 0, the DC cell (non-zero under a Hann window) was counted in
  // the first band.
  const auto m = test::white_noise(32, 32, 2);
  PsdOptions o;
  o.window = Window::hann;
  const auto psd = psd_2d(m, o);
  const auto s = psd_radial_sum(psd, linear_bins(psd, 5.0));
  EXPECT_EQ(s.below_cells, 1U);
  EXPECT_EQ(s.below_variance_um2, psd.half[0]);
}

TEST(Regression, NinetyDegreeWedgesHoldEveryNonDcCell) {
  // Was: tan(90°) = inf and inf · 0 = NaN dropped the axis cells.
  const auto m = test::white_noise(24, 30, 3);
  const auto psd = psd_2d(m);
  const auto sp = psd_spectra(psd, log_bins(psd), 90.0);
  EXPECT_NEAR(sp.spreading.total_variance_um2, psd.total_um2() - psd.half[0], 1e-12);
  EXPECT_NEAR(sp.transverse.total_variance_um2, psd.total_um2() - psd.half[0], 1e-12);
}

TEST(Regression, WashboardAboveNyquistIsNotResolvable) {
  // Was: resolvable = true with an empty band read as "no washboard".
  const auto m = test::white_noise(64, 64, 4);
  const auto d = detect_washboard(psd_2d(m), {0.1, 250.0, 15.0, 0.5, 1});  // f0 = 41.7 mm^-1
  EXPECT_FALSE(d.resolvable);
  EXPECT_NE(d.note.find("Nyquist"), std::string::npos);
}

TEST(Regression, InchResolutionIsNotTakenAsAPixelSize) {
  // Was: a 72 dpi placeholder became a 352.8 µm pixel.
  const auto f = fs::temp_directory_path() / "layerscope-regression-72dpi.tif";
  test::write_test_tiff(f.string(), {8, 8, 32, 1, 0, 1.0, 72.0f, RESUNIT_INCH, "w"});
  EXPECT_THROW(read_map_tiff(f), InputError);
  EXPECT_EQ(read_map_tiff(f, 15.5).pixel_size_um, 15.5);
  fs::remove(f);
}

TEST(Regression, HugeCdfGridIsAConfigErrorNotAnAllocationFailure) {
  const auto m = test::white_noise(8, 8, 5);
  EXPECT_THROW(empirical_cdf(m, {0.0, 1e-9, 2000000000}), ConfigError);
}

}  // namespace
}  // namespace layerscope

#include "layerscope/dem/simulation.hpp"

namespace layerscope::dem {
namespace {

TEST(Regression, RollerPoseFollowsTheSimulatedTime) {
  // Was: the roller was evaluated at t = 0 for ever (its pose never advanced), so a roller moving
  // towards a particle never reached it.
  ContactLaw law;
  Particles p;
  const double r = 13.5e-6;
  p.add({0.5e-3, 0.5e-3, r}, r, 4430.0);
  Domain dom;
  SimulationSettings set;
  // Under the roller's 10 µm gap the 27 µm particle is squeezed between it and the substrate:
  // overlaps up to 17 µm (1.26 R), beyond the guard's default 0.5 R.
  set.overlap_limit_fraction = 1.5;
  Simulation sim(p, law, dom, set);
  sim.add_wall({{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  Roller ro;
  // Lowest point 10 µm above the substrate; at the particle's top (27 µm) the roller surface lies
  // 0.41 mm ahead of the centre, so a centre at x = 0 is about 0.07 mm behind the particle.
  ro.centre_x0_m = 0.0;
  ro.centre_z_m = 5e-3 + 10e-6;
  ro.traverse_m_s = 0.05;
  sim.set_roller(ro);
  sim.run(10);
  EXPECT_EQ(sim.roller_force().x, 0.0);     // not touching yet
  sim.run(10000);                           // 12 ms: the roller has advanced 0.6 mm
  EXPECT_GT(sim.particles().x[0], 0.6e-3);  // the particle was pushed ahead in +x
}

}  // namespace
}  // namespace layerscope::dem
