#pragma once
/// Rigid roller: a cylinder with its axis along y (spanning the periodic width), tessellated into
/// N flat facets with nodes on the true circle (docs/physics.md A.8). Prescribed kinematics: centre
/// x(t) = x0 + v_T t, angular velocity Ω = ω e_y (ω < 0 is counter-rotation for travel in +x: the
/// lowest point moves in +x relative to the centre). The wall velocity at a contact point is the
/// rigid-body v_T e_x + Ω × (p − c) (equal to 4C's interpolation of nodal velocities, since the
/// rigid field is linear on each facet).
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "layerscope/dem/vec.hpp"

namespace layerscope::dem {

struct Roller {
  double radius_m = 5e-3;
  int facets = 125;
  double centre_x0_m = 0, centre_z_m = 0;
  double traverse_m_s = 0.05;
  double omega_rad_s = 0;  ///< about +y
  double phase_rad = 0;    ///< rotation angle at t = 0
  /// The traverse ends when the centre reaches this x: the roller is then parked there (no
  /// translation, no rotation); infinite: never.
  double stop_x_m = std::numeric_limits<double>::infinity();

  /// Time at which the traverse ends (infinite if never).
  double stop_time_s() const {
    if (!(traverse_m_s != 0) || !std::isfinite(stop_x_m))
      return std::numeric_limits<double>::infinity();
    return std::max(0.0, (stop_x_m - centre_x0_m) / traverse_m_s);
  }
  Vec3 centre(double t) const {
    return {centre_x0_m + traverse_m_s * std::min(t, stop_time_s()), 0.0, centre_z_m};
  }
  double translation_m_s(double t) const { return t < stop_time_s() ? traverse_m_s : 0.0; }
  double angle(double t) const { return phase_rad + omega_rad_s * std::min(t, stop_time_s()); }
  double omega_at(double t) const { return t < stop_time_s() ? omega_rad_s : 0.0; }
  /// Velocity of the rigid roller at point p (y ignored).
  Vec3 velocity_at(const Vec3& p, double t) const;
  void validate() const;
};

/// A contact point between a sphere and the roller after de-duplication.
struct RollerContact {
  Vec3 point;  ///< closest point on the roller surface (y = particle's y)
  Vec3 n;      ///< unit normal from the particle centre to the point
  double gap = 0;
  int facet = 0;
  bool on_edge = false;  ///< closest point is a facet edge (a line along y)
};

/// The roller's pose at one time: centre, angle and the facet nodes on the circle (node k at
/// angle a0 + k·2π/N, k = 0 … N), computed once for the contact searches of a whole step.
struct RollerPose {
  RollerPose(const Roller& roller, double t);
  Vec3 c;
  double a0 = 0, step = 0, radius = 0, sag = 0;
  int facets = 0;
  std::vector<double> node_x, node_z;
};

/// At most one contact per facet searched (five), deepest first.
struct RollerContactSet {
  std::array<RollerContact, 5> c;
  int n = 0;
};

/// Contacts of a sphere (centre x, radius r) with the tessellated roller at time t, gap < range,
/// de-duplicated as in 4C (A.7): a shared edge seen from two facets is one contact, and an edge
/// point inside the penetration circle of a face contact is dropped. Sorted deepest first.
std::vector<RollerContact> roller_contacts(const Roller& roller, const Vec3& x, double r,
                                           double range, double t);
/// The same at a precomputed pose, without allocating (the simulation's per-particle search).
void roller_contacts(const RollerPose& pose, const Vec3& x, double r, double range,
                     RollerContactSet& out);

}  // namespace layerscope::dem
