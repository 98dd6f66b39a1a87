// Effective-depth ray casting (docs/physics.md B) and the particle readers of `dem depth`.
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "layerscope/dem/depth.hpp"
#include "layerscope/dem/dump.hpp"
#include "layerscope/error.hpp"

using namespace layerscope;
using namespace layerscope::dem;
namespace fs = std::filesystem;

namespace {

double total_volume_m3(const LayerMap& m) {
  double s = 0;
  for (Eigen::Index i = 0; i < m.depth_um.size(); ++i)
    s += m.depth_um.data()[i];
  const double p = m.pixel_size_um * 1e-6;
  return s * 1e-6 * p * p;
}

DepthGridSpec window(double lx, double ly, double period = 0) {
  DepthGridSpec s;
  s.length_x_m = lx, s.length_y_m = ly, s.period_y_m = period;
  return s;
}

fs::path temp_file(const std::string& name) {
  const auto dir = fs::temp_directory_path() / ("layerscope-depth-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}
}  // namespace

TEST(Depth, OneSphereGivesItsVolume) {
  // R = 20 µm centred in a pixel block: Σ t̄ p² = (4/3) π R³ to 1e-3 at n = 16 (B.4).
  const double R = 20e-6, p = 15.5e-6;
  SphereSet s;
  s.add(5.5 * p, 5.5 * p, 0.1e-3, R);  // at a pixel centre
  const auto m = effective_depth_map(s, window(10 * p, 10 * p));
  const double v = 4.0 / 3.0 * std::numbers::pi * R * R * R;
  EXPECT_NEAR(total_volume_m3(m) / v, 1.0, 1e-3);
  EXPECT_EQ(m.cols(), 10);
  EXPECT_EQ(m.rows(), 10);
  // The centre pixel against its exact column average, (1/p²) ∫∫ 2 sqrt(R² − ρ²) over the pixel,
  // by a 512 × 512 midpoint sum (B.2's "exact form").
  double ref = 0;
  const int q = 512;
  for (int a = 0; a < q; ++a)
    for (int b = 0; b < q; ++b) {
      const double dx = ((a + 0.5) / q - 0.5) * p, dy = ((b + 0.5) / q - 0.5) * p;
      ref += 2 * std::sqrt(std::max(0.0, R * R - dx * dx - dy * dy));
    }
  ref = ref / (q * q) * 1e6;
  EXPECT_NEAR(m.depth_um(5, 5), ref, 1e-3 * ref);
  EXPECT_NEAR(ref, 37.9, 0.2);  // a little below the 40 µm diameter
}

TEST(Depth, VolumeHoldsForRandomPlacementsAndSizes) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double p = 15.5e-6;
  for (int k = 0; k < 20; ++k) {
    const double R = 10e-6 + 20e-6 * u(rng);
    SphereSet s;
    s.add(3 * p + R + 4 * p * u(rng), 3 * p + R + 4 * p * u(rng), 0, R);
    const auto m = effective_depth_map(s, window(16 * p, 16 * p));
    EXPECT_NEAR(total_volume_m3(m) / (4.0 / 3.0 * std::numbers::pi * R * R * R), 1.0, 1e-3)
        << "R = " << R;
  }
}

TEST(Depth, SphereAcrossThePeriodicBoundaryCountsOnceInFull) {
  const double R = 20e-6, p = 15.5e-6, L = 16 * p;
  SphereSet inside, across, wrapped;
  inside.add(5 * p, 8 * p, 0, R);
  across.add(5 * p, 0.3 * R, 0, R);           // sticks out below y = 0
  wrapped.add(5 * p, L - 0.3 * R + L, 0, R);  // an image two periods up, near the top edge
  const double v = 4.0 / 3.0 * std::numbers::pi * R * R * R;
  const auto a = effective_depth_map(inside, window(10 * p, L, L));
  const auto b = effective_depth_map(across, window(10 * p, L, L));
  const auto c = effective_depth_map(wrapped, window(10 * p, L, L));
  EXPECT_NEAR(total_volume_m3(a) / v, 1.0, 1e-3);
  EXPECT_NEAR(total_volume_m3(b) / v, 1.0, 1e-3);
  EXPECT_NEAR(total_volume_m3(c) / v, 1.0, 1e-3);
  // Without periodicity the part below y = 0 is cut off.
  const auto d = effective_depth_map(across, window(10 * p, L, 0));
  EXPECT_LT(total_volume_m3(d) / v, 0.9);
  // Top and bottom rows carry the two halves of the wrapped sphere.
  EXPECT_GT(b.depth_um.row(0).sum(), 0);
  EXPECT_GT(b.depth_um.row(15).sum(), 0);
}

TEST(Depth, SameMapForAnyThreadCount) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  SphereSet s;
  for (int k = 0; k < 400; ++k)
    s.add(1e-3 * u(rng), 0.25e-3 * u(rng), 0, 10e-6 + 12e-6 * u(rng));
  const auto spec = window(1e-3, 0.25e-3, 0.25e-3);
  const auto a = effective_depth_map(s, spec);
  omp_set_num_threads(1);
  const auto b = effective_depth_map(s, spec);
  omp_set_num_threads(2);
  EXPECT_TRUE((a.depth_um == b.depth_um).all());
}

