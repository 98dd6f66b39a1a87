#pragma once
/// Particle store as structure of arrays (SI units): positions, velocities, angular velocities,
/// forces, torques, radius, mass, moment of inertia (2/5 m R²), and a stable global id.
#include <cstdint>
#include <functional>
#include <vector>

#include "layerscope/dem/vec.hpp"

namespace layerscope::dem {

struct Particles {
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz;
  std::vector<double> radius, mass, inertia;
  std::vector<std::int64_t> id;

  std::size_t size() const { return x.size(); }
  /// Appends a sphere of radius r (m) and density rho (kg/m³) at p with velocity v.
  std::int64_t add(const Vec3& p, double r, double rho, const Vec3& v = {});
  Vec3 position(std::size_t i) const { return {x[i], y[i], z[i]}; }
  Vec3 velocity(std::size_t i) const { return {vx[i], vy[i], vz[i]}; }
  Vec3 omega(std::size_t i) const { return {wx[i], wy[i], wz[i]}; }
  /// Appends every particle of `more`, keeping its ids, velocities, forces and torques.
  void append(const Particles& more);
  /// Removes particles with keep[i] == 0 (order of the rest preserved).
  void compact(const std::vector<std::uint8_t>& keep);

 private:
  std::int64_t next_id_ = 0;
};

/// Mass-weighted rms speed √(Σ m v² / Σ m) of the particles `include` accepts (all when empty);
/// 0 when none is accepted.
double rms_speed(const Particles& p, const std::function<bool(std::size_t)>& include = {});

}  // namespace layerscope::dem
