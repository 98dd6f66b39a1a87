// The systematic budget: zero for what the model cannot see, shifts against a bisection of the
// forward model, sensitivities against finite differences, the [uncertainty] table's refusals.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "layerscope/error.hpp"
#include "layerscope/xray/budget.hpp"
#include "layerscope/xray/calibrate.hpp"
#include "layerscope/xray/forward_model.hpp"
#include "xray_test_util.hpp"

namespace layerscope::xray {
namespace {

using fixtures::kFixtures;
using fixtures::ti64;

ForwardModel model(const XrayConfig& c) {
  return ForwardModel(beam_spectrum(c), c.detector, c.powder);
}

/// The depth at which `m` transmits `target`, by bisection (independent of the budget's Newton).
double bisect(const ForwardModel& m, double target) {
  double lo = -50, hi = 1000;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (m.transmission(mid) > target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(Budget, AnInputTheModelCannotSeeGivesExactlyZero) {
  XrayConfig c = ti64();
  c.uncertainty = {{"powder.composition.Fe", 0.0, 0.0}};  // absent element, zero range
  const Budget b = systematic_budget(c, {25, 100}, 4);
  const auto it = std::find_if(b.lines.begin(), b.lines.end(), [](const auto& l) {
    return l.input.key == "powder.composition.Fe";
  });
  ASSERT_NE(it, b.lines.end());
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(it->shift_lo_um[k], 0.0);
    EXPECT_EQ(it->shift_hi_um[k], 0.0);
    EXPECT_EQ(it->standard_um[k], 0.0);
  }
}

TEST(Budget, ShiftsEqualABisectionOfThePerturbedModel) {
  const XrayConfig c = ti64();
  const ForwardModel m0 = model(c);
  for (const auto& [key, v] :
       std::vector<std::pair<std::string, double>>{{"source.take_off_angle_deg", 30.0},
                                                   {"source.air_path_mm", 500.0},
                                                   {"powder.composition.O", 0.002},
                                                   {"detector.thickness_um", 400.0}}) {
    const XrayConfig p = with_input(c, key, v);
    const auto shift = depth_shifts(c, p, {10, 50, 200});
    const ForwardModel mp = model(p);
    for (std::size_t k = 0; k < 3; ++k) {
      const double d = std::vector<double>{10, 50, 200}[k];
      EXPECT_NEAR(shift[k], bisect(mp, m0.transmission(d)) - d, 1e-6) << key << " at " << d;
    }
  }
}

// First order: δ ≈ −(∂R/∂p) Δp / (∂R/∂t), with ∂R/∂p a central difference of the forward model.
TEST(Budget, SensitivityMatchesFiniteDifferencesOfTheForwardModel) {
  XrayConfig c = ti64();
  const double h = 1e-3;
  c.uncertainty = {{"source.take_off_angle_deg", 20.0 - h, 20.0 + h}};
  const Budget b = systematic_budget(c, {50}, 2);
  const auto& line = *std::find_if(b.lines.begin(), b.lines.end(), [](const auto& l) {
    return l.input.key == "source.take_off_angle_deg";
  });
  const double d = 50;
  const double dr_dp =
      (model(with_input(c, "source.take_off_angle_deg", 20.0 + h)).transmission(d) -
       model(with_input(c, "source.take_off_angle_deg", 20.0 - h)).transmission(d)) /
      (2 * h);
  const double expected = -dr_dp / model(c).dtransmission_dt(d);
  EXPECT_NEAR(line.sensitivity_um_per_unit[0], expected, 1e-3 * std::abs(expected));
  // The combined figures are the root-sum-squares of the lines.
  double rss = 0;
  for (const auto& l : b.lines)
    rss += l.bound_um[0] * l.bound_um[0];
  EXPECT_NEAR(b.rss_bound_um[0], std::sqrt(rss), 1e-12);
  EXPECT_GE(b.lhs_worst_um[0], 0.0);
}

TEST(Budget, CompositionChangeKeepsTheSumAtOne) {
  const XrayConfig p = with_input(ti64(), "powder.composition.O", 0.002);
  double sum = 0, o = 0;
  for (const auto& e : p.powder.elements) {
    sum += e.mass_fraction;
    if (e.symbol == "O") o = e.mass_fraction;
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(o, 0.002);
}

TEST(Budget, UncertaintyTableRefusesBadRangesAndKeys) {
  const std::string base =
      "[powder]\ncomposition = { Ti = 0.9, Al = 0.06, V = 0.04 }\n"
      "density_g_cm3 = 4.43\n";
  auto err = [&](const std::string& extra) {
    try {
      parse_xray_config(base + extra, "c.toml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(
      err("[uncertainty.source]\ntake_off_angle_deg = [25, 35]\n")
          .find("'uncertainty.source.take_off_angle_deg' = [25, 35] excludes the nominal value 20"),
      std::string::npos);
  EXPECT_NE(err("[uncertainty.source]\nspin = [0, 1]\n").find("'uncertainty.source.spin'"),
            std::string::npos);
  EXPECT_NE(err("[uncertainty.powder]\ncomposition = { Xx = [0, 0.1] }\n").find("Xx"),
            std::string::npos);
  EXPECT_NE(err("[uncertainty.powder]\ndensity_g_cm3 = [4.5, 4.4]\n").find("lo <= hi"),
            std::string::npos);
  EXPECT_EQ(err("[uncertainty.powder]\ncomposition = { O = [0, 0.002] }\n"), "");
}

// A step wedge simulated with a 30 deg take-off angle and a 0.5 mm Al filter, σ = 0.0001 per
// point with that noise added: the fit from the shipped 20 deg and no filter finds a χ² minimum
// whose 99.7 % region holds the truth, with χ²/dof near 1.
TEST(Calibrate, TheTruthLiesInsideTheFitsConfidenceRegion) {
  const XrayConfig c = ti64();
  const XrayConfig truth =
      with_parameter(with_parameter(c, "source.take_off_angle_deg", 30.0), "filter.al_um", 500.0);
  const ForwardModel m = model(truth);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 1e-4);
  std::vector<WedgePoint> wedge;
  for (double t = 10; t <= 1000; t += 10)
    wedge.push_back({t, m.transmission(t) + noise(rng), 1e-4, 0});
  const Calibration r = calibrate(c, wedge, {"source.take_off_angle_deg", "filter.al_um"});
  ASSERT_TRUE(r.converged);
  // The two harden the beam alike: their valley in χ² is long and curved (correlation near 1),
  // so the linearised covariance holds only near the optimum. The test is the likelihood-ratio
  // one: the truth lies inside the fit's joint 99.7 % region, χ²(truth) − χ²_min < χ²₂(0.997) =
  // 11.6, with χ² computed here from the forward model.
  double chi2_truth = 0;
  for (const auto& w : wedge)
    chi2_truth += std::pow((m.transmission(w.thickness_um) - w.transmission) / w.sigma, 2);
  EXPECT_GE(chi2_truth, r.chi2 - 1e-6);
  EXPECT_LT(chi2_truth - r.chi2, 11.6) << "fit " << r.value[0] << " deg, " << r.value[1] << " um";
  EXPECT_GT(std::abs(r.covariance[1]) / (r.sd[0] * r.sd[1]), 0.99);  // the degeneracy, reported
  EXPECT_LT(r.chi2 / static_cast<double>(r.dof), 2.0);
  EXPECT_GT(r.chi2 / static_cast<double>(r.dof), 0.4);
  EXPECT_NEAR(parameter_value(r.fitted, "filter.al_um"), r.value[1], 1e-9);
}

TEST(Calibrate, TooFewPointsAndUnknownKeysAreRefused) {
  const XrayConfig c = ti64();
  const std::vector<WedgePoint> two = {{10, 0.9, 0.01, 2}, {20, 0.8, 0.01, 3}};
  EXPECT_THROW(calibrate(c, two, {"source.take_off_angle_deg", "filter.al_um"}), InputError);
  EXPECT_THROW(calibrate(c, two, {"source.spin"}), ConfigError);
  EXPECT_THROW(calibrate(c, two, {"filter.al_um", "filter.al_um"}), ConfigError);
}

}  // namespace
}  // namespace layerscope::xray
