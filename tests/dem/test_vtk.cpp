// VTK snapshots for ParaView: the .vtp arrays decode to the particles' values, and the .pvd
// series.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dem_test_util.hpp"
#include "layerscope/dem/io/vtk.hpp"
#include "layerscope/dem/particles.hpp"

namespace layerscope::dem {
namespace {

using namespace test;

/// The Float32 values of the base64 DataArray `name` of a VTK XML file with UInt32 headers
/// (RFC 4648 decoded here, independently of the writer); empty when absent or malformed.
std::vector<float> vtk_floats(const std::string& xml, const std::string& name) {
  const auto at = xml.find("Name=\"" + name + "\"");
  if (at == std::string::npos) return {};
  const auto b = xml.find('>', at) + 1, e = xml.find("</DataArray>", at);
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::vector<unsigned char> bytes;
  unsigned acc = 0;
  int bits = 0;
  for (std::size_t k = b; k < e && xml[k] != '='; ++k) {
    const auto v = alphabet.find(xml[k]);
    if (v == std::string::npos) return {};
    acc = (acc << 6) | static_cast<unsigned>(v), bits += 6;
    if (bits >= 8) bits -= 8, bytes.push_back(static_cast<unsigned char>((acc >> bits) & 0xffu));
  }
  if (bytes.size() < 4) return {};
  std::uint32_t count = 0;
  std::memcpy(&count, bytes.data(), 4);
  if (count != bytes.size() - 4 || count % 4 != 0) return {};
  std::vector<float> out(count / 4);
  std::memcpy(out.data(), bytes.data() + 4, count);
  return out;
}

TEST(Vtk, SnapshotIsWellFormedAndDecodes) {
  Particles p;
  p.add({1e-3, 2e-3, 3e-3}, 10e-6, kRho, {0.1, 0, 0});
  p.add({4e-3, 5e-3, 6e-3}, 20e-6, kRho);
  p.fz[1] = -2.5e-9;
  const auto dir = std::filesystem::temp_directory_path();
  const auto f = (dir / "layerscope-snap.vtp").string();
  std::filesystem::remove(f);
  write_vtp(f, p, 0.5, false);
  std::stringstream ss;
  ss << std::ifstream(f).rdbuf();
  const std::string s = ss.str();
  EXPECT_NE(s.find("NumberOfPoints=\"2\""), std::string::npos);
  EXPECT_NE(s.find("Name=\"radius\""), std::string::npos);
  // The arrays decode to the particles' values (float32).
  EXPECT_EQ(vtk_floats(s, "Points"),
            (std::vector<float>{1e-3f, 2e-3f, 3e-3f, 4e-3f, 5e-3f, 6e-3f}));
  EXPECT_EQ(vtk_floats(s, "radius"), (std::vector<float>{10e-6f, 20e-6f}));
  EXPECT_EQ(vtk_floats(s, "velocity"), (std::vector<float>{0.1f, 0, 0, 0, 0, 0}));
  EXPECT_EQ(vtk_floats(s, "force"), (std::vector<float>{0, 0, 0, 0, 0, -2.5e-9f}));
  EXPECT_EQ(base64(reinterpret_cast<const unsigned char*>("Man"), 3), "TWFu");  // RFC 4648
  EXPECT_EQ(base64(reinterpret_cast<const unsigned char*>("Ma"), 2), "TWE=");
  PvdSeries series{{{0.0, "a.vtp"}, {0.5, "layerscope-snap.vtp"}}};
  const auto pvd = (dir / "layerscope-series.pvd").string();
  std::filesystem::remove(pvd);
  series.write(pvd, false);
  std::stringstream ps;
  ps << std::ifstream(pvd).rdbuf();
  EXPECT_NE(ps.str().find("timestep=\"0.5\""), std::string::npos);
  std::filesystem::remove(f);
  std::filesystem::remove(pvd);
}

}  // namespace
}  // namespace layerscope::dem
