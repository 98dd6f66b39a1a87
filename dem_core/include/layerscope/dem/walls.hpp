#pragma once
/// Rigid blade: an axis-aligned box in x–z spanning the periodic width, optionally with rounded
/// edges (the Minkowski sum of an inner box and a cylinder of radius edge_radius_m, so 0 gives a
/// sharp box and a thin box with a large radius gives a rounded-edge blade). Prescribed
/// translation; no rotation. Contact: closest point of the rounded box to the sphere centre.
#include <algorithm>
#include <array>
#include <limits>
#include <optional>

#include "layerscope/dem/vec.hpp"

namespace layerscope::dem {

struct Blade {
  double x_min_m = 0, x_max_m = 0.2e-3;  ///< outer extent at t = 0 (including the rounding)
  double z_min_m = 100e-6, z_max_m = 5e-3;
  double edge_radius_m = 0;
  double traverse_m_s = 0.05;                                     ///< along +x
  double stop_shift_m = std::numeric_limits<double>::infinity();  ///< traverse ends after this

  double shift(double t) const { return std::min(traverse_m_s * t, stop_shift_m); }

  void validate() const;
  /// Closest surface point to x, the unit normal from x to it and the gap (< 0: overlap), at time
  /// t. Empty when the sphere centre lies inside the inner box (no defined normal).
  struct Contact {
    Vec3 point, n;
    double gap = 0;
  };
  std::optional<Contact> contact(const Vec3& x, double r, double t) const;
  /// How deep the centre x lies inside the inner box at time t (m; 0 on or outside it).
  double depth_inside(const Vec3& x, double t) const;
  /// The inner box (the box shrunk by the edge radius) at time t: x0, x1, z0, z1.
  std::array<double, 4> inner_box(double t) const;
  Vec3 velocity(double t) const {
    return {traverse_m_s * t < stop_shift_m ? traverse_m_s : 0.0, 0, 0};
  }
};

}  // namespace layerscope::dem