TEST(Depth, WindowIsCroppedToWholePixels) {
  SphereSet s;
  s.add(0, 0, 0, 1e-6);
  DepthGridSpec spec = window(7e-3, 1e-3, 1e-3);
  const auto m = effective_depth_map(s, spec);
  EXPECT_EQ(m.cols(), 451);  // docs/physics.md B.2: 7 mm → 451 px, 1 mm → 64 px
  EXPECT_EQ(m.rows(), 64);
  EXPECT_DOUBLE_EQ(m.pixel_size_um, 15.5);
}

TEST(Depth, BadSpecsAreConfigErrors) {
  SphereSet s;
  s.add(0, 0, 0, 1e-6);
  EXPECT_THROW(effective_depth_map(s, window(10e-6, 1e-3)), ConfigError);  // < one pixel
  auto spec = window(1e-3, 1e-3, 0.5e-3);                                  // wider than the period
  EXPECT_THROW(effective_depth_map(s, spec), ConfigError);
  spec = window(1e-3, 1e-3);
  spec.subsample = 0;
  EXPECT_THROW(effective_depth_map(s, spec), ConfigError);
}

// --- readers --------------------------------------------------------------------------------

namespace {
const char* kDump =
    "ITEM: UNITS\n"
    "micro\n"
    "ITEM: TIMESTEP\n"
    "100\n"
    "ITEM: NUMBER OF ATOMS\n"
    "2\n"
    "ITEM: BOX BOUNDS pp pp ff\n"
    "0 1000\n"
    "0 250\n"
    "0 500\n"
    "ITEM: ATOMS z type radius id x y\n"
    "30 1 15 7 400 100\n"
    "20 1 10 3 500 120\n"
    "ITEM: UNITS\n"
    "micro\n"
    "ITEM: TIMESTEP\n"
    "200\n"
    "ITEM: NUMBER OF ATOMS\n"
    "2\n"
    "ITEM: BOX BOUNDS pp pp ff\n"
    "0 1000\n"
    "0 250\n"
    "0 500\n"
    "ITEM: ATOMS id type xs ys zs diameter\n"
    "3 1 0.5 0.5 0.04 20\n"
    "7 1 0.25 0.2 0.06 30\n";

void write(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
}
}  // namespace

TEST(Dump, LastSnapshotColumnsAnyOrderScaledAndDiameter) {
  const auto f = temp_file("two.dump");
  write(f, kDump);
  const auto s = read_lammps_dump({f.string()}, std::nullopt, std::nullopt);
  ASSERT_EQ(s.spheres.size(), 2u);
  EXPECT_EQ(*s.timestep, 200);
  EXPECT_EQ(s.id[0], 3);  // sorted by id
  EXPECT_NEAR(s.spheres.x[0], 500e-6, 1e-15);
  EXPECT_NEAR(s.spheres.y[0], 125e-6, 1e-15);
  EXPECT_NEAR(s.spheres.r[0], 10e-6, 1e-15);
  EXPECT_NEAR(s.spheres.x[1], 250e-6, 1e-15);
  EXPECT_NEAR(s.spheres.r[1], 15e-6, 1e-15);
  EXPECT_TRUE(s.periodic[0] && s.periodic[1] && !s.periodic[2]);
  EXPECT_NEAR(s.box_hi[1], 250e-6, 1e-15);
  EXPECT_EQ(s.units, "micro");
}

