#pragma once
/// Particle snapshots for ParaView: VTK XML PolyData (.vtp, binary data inline as base64) with
/// radius, velocity (m/s), angular velocity and force as point data, and a .pvd collection that
/// lists the snapshots with their simulated times. Written by hand (a few dozen lines) rather than
/// through libvtk, which would pull a very large dependency into the build for one file format.
#include <string>
#include <vector>

#include "layerscope/dem/particles.hpp"

namespace layerscope::dem {

/// Writes one snapshot atomically.
void write_vtp(const std::string& path, const Particles& p, double time_s, bool force);

/// A time series: snapshot files with their times, written as a .pvd collection.
struct PvdSeries {
  std::vector<std::pair<double, std::string>> entries;  ///< (time s, file relative to the .pvd)
  void write(const std::string& pvd_path, bool force) const;
};

std::string base64(const unsigned char* data, std::size_t n);

}  // namespace layerscope::dem
