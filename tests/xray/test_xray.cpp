#include <gtest/gtest.h>
#include <tiffio.h>
#include <xraylib.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/xray/config.hpp"
#include "layerscope/xray/forward_model.hpp"
#include "layerscope/xray/inversion.hpp"
#include "layerscope/xray/noise.hpp"
#include "layerscope/xray/spectrum.hpp"
#include "layerscope/xray/stack.hpp"
#include "layerscope/xray/synthesize.hpp"
#include "tiff_test_util.hpp"
#include "xray_test_util.hpp"

namespace layerscope::xray {
namespace {

namespace fs = std::filesystem;
using fixtures::kFixtures;
using fixtures::ti64;
XrayConfig alsimg() {
  return load_xray_config(kFixtures + "/xray/alsimg.toml");
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("layerscope-xray-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string p(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

LayerMap truth_map(int ny, int nx, unsigned seed, double mean = 50.0, double sd = 20.0) {
  LayerMap m;
  m.depth_um.resize(ny, nx);
  m.pixel_size_um = 15.5;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> d(mean, sd);
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i)
    m.depth_um.data()[i] = static_cast<float>(d(rng));
  return m;
}

// --- Spectrum -----------------------------------------------------------------------------

TEST(Spectrum, KramersLimitReproducesTheClosedForm) {
  // No self-absorption and Kramers' cross section: Φ0 ∝ (T0 − E)/E exactly.
  TubeSettings t;
  t.kv = 50.0;
  t.self_absorption = false;
  const double c = tube_intensity(t, 10.0) * 10.0 / (50.0 - 10.0);
  for (double e = 1.0; e < 50.0; e += 0.37) {
    EXPECT_NEAR(tube_intensity(t, e) * e / (50.0 - e), c, 1e-12 * c) << e;
  }
}

TEST(Spectrum, SelfAbsorptionClosedFormMatchesDirectQuadrature) {
  // Dawson closed form vs a midpoint rule over T of exp(−μ_W (T0² − T²)/(C sin θ)) · 2/(C E).
  TubeSettings t;
  t.kv = 50.0;
  t.take_off_angle_deg = 12.0;
  const double c_tw = tucker_c_tw(50.0), sin_t = std::sin(12.0 * M_PI / 180.0);
  for (double e : {3.0, 8.0, 12.0, 20.0, 35.0, 48.0}) {
    const double mu = CS_Total(74, e, nullptr);
    const int n = 200000;
    double acc = 0.0;
    for (int i = 0; i < n; ++i) {
      const double T = e + (50.0 - e) * (i + 0.5) / n;
      acc += std::exp(-mu * (2500.0 - T * T) / (c_tw * sin_t));
    }
    const double ref = acc * (50.0 - e) / n * 2.0 / (c_tw * e);
    EXPECT_NEAR(tube_intensity(t, e), ref, 1e-6 * ref) << e;
  }
}

TEST(Spectrum, NoPhotonAboveTheTubeVoltage) {
  const auto c = ti64();
  const auto s = tube_spectrum(c.tube, c.energy, c.edges_kev());
  for (std::size_t k = 0; k < s.energy_kev.size(); ++k) {
    EXPECT_LE(s.energy_kev[k], 50.0);
    if (s.energy_kev[k] == 50.0) {
      EXPECT_EQ(s.weight[k], 0.0);
    }
  }
  EXPECT_EQ(tube_intensity(c.tube, 50.0), 0.0);
  EXPECT_EQ(tube_intensity(c.tube, 60.0), 0.0);
}

TEST(Spectrum, TungstenKLinesAbsentAt50kVAndPresentAt100kV) {
  auto c = ti64();
  const auto s50 = tube_spectrum(c.tube, c.energy, {});
  EXPECT_EQ(std::count(s50.is_line.begin(), s50.is_line.end(), true), 0);
  c.tube.kv = 100.0;
  const auto s100 = tube_spectrum(c.tube, c.energy, {});
  std::vector<double> lines;
  for (std::size_t k = 0; k < s100.energy_kev.size(); ++k) {
    if (s100.is_line[k]) lines.push_back(s100.energy_kev[k]);
  }
  EXPECT_EQ(lines, (std::vector<double>{58.65, 67.244, 69.067}));
}

TEST(Spectrum, AbsorptionEdgesAreGridBreakpoints) {
  const auto c = ti64();
  const auto s = tube_spectrum(c.tube, c.energy, c.edges_kev());
  const double ti_k = EdgeEnergy(22, K_SHELL, nullptr);
  bool below = false, above = false;
  for (double e : s.energy_kev) {
    below = below || (e < ti_k && ti_k - e < 1e-5);
    above = above || (e > ti_k && e - ti_k < 1e-5);
  }
  EXPECT_TRUE(below && above);
}

// --- Materials and detector -----------------------------------------------------------------

TEST(Material, PureElementEqualsXraylibCsTotal) {
  const auto ti = pure_element("test", "Ti");
  for (double e : {5.0, 10.0, 25.0, 49.0}) {
    EXPECT_DOUBLE_EQ(ti.mass_attenuation_cm2_g(e), CS_Total(22, e, nullptr));
  }
}

TEST(Material, AluminiumMatchesNistXcomTable) {
  // NIST X-ray mass attenuation coefficients (Hubbell & Seltzer), Al, μ/ρ with coherent scattering.
  const auto al = pure_element("test", "Al");
  EXPECT_NEAR(al.mass_attenuation_cm2_g(20.0), 3.441, 0.03 * 3.441);
  EXPECT_NEAR(al.mass_attenuation_cm2_g(30.0), 1.128, 0.03 * 1.128);
  EXPECT_NEAR(al.mass_attenuation_cm2_g(50.0), 0.3681, 0.03 * 0.3681);
}

TEST(Material, MixtureRuleWeightsTheElements) {
  const auto m = make_material("test", "Ti64", {{"Ti", 0.9}, {"Al", 0.06}, {"V", 0.04}}, 4.43);
  const double e = 30.0;
  EXPECT_NEAR(m.mass_attenuation_cm2_g(e),
              0.9 * CS_Total(22, e, nullptr) + 0.06 * CS_Total(13, e, nullptr) +
                  0.04 * CS_Total(23, e, nullptr),
              1e-12);
}

TEST(Material, BadCompositionsAreConfigErrorsNamingTheKey) {
  try {
    make_material("powder.composition", "x", {{"Xx", 1.0}}, 4.0);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown element 'Xx'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("powder.composition"), std::string::npos);
  }
  EXPECT_THROW(make_material("p", "x", {{"Ti", 0.9}, {"Al", 0.05}}, 4.0), ConfigError);  // 0.95
  EXPECT_NO_THROW(make_material("p", "x", {{"Ti", 0.9}, {"Al", 0.1005}}, 4.0));  // within 1e-3
  EXPECT_THROW(make_material("p", "x", {{"Ti", 1.0}}, 0.0), ConfigError);
}

TEST(Detector, ThickScintillatorAbsorbsEverything) {
  Detector d;
  d.scintillator = csi();
  d.thickness_um = 1e6;  // 1 m of CsI
  EXPECT_NEAR(d.response(40.0), 40.0, 1e-9);
  d.thickness_um = 600;
  const double mu = d.scintillator.linear_attenuation_per_cm(40.0);
  EXPECT_NEAR(d.response(40.0), 40.0 * (1.0 - std::exp(-mu * 0.06)), 1e-12);
}

// --- Forward model and inversion ------------------------------------------------------------

TEST(Inversion, MonochromaticLimitReturnsMinusLogTOverMu) {
  const double mu = 2.5e-3;  // 1/µm
  const DepthLut lut(ForwardModel::monochromatic(mu), 0.25, 800.0);
  for (double T : {0.999, 0.9, 0.7, 0.5, 0.2, 0.15}) {
    EXPECT_NEAR(lut.depth_um(T), -std::log(T) / mu, 1e-9 * (-std::log(T) / mu)) << T;
  }
  // Noise above 1: negative depths, kept (not clipped).
  EXPECT_NEAR(lut.depth_um(1.01), -std::log(1.01) / mu, 1e-12);
}

TEST(ForwardModel, EffectiveAttenuationFallsWithDepth) {
  for (const auto& c : {ti64(), alsimg()}) {
    const ForwardModel m(beam_spectrum(c), c.detector, c.powder);
    double prev = m.effective_attenuation_per_um(0.0);
    for (double t = 10.0; t <= 1000.0; t += 10.0) {
      const double mu = m.effective_attenuation_per_um(t);
      EXPECT_LT(mu, prev) << c.powder.name << " at " << t;
      prev = mu;
    }
    EXPECT_DOUBLE_EQ(m.transmission(0.0), 1.0);
  }
}

TEST(Inversion, PolychromaticTableInvertsTheModel) {
  const auto c = ti64();
  const ForwardModel m(beam_spectrum(c), c.detector, c.powder);
  const DepthLut lut(m, 0.25, 1000.0);
  for (double t : {0.0, 1.0, 33.3, 100.0, 250.0, 700.0}) {
    EXPECT_NEAR(lut.depth_um(m.transmission(t)), t, 1e-6) << t;
  }
}

// --- Config ---------------------------------------------------------------------------------

TEST(Config, ResolvedConfigParsesBackToTheSameModel) {
  const auto c = ti64();
  const auto back = parse_xray_config(c.to_toml(), "resolved");
  const ForwardModel a(beam_spectrum(c), c.detector, c.powder),
      b(beam_spectrum(back), back.detector, back.powder);
  EXPECT_DOUBLE_EQ(a.transmission(80.0), b.transmission(80.0));
}

TEST(Config, UnknownMissingAndOutOfRangeKeysAreNamed) {
  const std::string powder = "[powder]\ncomposition = { Ti = 1.0 }\ndensity_g_cm3 = 4.5\n";
  auto expect = [](const std::string& text, const std::string& needle) {
    try {
      parse_xray_config(text, "cfg.toml");
      ADD_FAILURE() << "no error for: " << text;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("cfg.toml"), std::string::npos) << e.what();
    }
  };
  expect(powder + "[source]\nkvp = 50\n", "unknown key 'source.kvp'");
  expect(powder + "[detector]\nthickness = 600\n", "unknown key 'detector.thickness'");
  expect("[source]\nkv = 50\n", "missing table [powder]");
  expect("[powder]\ncomposition = { Ti = 1.0 }\n", "missing key 'powder.density_g_cm3'");
  expect(powder + "[energy]\nmin_kev = 60\n", "below the tube voltage");
  expect(powder + "[source]\nkv = \"fifty\"\n", "wrong type");
  expect("[powder]\ncomposition = { Ti = 0.5, Al = 0.3 }\ndensity_g_cm3 = 4\n", "sum to 0.800000");
  expect("[powder]\ncomposition = { Qq = 1.0 }\ndensity_g_cm3 = 4\n", "unknown element 'Qq'");
  expect(powder + "[frames]\nbinning = 0\n", "frames.binning");
}

// --- Stacks -----------------------------------------------------------------------------------

void write_u16(const std::string& path, unsigned w, unsigned h, std::size_t frames,
               std::uint16_t value) {
  write_stack_u16(
      path, w, h, frames,
      [&](std::size_t, std::vector<std::uint16_t>& b) { std::fill(b.begin(), b.end(), value); },
      "");
}

using Stack = TempDir;

TEST_F(Stack, MultiPageAndFolderInNaturalOrderGiveTheSameSums) {
  // Frame i holds value 100 + i; a folder of single frames named f1, f2, …, f10 in natural order.
  write_stack_u16(
      p("multi.tif"), 5, 4, 10,
      [](std::size_t i, std::vector<std::uint16_t>& b) {
        std::fill(b.begin(), b.end(), static_cast<std::uint16_t>(100 + i));
      },
      "");
  fs::create_directory(dir_ / "frames");
  for (int i = 1; i <= 10; ++i)
    write_u16(p("frames/f" + std::to_string(i) + ".tif"), 5, 4, 1,
              static_cast<std::uint16_t>(99 + i));
  EXPECT_EQ(stack_files(p("frames")).back(), p("frames/f10.tif"));
  EXPECT_EQ(stack_files(p("frames/f*.tif"))[1], p("frames/f2.tif"));
  const auto a = accumulate_stack(p("multi.tif"), "sample", {});
  const auto b = accumulate_stack(p("frames"), "sample", {});
  EXPECT_EQ(a.frames, 10U);
  EXPECT_EQ(b.frames, 10U);
  EXPECT_DOUBLE_EQ(a.sum[0], 1045.0);  // Σ (100 + i), i = 0..9
  EXPECT_EQ(a.sum, b.sum);
  EXPECT_NEAR(a.variance(0), 55.0 / 6.0, 1e-9);  // sample variance of 0..9
}

TEST_F(Stack, DigestTakenWhileSummingEqualsTheWholeFilesAndLeavesTheSumsAlone) {
  // 23 frames (groups of 4 and a remainder) with an image description, so frames start at odd
  // offsets; pixel (x, y) of frame i is (7 x + 3 y + 11 i) mod 65536, crop included.
  write_stack_u16(
      p("s.tif"), 37, 29, 23,
      [](std::size_t i, std::vector<std::uint16_t>& b) {
        for (std::size_t k = 0; k < b.size(); ++k)
          b[k] = static_cast<std::uint16_t>(7 * (k % 37) + 3 * (k / 37) + 11 * i);
      },
      "a description of odd length");
  write_u16(p("t.tif"), 37, 29, 1, 500);
  AccumulateOptions o;
  o.crop = std::array<int, 4>{3, 2, 30, 25};
  o.variance_frames = 9;
  const auto plain = accumulate_stack(p("s.tif"), "sample", o);
  o.hash_files = true;
  const auto hashed = accumulate_stack(p("s.tif"), "sample", o);
  ASSERT_EQ(hashed.file_hashes.size(), 1U);
  EXPECT_EQ(hashed.file_hashes[0], xxh128_file(p("s.tif")));
  EXPECT_EQ(hashed.sum, plain.sum);
  EXPECT_EQ(hashed.sum_sq, plain.sum_sq);
  EXPECT_EQ(hashed.frames, 23U);
  // Pixel (x, y) of the crop: Σ_i (7 (x + 3) + 3 (y + 2) + 11 i) over 23 frames.
  EXPECT_DOUBLE_EQ(hashed.sum[2 * 30 + 4], 23.0 * (7 * 7 + 3 * 4) + 11.0 * 253);
  // A folder of two files: one digest per file, in order.
  fs::create_directory(dir_ / "two");
  fs::copy_file(p("s.tif"), p("two/a1.tif"));
  fs::copy_file(p("t.tif"), p("two/a2.tif"));
  AccumulateOptions h;
  h.hash_files = true;
  const auto two = accumulate_stack(p("two"), "sample", h);
  ASSERT_EQ(two.file_hashes.size(), 2U);
  EXPECT_EQ(two.file_hashes[1], xxh128_file(p("t.tif")));
  // XXH3-128 of "abc", as `printf abc | xxhsum -H2` prints it.
  std::ofstream(p("abc")) << "abc";
  EXPECT_EQ(xxh128_file(p("abc")), "xxh128:06b05ab6733a618578af5f94892f3950");
}

TEST_F(Stack, CropAndBinningSumTheRightPixels) {
  write_stack_u16(
      p("s.tif"), 6, 4, 2,
      [](std::size_t, std::vector<std::uint16_t>& b) {
        for (std::size_t i = 0; i < b.size(); ++i)
          b[i] = static_cast<std::uint16_t>(i);  // value = index
      },
      "");
  AccumulateOptions o;
  o.crop = std::array<int, 4>{2, 1, 4, 2};
  o.binning = 2;
  const auto s = accumulate_stack(p("s.tif"), "sample", o);
  ASSERT_EQ(s.width, 2U);
  ASSERT_EQ(s.height, 1U);
  EXPECT_DOUBLE_EQ(s.sum[0], 2.0 * (8 + 9 + 14 + 15));
  EXPECT_DOUBLE_EQ(s.sum[1], 2.0 * (10 + 11 + 16 + 17));
}

TEST_F(Stack, SaturatedPixelsAreFlaggedNotClamped) {
  write_stack_u16(
      p("s.tif"), 4, 4, 3,
      [](std::size_t i, std::vector<std::uint16_t>& b) {
        std::fill(b.begin(), b.end(), 1000);
        if (i == 1) b[5] = 65535;
      },
      "");
  const auto s = accumulate_stack(p("s.tif"), "sample", {});
  EXPECT_EQ(s.saturated_pixels(), 1U);
  EXPECT_EQ(s.saturated[5], 1);
}

TEST_F(Stack, BadStacksNameTheFileAndFrame) {
  write_u16(p("a.tif"), 8, 8, 1, 10);
  write_u16(p("b.tif"), 8, 9, 1, 10);
  fs::create_directory(dir_ / "mixed");
  fs::copy(p("a.tif"), p("mixed/1.tif"));
  fs::copy(p("b.tif"), p("mixed/2.tif"));
  try {
    accumulate_stack(p("mixed"), "baseline", {});
    FAIL();
  } catch (const InputError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("mixed/2.tif"), std::string::npos) << w;
    EXPECT_NE(w.find("frame 1"), std::string::npos) << w;
    EXPECT_NE(w.find("8×9"), std::string::npos) << w;
  }
  fs::create_directory(dir_ / "empty");
  EXPECT_THROW(accumulate_stack(p("empty"), "dark", {}), InputError);
  std::ofstream(p("text.tif")) << "not a tiff at all";
  EXPECT_THROW(accumulate_stack(p("text.tif"), "dark", {}), InputError);
  write_u16(p("long.tif"), 64, 64, 5, 10);
  fs::resize_file(p("long.tif"), fs::file_size(p("long.tif")) - 9000);
  EXPECT_THROW(accumulate_stack(p("long.tif"), "sample", {}), InputError);
  EXPECT_THROW(accumulate_stack(p("nothing-*.tif"), "sample", {}), InputError);
}

