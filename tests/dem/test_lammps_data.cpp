// LAMMPS data files (atom_style sphere): read in each unit style, written and read back, and
// the refusals of malformed files naming the file and line.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "layerscope/dem/lammps_data.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {
namespace {

namespace fs = std::filesystem;

fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("layerscope_data_" + name);
  std::ofstream(p) << text;
  return p;
}

const char* kMicro = R"(LAMMPS data file, micro units

2 atoms
1 atom types

0 100 xlo xhi
0 50 ylo yhi
0 80 zlo zhi

Atoms # sphere

1 1 20 4.43 10 10 10 0 0 0
2 1 30 4.43 40 20 15 0 0 0

Velocities

2 0.01 0 0 0 0 0.5
1 0 0 -0.02 0 0 0
)";

TEST(LammpsData, ReadsMicroUnitsIntoSi) {
  const auto s = read_lammps_data(write_file("micro", kMicro).string(), "micro");
  ASSERT_EQ(s.particles.size(), 2u);
  EXPECT_DOUBLE_EQ(s.box_hi[0], 100e-6);
  EXPECT_DOUBLE_EQ(s.particles.radius[0], 10e-6);
  EXPECT_DOUBLE_EQ(s.particles.x[1], 40e-6);
  // 4.43 pg/µm³ = 4430 kg/m³: m = ρ 4/3 π r³.
  EXPECT_NEAR(s.particles.mass[1], 4430 * 4.0 / 3.0 * std::numbers::pi * std::pow(15e-6, 3),
              1e-12 * s.particles.mass[1]);
  EXPECT_TRUE(s.has_velocities);
  EXPECT_DOUBLE_EQ(s.particles.vz[0], -0.02);  // µm/µs = m/s
  EXPECT_DOUBLE_EQ(s.particles.wz[1], 0.5e6);  // rad/µs
  EXPECT_EQ(s.particles.id[1], 2);
}

TEST(LammpsData, WrittenFileReadsBackBitForBit) {
  const auto a = read_lammps_data(write_file("micro2", kMicro).string(), "micro");
  const fs::path out = fs::temp_directory_path() / "layerscope_data_out.data";
  fs::remove(out);
  write_lammps_data(out, a.particles, a.box_lo, a.box_hi, "written by the test", false);
  const auto b = read_lammps_data(out.string(), "si");
  ASSERT_EQ(b.particles.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(b.particles.x[i], a.particles.x[i]);
    EXPECT_EQ(b.particles.radius[i], a.particles.radius[i]);
    EXPECT_NEAR(b.particles.mass[i], a.particles.mass[i], 1e-15 * a.particles.mass[i]);
    EXPECT_EQ(b.particles.wz[i], a.particles.wz[i]);
  }
  EXPECT_THROW(write_lammps_data(out, a.particles, a.box_lo, a.box_hi, "again", false),
               OutputError);
}

void expect_refused(const std::string& name, const std::string& text, const std::string& units,
                    const std::string& words) {
  const auto p = write_file(name, text);
  try {
    read_lammps_data(p.string(), units);
    FAIL() << name << " was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(p.string()), std::string::npos) << m;
    EXPECT_NE(m.find(words), std::string::npos) << m;
  }
}

TEST(LammpsData, RefusesMalformedFilesNamingFileAndLine) {
  std::string s = kMicro;
  expect_refused("style", std::string(s).replace(s.find("# sphere"), 8, "# full"), "micro",
                 ":10: atom style 'full'");
  expect_refused("noatoms", s.substr(0, s.find("Atoms")), "micro", "no Atoms section");
  std::string dup = s;
  dup.replace(dup.find("\n2 1 30"), 7, "\n1 1 30");
  expect_refused("dup", dup, "micro", "atom id 1 appears twice");
  // Diameters in the wrong unit (here 1000 × too large) exceed the box; a length unit that scales
  // box and diameters alike shows in the density instead (dem spread checks it).
  std::string big = s;
  big.replace(big.find("1 1 20 4.43"), 11, "1 1 20000 4.43");
  expect_refused("units", big, "micro", "are the units (micro) right?");
  std::string outside = s;
  outside.replace(outside.find("40 20 15"), 8, "40 70 15");
  expect_refused("outside", outside, "micro", "atom 2 is outside the box");
  std::string fields = s;
  fields.replace(fields.find(" 0 0 0\n2"), 6, "");
  fields.replace(fields.find("10 10 10"), 8, "10 10");
  expect_refused("fields", fields, "micro", "6 fields");
  EXPECT_THROW(read_lammps_data(write_file("u", s).string(), "metal"), ConfigError);
}

}  // namespace
}  // namespace layerscope::dem