TEST(Dump, GivenTimestepAndGzip) {
  const auto f = temp_file("two.dump.gz");
  gzFile gz = gzopen(f.c_str(), "wb");
  gzputs(gz, kDump);
  gzclose(gz);
  const auto s = read_lammps_dump({f.string()}, 100, std::nullopt);
  EXPECT_EQ(*s.timestep, 100);
  EXPECT_NEAR(s.spheres.x[0], 500e-6, 1e-15);  // id 3
  EXPECT_NEAR(s.spheres.r[1], 15e-6, 1e-15);   // id 7 (radius column)
  try {
    read_lammps_dump({f.string()}, 150, std::nullopt);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("timestep 150"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("100, 200"), std::string::npos) << e.what();
  }
}

TEST(Dump, ErrorsNameFileAndLine) {
  const auto f = temp_file("bad.dump");
  std::string text = kDump;
  text = text.substr(0, text.rfind("7 1 0.25"));  // truncated: one atom missing
  write(f, text);
  try {
    read_lammps_dump({f.string()}, std::nullopt, std::nullopt);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.dump:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("after 1 of 2 atoms"), std::string::npos) << e.what();
  }
  write(f,
        "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
        "ITEM: ATOMS id x y z\n1 0.5 0.5 0.5\n");
  EXPECT_THROW(read_lammps_dump({f.string()}, std::nullopt, std::string("si")), InputError);
  write(f,
        "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
        "ITEM: ATOMS id x y z radius\n1 0.5 0.5 zz 0.1\n");
  try {
    read_lammps_dump({f.string()}, std::nullopt, std::string("si"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(":10:"), std::string::npos) << e.what();
  }
  // No ITEM: UNITS and no --units: a configuration error that says what to do.
  write(f,
        "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
        "ITEM: ATOMS id x y z radius\n1 0.5 0.5 0.5 0.1\n");
  EXPECT_THROW(read_lammps_dump({f.string()}, std::nullopt, std::nullopt), ConfigError);
  EXPECT_THROW(read_lammps_dump({f.string()}, std::nullopt, std::string("furlong")), ConfigError);
}

TEST(Dump, SeriesPicksTheLargestTimestep) {
  const auto a = temp_file("s1.dump"), b = temp_file("s2.dump");
  const std::string head =
      "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n"
      "0 1\n0 1\n0 1\nITEM: ATOMS id x y z radius\n1 {} 0.5 0.5 0.01\n";
  auto snap = [&](int ts, double x) {
    std::string s = head;
    s.replace(s.find("{}"), 2, std::to_string(ts));
    s.replace(s.find("{}"), 2, std::to_string(x));
    return s;
  };
  write(a, snap(5000, 0.7));
  write(b, snap(1000, 0.2));
  const auto s = read_lammps_dump({b.string(), a.string()}, std::nullopt, std::string("mm"));
  EXPECT_EQ(*s.timestep, 5000);
  EXPECT_NEAR(s.spheres.x[0], 0.7e-3, 1e-12);
}

TEST(Dump, CsvWithAndWithoutHeader) {
  const auto f = temp_file("p.csv");
  write(f, "# spheres\nx,y,z,diameter\n100,50,20,30\n200,60,20,20\n");
  const auto s = read_particle_csv(f.string(), "um");
  ASSERT_EQ(s.spheres.size(), 2u);
  EXPECT_NEAR(s.spheres.r[0], 15e-6, 1e-15);
  write(f, "0.1 0.05 0.02 0.015\n");
  const auto t = read_particle_csv(f.string(), "mm");
  EXPECT_NEAR(t.spheres.x[0], 1e-4, 1e-15);
  EXPECT_NEAR(t.spheres.r[0], 15e-6, 1e-15);
  write(f, "x,y,z,r\n1,2\n");
  EXPECT_THROW(read_particle_csv(f.string(), "um"), InputError);
}