TEST_F(Stack, BigTiffReadsLikeClassicTiff) {
  write_u16(p("classic.tif"), 16, 8, 3, 1234);
  // BigTIFF container, several strips per frame.
  test::write_test_tiff(p("big.tif"), {16, 8, 16, 3, 2, 1234, {}, RESUNIT_NONE, "w8"});
  const auto a = accumulate_stack(p("classic.tif"), "dark", {});
  const auto b = accumulate_stack(p("big.tif"), "dark", {});
  EXPECT_EQ(b.frames, 3U);
  EXPECT_EQ(a.sum, b.sum);
  EXPECT_DOUBLE_EQ(b.sum[7], 3 * 1234.0);
}

TEST_F(Stack, MixedBitDepthAcrossStacksIsRejected) {
  write_u16(p("d.tif"), 8, 8, 2, 100);
  test::write_test_tiff(p("b32.tif"), {8, 8, 32, 2, 0, 30000, {}, RESUNIT_NONE, "w"});
  InversionReport rep;
  try {
    invert_stacks(ti64(), {{p("d.tif")}, {p("b32.tif")}, {p("b32.tif")}}, rep);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("32-bit"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("b32.tif"), std::string::npos) << e.what();
  }
}

long peak_rss_kb() {
  std::ifstream s("/proc/self/status");
  std::string line;
  while (std::getline(s, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  }
  return -1;
}
void reset_peak_rss() {
  std::ofstream("/proc/self/clear_refs") << "5";
}

TEST_F(Stack, SummingManyFramesUsesNoMoreMemoryThanSummingFew) {
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LAYERSCOPE_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(LAYERSCOPE_TEST_ASAN)
  GTEST_SKIP() << "AddressSanitizer keeps freed frames in its quarantine: the peak RSS measures it";
#endif
  // 256 × 256 × 2 B = 128 KiB per frame: 8 frames (1 MiB) vs 320 frames (40 MiB).
  write_u16(p("few.tif"), 256, 256, 8, 500);
  write_u16(p("many.tif"), 256, 256, 320, 500);
  reset_peak_rss();
  const long base = peak_rss_kb();
  (void)accumulate_stack(p("few.tif"), "sample", {});
  const long few = peak_rss_kb();
  reset_peak_rss();
  (void)accumulate_stack(p("many.tif"), "sample", {});
  const long many = peak_rss_kb();
  ASSERT_GT(base, 0);
  // The 40 MiB stack may not raise the peak by more than 4 MiB over the 1 MiB one.
  EXPECT_LT(many - few, 4096) << "few " << few << " kB, many " << many << " kB";
}

// --- End to end ----------------------------------------------------------------------------

struct RoundTrip {
  double bias_um, rms_error_um, rms_sigma_um;
  InversionReport report;
};

RoundTrip round_trip(const XrayConfig& c, const LayerMap& truth, const SimulationSettings& sim,
                     const std::string& dir) {
  const auto out = simulate_stacks(c, truth, sim, dir, false);
  RoundTrip r{};
  const auto map = invert_stacks(c, {{out.dark}, {out.baseline}, {out.sample}}, r.report);
  double e = 0, e2 = 0, s2 = 0;
  std::size_t n = 0;
  for (Eigen::Index i = 0; i < map.depth_um.size(); ++i) {
    if (!map.valid.data()[i]) continue;
    const double d = map.depth_um.data()[i] - truth.depth_um.data()[i];
    e += d, e2 += d * d, s2 += std::pow((*map.uncertainty_um).data()[i], 2);
    ++n;
  }
  r.bias_um = e / static_cast<double>(n);
  r.rms_error_um = std::sqrt(e2 / static_cast<double>(n));
  r.rms_sigma_um = std::sqrt(s2 / static_cast<double>(n));
  EXPECT_EQ(n, static_cast<std::size_t>(truth.depth_um.size()));
  return r;
}

using RoundTripTest = TempDir;

TEST_F(RoundTripTest, Ti64At52FramesRecoversTheTruthWithinTheStatedUncertainty) {
  SimulationSettings sim;
  sim.dark_frames = 20, sim.baseline_frames = 52, sim.sample_frames = 52, sim.seed = 11;
  const auto r = round_trip(ti64(), truth_map(96, 96, 1), sim, dir_.string());
  EXPECT_LT(std::abs(r.bias_um), 0.2);
  EXPECT_NEAR(r.rms_error_um / r.rms_sigma_um, 1.0, 0.2);
  EXPECT_NEAR(r.report.gain_dn_per_quantum, 2.0, 0.1);
  RecordProperty("rms_error_um", std::to_string(r.rms_error_um));
}

TEST_F(RoundTripTest, AlSiMgAt520FramesRecoversTheTruthWithinTheStatedUncertainty) {
  SimulationSettings sim;
  sim.dark_frames = 20, sim.baseline_frames = 520, sim.sample_frames = 520, sim.seed = 12;
  const auto r = round_trip(alsimg(), truth_map(40, 40, 2), sim, dir_.string());
  EXPECT_LT(std::abs(r.bias_um), 0.2);
  EXPECT_NEAR(r.rms_error_um / r.rms_sigma_um, 1.0, 0.2);
}

TEST_F(RoundTripTest, PeriodicDarksAreMatchedToTheirBlocks) {
  // Two acquisition blocks whose dark offsets differ by 400 DN; blocks matched by position.
  const auto c = ti64();
  const auto truth = truth_map(32, 32, 3);
  SimulationSettings a, b;
  a.seed = 21, b.seed = 22;
  a.dark_offset_dn = 100, b.dark_offset_dn = 500;
  fs::create_directory(dir_ / "a");
  fs::create_directory(dir_ / "b");
  const auto sa = simulate_stacks(c, truth, a, p("a"), false);
  const auto sb = simulate_stacks(c, truth, b, p("b"), false);
  InversionReport rep;
  const auto map = invert_stacks(
      c, {{sa.dark, sb.dark}, {sa.baseline, sb.baseline}, {sa.sample, sb.sample}}, rep);
  EXPECT_EQ(rep.baseline_frames, 104U);
  double bias = 0;
  for (Eigen::Index i = 0; i < map.depth_um.size(); ++i)
    bias += map.depth_um.data()[i] - truth.depth_um.data()[i];
  EXPECT_LT(std::abs(bias / static_cast<double>(map.depth_um.size())), 0.2);
  EXPECT_EQ(rep.dark_match[1], "baseline[1] -> dark[1]");
}

TEST_F(RoundTripTest, BadPixelsAreMaskedAndCounted) {
  const auto c = ti64();
  auto truth = truth_map(16, 16, 4);
  SimulationSettings sim;
  sim.flat_level_dn = 20000;  // so that a bright sample pixel can exceed T = 1.5 without saturating
  const auto s = simulate_stacks(c, truth, sim, dir_.string(), false);
  // Rewrite the baseline with pixel 3 at the dark level and the sample with pixel 7 at 2× flat.
  auto patch = [&](const std::string& f, std::size_t pixel, std::uint16_t value) {
    const std::string tmp = f + ".new";
    const auto n = count_frames(f, "x");
    write_stack_u16(
        tmp, 16, 16, n,
        [&](std::size_t k, std::vector<std::uint16_t>& buf) {
          unsigned w, h;
          const auto fr = read_frame(f, "x", k, {}, w, h);
          for (std::size_t i = 0; i < buf.size(); ++i)
            buf[i] = static_cast<std::uint16_t>(fr[i]);
          buf[pixel] = value;
        },
        "");
    fs::rename(tmp, f);
  };
  patch(s.baseline, 3, 100);
  patch(s.sample, 7, 65000);
  InversionReport rep;
  const auto map = invert_stacks(c, {{s.dark}, {s.baseline}, {s.sample}}, rep);
  EXPECT_EQ(map.valid.data()[3], 0);
  EXPECT_EQ(map.valid.data()[7], 0);
  EXPECT_EQ(rep.masked.at("baseline_le_dark") + rep.masked.at("dead"), 1U);
  EXPECT_EQ(rep.masked.at("transmission_out_of_range"), 1U);
  EXPECT_EQ(rep.valid_pixels, 256U - 2U);
}

TEST_F(RoundTripTest, HotDarkPixelsAreMaskedAndCounted) {
  const auto c = ti64();
  SimulationSettings sim;
  const auto s = simulate_stacks(c, truth_map(16, 16, 6), sim, dir_.string(), false);
  const auto n = count_frames(s.dark, "x");
  write_stack_u16(
      s.dark + ".new", 16, 16, n,
      [&](std::size_t k, std::vector<std::uint16_t>& buf) {
        unsigned w, h;
        const auto fr = read_frame(s.dark, "x", k, {}, w, h);
        for (std::size_t i = 0; i < buf.size(); ++i)
          buf[i] = static_cast<std::uint16_t>(fr[i]);
        buf[9] = 900;  // a hot pixel: 800 DN above the offset, far beyond 10 MADs
      },
      "");
  fs::rename(s.dark + ".new", s.dark);
  InversionReport rep;
  const auto map = invert_stacks(c, {{s.dark}, {s.baseline}, {s.sample}}, rep);
  EXPECT_EQ(rep.masked.at("hot_dark"), 1U);
  EXPECT_EQ(map.valid.data()[9], 0);
}

TEST_F(RoundTripTest, SameSeedGivesIdenticalStacks) {
  const auto c = ti64();
  const auto truth = truth_map(24, 20, 7);
  SimulationSettings sim;
  sim.seed = 99;
  fs::create_directory(dir_ / "a");
  fs::create_directory(dir_ / "b");
  const auto a = simulate_stacks(c, truth, sim, p("a"), false);
  const auto b = simulate_stacks(c, truth, sim, p("b"), false);
  EXPECT_EQ(sha256_file(a.sample), sha256_file(b.sample));
  EXPECT_EQ(sha256_file(a.dark), sha256_file(b.dark));
  sim.seed = 100;
  fs::create_directory(dir_ / "c");
  const auto c2 = simulate_stacks(c, truth, sim, p("c"), false);
  EXPECT_NE(sha256_file(a.sample), sha256_file(c2.sample));
}

TEST_F(RoundTripTest, StacksOfDifferentFormatsAreRejected) {
  const auto c = ti64();
  write_u16(p("d.tif"), 8, 8, 2, 100);
  write_u16(p("b.tif"), 8, 8, 2, 30000);
  write_u16(p("s.tif"), 9, 8, 2, 20000);
  InversionReport rep;
  try {
    invert_stacks(c, {{p("d.tif")}, {p("b.tif")}, {p("s.tif")}}, rep);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("s.tif"), std::string::npos);
  }
}

