#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "layerscope/error.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/stats.hpp"
#include "test_util.hpp"

namespace layerscope {
namespace {

constexpr double kF32 = 1e-6;  // relative tolerance for float32-stored waves

double sum_bins(const Spectrum1D& s) {
  double t = 0.0;
  for (const auto& b : s.bins)
    if (b.cells) t += b.variance_um2;
  return t;
}

/// Index of the bin holding |f|.
std::size_t bin_of(const Spectrum1D& s, double f) {
  for (std::size_t i = 0; i < s.bins.size(); ++i) {
    if (f >= s.bins[i].f_lo_per_mm && f < s.bins[i].f_hi_per_mm) return i;
  }
  return s.bins.size();
}

class Parseval : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(Parseval, PsdSumEqualsPopulationVarianceForWhiteNoise) {
  const auto [ny, nx] = GetParam();
  const auto m = test::white_noise(ny, nx, 1000u + static_cast<unsigned>(ny * nx));
  const double var = summarize(m).variance_um2;
  const auto psd = psd_2d(m);
  EXPECT_NEAR(psd.total_um2(), var, 1e-10 * var);
  const auto sp = psd_spectra(psd, log_bins(psd));
  // Radial bins + below (DC) + corner remainder hold everything; default bins leave no corner.
  EXPECT_NEAR(sum_bins(sp.radial) + sp.radial.below_variance_um2 + sp.radial.beyond_variance_um2,
              var, 1e-10 * var);
  EXPECT_EQ(sp.radial.beyond_cells, 0U);
  EXPECT_EQ(sp.radial.below_cells, 1U);  // DC only
  EXPECT_NEAR(sp.radial.below_variance_um2, 0.0, 1e-20 * var);
  std::size_t cells = sp.radial.below_cells;
  for (const auto& b : sp.radial.bins)
    cells += b.cells;
  EXPECT_EQ(cells, static_cast<std::size_t>(ny * nx));
}

TEST_P(Parseval, HoldsForSkewedRandomMaps) {
  const auto [ny, nx] = GetParam();
  auto m = test::white_noise(ny, nx, 77u + static_cast<unsigned>(nx));
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i) {
    m.depth_um.data()[i] = std::exp(m.depth_um.data()[i] / 20.0f);
  }
  const double var = summarize(m).variance_um2;
  EXPECT_NEAR(psd_2d(m).total_um2(), var, 1e-10 * var);
}

INSTANTIATE_TEST_SUITE_P(OddAndEvenSizes, Parseval,
                         ::testing::Values(std::make_pair(64, 64), std::make_pair(63, 65),
                                           std::make_pair(32, 101), std::make_pair(45, 128),
                                           std::make_pair(128, 7)));

TEST(PsdWedge, SinusoidAlongXPutsHalfASquaredInTheSpreadingBinAtItsFrequency) {
  const double A = 3.0;
  const int k = 8;
  const auto m = test::plane_wave(48, 128, k, 0, A);
  const auto psd = psd_2d(m);
  const auto sp = psd_spectra(psd, log_bins(psd));
  const double f0 = k * psd.df_x_per_mm;
  const auto i = bin_of(sp.spreading, f0);
  ASSERT_LT(i, sp.spreading.bins.size());
  EXPECT_NEAR(sp.spreading.bins[i].variance_um2, A * A / 2.0, kF32 * A * A);
  EXPECT_NEAR(sum_bins(sp.spreading), A * A / 2.0, kF32 * A * A);
  EXPECT_NEAR(sp.transverse.total_variance_um2, 0.0, 1e-12);
  EXPECT_NEAR(sum_bins(sp.radial), A * A / 2.0, kF32 * A * A);
  // Density is the band variance over the bin width.
  const auto& b = sp.spreading.bins[i];
  EXPECT_NEAR(b.density_um2_mm, b.variance_um2 / (b.f_hi_per_mm - b.f_lo_per_mm), 1e-12);
}

TEST(PsdWedge, SinusoidAlongYMovesToTheTransverseWedge) {
  const double A = 2.0;
  const auto m = test::plane_wave(96, 64, 0, 5, A);
  const auto psd = psd_2d(m);
  const auto sp = psd_spectra(psd, log_bins(psd));
  EXPECT_NEAR(sum_bins(sp.transverse), A * A / 2.0, kF32 * A * A);
  EXPECT_NEAR(sp.spreading.total_variance_um2, 0.0, 1e-12);
}

TEST(PsdWedge, SinusoidAt45DegreesLandsInNeitherWedge) {
  const double A = 1.5;
  const auto m = test::plane_wave(64, 64, 6, 6, A);
  const auto psd = psd_2d(m);
  const auto sp = psd_spectra(psd, log_bins(psd));
  EXPECT_NEAR(sp.spreading.total_variance_um2, 0.0, 1e-12);
  EXPECT_NEAR(sp.transverse.total_variance_um2, 0.0, 1e-12);
  EXPECT_NEAR(sum_bins(sp.radial), A * A / 2.0, kF32 * A * A);
}

TEST(PsdWedge, DirectionsNearPlusMinus180DegreesFoldIntoTheSpreadingWedge) {
  // Wave vector (−10, +1) cells: θ = 174.3°, i.e. 5.7° from the spreading axis across the seam;
  // (−10, −1) is −174.3°. Both belong to the spreading wedge, neither to the transverse one.
  for (int ky : {1, -1}) {
    const auto m = test::plane_wave(64, 64, -10, ky, 1.0);
    const auto sp = psd_spectra(psd_2d(m), log_bins(psd_2d(m)));
    EXPECT_NEAR(sum_bins(sp.spreading), 0.5, kF32) << "ky=" << ky;
    EXPECT_NEAR(sp.transverse.total_variance_um2, 0.0, 1e-12);
  }
  // (1, −10): θ = −84.3°, 5.7° from the transverse axis on the negative side.
  const auto m = test::plane_wave(64, 64, 1, -10, 1.0);
  const auto sp = psd_spectra(psd_2d(m), log_bins(psd_2d(m)));
  EXPECT_NEAR(sum_bins(sp.transverse), 0.5, kF32);
  EXPECT_NEAR(sp.spreading.total_variance_um2, 0.0, 1e-12);
}

TEST(PsdWedge, HalfAngleDecidesMembershipAtTheWedgeEdge) {
  // (10, 3) cells on a square grid: θ = atan(0.3) = 16.7°.
  const auto m = test::plane_wave(64, 64, 10, 3, 1.0);
  const auto psd = psd_2d(m);
  EXPECT_NEAR(
      psd_wedge_sum(psd, log_bins(psd), SpectrumRegion::spreading_wedge, 15.0).total_variance_um2,
      0.0, 1e-12);
  EXPECT_NEAR(
      psd_wedge_sum(psd, log_bins(psd), SpectrumRegion::spreading_wedge, 17.0).total_variance_um2,
      0.5, kF32);
}

TEST(PsdWedge, SpreadingAxisYSwapsTheWedges) {
  const auto m = test::plane_wave(64, 64, 7, 0, 1.0);
  PsdOptions o;
  o.spreading_axis = SpreadingAxis::y;
  const auto psd = psd_2d(m, o);
  const auto sp = psd_spectra(psd, log_bins(psd));
  EXPECT_NEAR(sp.transverse.total_variance_um2, 0.5, kF32);
  EXPECT_NEAR(sp.spreading.total_variance_um2, 0.0, 1e-12);
}

TEST(PsdWindow, HannKeepsTheWhiteNoiseExpectation) {
  // E[Σ P] = σ² for white noise when mean(w²) = 1. 400 realisations of 32×32 N(0, 1): the mean of
  // Σ P has a standard error of about sqrt(2 Σw⁴/N²)/sqrt(400) ≈ 0.003; allow 5 standard errors.
  PsdOptions o;
  o.window = Window::hann;
  double acc = 0.0, acc_none = 0.0;
  const int R = 400;
  for (int r = 0; r < R; ++r) {
    const auto m = test::white_noise(32, 32, 5000u + static_cast<unsigned>(r), 0.0, 1.0);
    acc += psd_2d(m, o).total_um2();
    acc_none += psd_2d(m).total_um2();
  }
  // Mean removal takes one degree of freedom: E = σ² (N − 1)/N for the unwindowed sum.
  EXPECT_NEAR(acc_none / R, 1023.0 / 1024.0, 0.015);
  EXPECT_NEAR(acc / R, 1.0, 0.015);
}

TEST(PsdBins, ExplicitEdgesReportTheCornerRemainderAndEmptyBins) {
  const auto m = test::white_noise(64, 64, 3);
  const auto psd = psd_2d(m);
  const double fnyq = 1.0 / (2.0 * 15.5e-3);
  // Edges stop at the Nyquist radius: corner cells go to the remainder. A bin narrower than the
  // frequency resolution near 0 is empty.
  const auto bins = explicit_bins({1e-3, 2e-3, 5.0, fnyq}, true);
  const auto sp = psd_spectra(psd, bins);
  EXPECT_EQ(sp.radial.bins[0].cells, 0U);
  EXPECT_TRUE(std::isnan(sp.radial.bins[0].variance_um2));
  EXPECT_TRUE(std::isnan(sp.radial.bins[0].density_um2_mm));
  EXPECT_GT(sp.radial.beyond_cells, 0U);
  EXPECT_GT(sp.radial.beyond_variance_um2, 0.0);
  EXPECT_NEAR(sum_bins(sp.radial) + sp.radial.below_variance_um2 + sp.radial.beyond_variance_um2,
              psd.variance_um2, 1e-10 * psd.variance_um2);
  EXPECT_THROW(explicit_bins({1.0, 1.0}, false), ConfigError);
  EXPECT_THROW(explicit_bins({0.0, 1.0}, true), ConfigError);
}

TEST(PsdBins, LogBinsStartAtTheLowestResolvedFrequency) {
  const auto m = test::white_noise(40, 200, 9);
  const auto psd = psd_2d(m);
  const auto b = log_bins(psd, 8);
  EXPECT_DOUBLE_EQ(b.edges_per_mm.front(), 1.0 / (200 * 15.5e-3));
  EXPECT_NEAR(b.edges_per_mm[8] / b.edges_per_mm[0], 10.0, 1e-12);
  const auto lin = linear_bins(psd, 0.5);
  EXPECT_DOUBLE_EQ(lin.edges_per_mm[0], 0.0);
  EXPECT_DOUBLE_EQ(lin.edges_per_mm[3], 1.5);
}

TEST(PsdDetrend, PlaneRemovalTakesOutATiltExactly) {
  auto m = test::make_map(30, 41);
  for (Eigen::Index r = 0; r < 30; ++r)
    for (Eigen::Index c = 0; c < 41; ++c)
      m.depth_um(r, c) = static_cast<float>(10.0 + 0.3 * c - 0.2 * r);
  PsdOptions o;
  o.detrend = Detrend::plane;
  EXPECT_NEAR(psd_2d(m, o).total_um2(), 0.0, 1e-9);
  EXPECT_GT(psd_2d(m).total_um2(), 1.0);
}

TEST(PsdNoise, WhiteNoiseShareMatchesTheUncertaintyGrid) {
  // Pure noise of σ = 2 µm with a matching uncertainty grid: each bin's noise share is
  // cells · σ²/N and the noise-corrected variance is ≈ 0.
  auto m = test::white_noise(128, 128, 11, 50.0, 2.0);
  m.uncertainty_um = DepthGrid::Constant(128, 128, 2.0f);
  const auto psd = psd_2d(m);
  const auto sp = psd_spectra(psd, log_bins(psd));
  const double N = 128.0 * 128.0;
  for (const auto& b : sp.radial.bins) {
    if (b.cells) {
      EXPECT_NEAR(b.noise_variance_um2, static_cast<double>(b.cells) * 4.0 / N, 1e-12);
    }
  }
  EXPECT_NEAR(sp.noise_total_um2, 4.0 * (N - 1) / N, 1e-12);
  // Sample variance of N(0, 4) over 16384 pixels: sd ≈ 4·sqrt(2/N) = 0.044.
  EXPECT_NEAR(sp.noise_corrected_variance_um2, 0.0, 0.25);
}

TEST(PsdMask, AnalysesTheLargestAllValidRectangle) {
  auto m = test::white_noise(20, 30, 4);
  m.valid.col(0).setZero();
  m.valid(19, 29) = 0;
  const auto psd = psd_2d(m);
  // Valid: columns 1..29 of rows 0..19 minus (19, 29). Best: 20 rows × columns 1..28 = 560 px,
  // ahead of 19 rows × 29 columns = 551 px.
  EXPECT_EQ(psd.ny, 20);
  EXPECT_EQ(psd.nx, 28);
  EXPECT_EQ(psd.crop_col, 1);
  EXPECT_EQ(psd.crop_row, 0);
  m.valid.setZero();
  m.valid.block(0, 0, 3, 3).setOnes();
  EXPECT_THROW(psd_2d(m), AnalysisError);
}

TEST(PsdThreads, SpectraAreBitIdenticalForOneAndTwoThreads) {
  const auto m = test::white_noise(256, 200, 21);
  const auto psd = psd_2d(m);
  omp_set_num_threads(1);
  const auto a = psd_spectra(psd, log_bins(psd));
  omp_set_num_threads(2);
  const auto b = psd_spectra(psd, log_bins(psd));
  for (std::size_t i = 0; i < a.radial.bins.size(); ++i) {
    if (a.radial.bins[i].cells) {
      EXPECT_EQ(a.radial.bins[i].variance_um2, b.radial.bins[i].variance_um2);
    }
  }
}

TEST(PsdShift, FullShiftedPlaneHoldsDcAtTheCentreAndSumsToTheTotal) {
  const auto m = test::plane_wave(16, 20, 3, 0, 1.0);
  const auto psd = psd_2d(m);
  const auto g = psd_2d(m).full_shifted();
  EXPECT_NEAR(g.cast<double>().sum(), psd.total_um2(), 1e-6);
  EXPECT_NEAR(g(8, 10 + 3), 0.25, 1e-6);
  EXPECT_NEAR(g(8, 10 - 3), 0.25, 1e-6);
}

}  // namespace
}  // namespace layerscope
