#include "layerscope/dem/io/vtk.hpp"

#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <cstring>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"

namespace layerscope::dem {

std::string base64(const unsigned char* d, std::size_t n) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const std::uint32_t b = (static_cast<std::uint32_t>(d[i]) << 16) |
                            (i + 1 < n ? static_cast<std::uint32_t>(d[i + 1]) << 8 : 0U) |
                            (i + 2 < n ? static_cast<std::uint32_t>(d[i + 2]) : 0U);
    out += t[(b >> 18) & 63];
    out += t[(b >> 12) & 63];
    out += i + 1 < n ? t[(b >> 6) & 63] : '=';
    out += i + 2 < n ? t[b & 63] : '=';
  }
  return out;
}

namespace {

/// VTK binary inline: base64 of (uint32 byte count header + data).
std::string encode(const std::vector<float>& v) {
  std::vector<unsigned char> buf(4 + v.size() * sizeof(float));
  const auto bytes = static_cast<std::uint32_t>(v.size() * sizeof(float));
  std::memcpy(buf.data(), &bytes, 4);
  std::memcpy(buf.data() + 4, v.data(), v.size() * sizeof(float));
  return base64(buf.data(), buf.size());
}

std::string array(const char* name, int comps, const std::vector<float>& v) {
  return fmt::format(
      "        <DataArray type=\"Float32\" Name=\"{}\" NumberOfComponents=\"{}\" "
      "format=\"binary\">{}</DataArray>\n",
      name, comps, encode(v));
}

}  // namespace

void write_vtp(const std::string& path, const Particles& p, double time_s, bool force) {
  const std::size_t n = p.size();
  std::vector<float> pts(3 * n), vel(3 * n), omg(3 * n), frc(3 * n), rad(n);
  std::vector<std::uint32_t> conn(n), offs(n);
  for (std::size_t i = 0; i < n; ++i) {
    pts[3 * i] = static_cast<float>(p.x[i]), pts[3 * i + 1] = static_cast<float>(p.y[i]),
            pts[3 * i + 2] = static_cast<float>(p.z[i]);
    vel[3 * i] = static_cast<float>(p.vx[i]), vel[3 * i + 1] = static_cast<float>(p.vy[i]),
            vel[3 * i + 2] = static_cast<float>(p.vz[i]);
    omg[3 * i] = static_cast<float>(p.wx[i]), omg[3 * i + 1] = static_cast<float>(p.wy[i]),
            omg[3 * i + 2] = static_cast<float>(p.wz[i]);
    frc[3 * i] = static_cast<float>(p.fx[i]), frc[3 * i + 1] = static_cast<float>(p.fy[i]),
            frc[3 * i + 2] = static_cast<float>(p.fz[i]);
    rad[i] = static_cast<float>(p.radius[i]);
    conn[i] = static_cast<std::uint32_t>(i);
    offs[i] = static_cast<std::uint32_t>(i + 1);
  }
  auto encode_u32 = [](const std::vector<std::uint32_t>& v) {
    std::vector<unsigned char> buf(4 + 4 * v.size());
    const auto bytes = static_cast<std::uint32_t>(4 * v.size());
    std::memcpy(buf.data(), &bytes, 4);
    std::memcpy(buf.data() + 4, v.data(), 4 * v.size());
    return base64(buf.data(), buf.size());
  };
  std::string s = fmt::format(
      "<?xml version=\"1.0\"?>\n<!-- layerscope {} ({}), t = {} s, SI units -->\n"
      "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
      "header_type=\"UInt32\">\n  <PolyData>\n    <Piece NumberOfPoints=\"{}\" "
      "NumberOfVerts=\"{}\">\n"
      "      <Points>\n",
      kVersion, kGitRevision, time_s, n, n);
  s += array("Points", 3, pts);
  s += "      </Points>\n      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
  s += array("radius", 1, rad) + array("velocity", 3, vel) + array("angular_velocity", 3, omg) +
       array("force", 3, frc);
  s += "      </PointData>\n      <Verts>\n";
  s += fmt::format(
      "        <DataArray type=\"UInt32\" Name=\"connectivity\" format=\"binary\">{}</DataArray>\n",
      encode_u32(conn));
  s += fmt::format(
      "        <DataArray type=\"UInt32\" Name=\"offsets\" format=\"binary\">{}</DataArray>\n",
      encode_u32(offs));
  s += "      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
  write_text_atomically(path, force, s);
}

void PvdSeries::write(const std::string& pvd_path, bool force) const {
  std::string s =
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" "
      "byte_order=\"LittleEndian\">\n  <Collection>\n";
  for (const auto& [t, file] : entries) {
    s += fmt::format("    <DataSet timestep=\"{}\" part=\"0\" file=\"{}\"/>\n", t, file);
  }
  s += "  </Collection>\n</VTKFile>\n";
  write_text_atomically(pvd_path, force, s);
}

}  // namespace layerscope::dem