TEST_F(RoundTripTest, PhotonTransferRecoversTheSimulatedGainAndReadNoise) {
  const auto c = ti64();
  // No powder: pure flats. 128 × 128 px: the lowest level's variance (2·20 + 25 DN²) is known to
  // ±0.7 DN², i.e. σ_read to ±0.07 DN; the tolerance below is about 7 standard errors.
  const auto flat = truth_map(128, 128, 5, 0.0, 0.0);
  std::vector<std::string> flats;
  std::string dark;
  // Levels down to the read-noise floor, so that the intercept (σ_read²) is well determined.
  for (double level : {20.0, 200.0, 2000.0, 20000.0}) {
    SimulationSettings sim;
    sim.flat_level_dn = level;
    sim.dark_frames = 8, sim.baseline_frames = 2, sim.sample_frames = 1;
    sim.seed = static_cast<unsigned long>(level);
    const auto d = dir_ / std::to_string(static_cast<int>(level));
    fs::create_directory(d);
    const auto s = simulate_stacks(c, flat, sim, d.string(), false);
    flats.push_back(s.baseline);
    dark = s.dark;
  }
  const auto fit = photon_transfer(dark, flats, {});
  EXPECT_NEAR(fit.gain_dn_per_quantum, 2.0, 0.06);
  EXPECT_NEAR(fit.read_noise_dn, std::sqrt(25.0 + 1.0 / 12.0), 0.5);  // read noise + rounding
}

}  // namespace
}  // namespace layerscope::xray
