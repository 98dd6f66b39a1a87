#include "layerscope/dem/roller.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "layerscope/error.hpp"

namespace layerscope::dem {

Vec3 Roller::velocity_at(const Vec3& p, double t) const {
  const Vec3 c = centre(t);
  const Vec3 d{p.x - c.x, 0.0, p.z - c.z};
  return Vec3{translation_m_s(t), 0.0, 0.0} + cross(Vec3{0.0, omega_at(t), 0.0}, d);
}

void Roller::validate() const {
  if (!(radius_m > 0))
    throw ConfigError(fmt::format("roller.radius_m = {}; expected > 0", radius_m));
  if (facets < 3) throw ConfigError(fmt::format("roller.facets = {}; expected >= 3", facets));
  if (std::isfinite(stop_x_m) && traverse_m_s != 0 && (stop_x_m - centre_x0_m) / traverse_m_s < 0)
    throw ConfigError(
        fmt::format("roller: stop x {} m lies behind the start {} m", stop_x_m, centre_x0_m));
}

RollerPose::RollerPose(const Roller& ro, double t)
    : c(ro.centre(t)),
      a0(ro.angle(t)),
      step(2.0 * std::numbers::pi / ro.facets),
      radius(ro.radius_m),
      sag(ro.radius_m * (1.0 - std::cos(std::numbers::pi / ro.facets))),
      facets(ro.facets),
      node_x(static_cast<std::size_t>(ro.facets) + 1),
      node_z(static_cast<std::size_t>(ro.facets) + 1) {
  for (int k = 0; k <= facets; ++k) {
    const double a = a0 + k * step;  // node N at a0 + 2π, as the last facet's far end
    node_x[static_cast<std::size_t>(k)] = c.x + radius * std::cos(a);
    node_z[static_cast<std::size_t>(k)] = c.z + radius * std::sin(a);
  }
}

void roller_contacts(const RollerPose& ro, const Vec3& x, double r, double range,
                     RollerContactSet& out) {
  out.n = 0;
  const Vec3 c = ro.c;
  const double dx = x.x - c.x, dz = x.z - c.z;
  const double d2 = dx * dx + dz * dz;
  const double outer = ro.radius + r + range;
  // Far from the surface (nodes lie on the circle, facets inside by at most the sagitta).
  if (d2 > outer * outer) return;
  const double inner = ro.radius - ro.sag - r - range;
  if (inner > 0 && d2 < inner * inner) return;
  // Only the facets facing the particle can be close: search ±2 around the nearest angle.
  const double phi = std::atan2(dz, dx) - ro.a0;
  const int k0 = static_cast<int>(std::floor(phi / ro.step));
  std::array<RollerContact, 5> cand;
  int nc = 0;
  for (int dk = -2; dk <= 2; ++dk) {
    const int k = ((k0 + dk) % ro.facets + ro.facets) % ro.facets;
    const auto uk = static_cast<std::size_t>(k);
    const double ax = ro.node_x[uk], az = ro.node_z[uk];
    const double bx = ro.node_x[uk + 1], bz = ro.node_z[uk + 1];
    const double ex = bx - ax, ez = bz - az;
    double s = ((x.x - ax) * ex + (x.z - az) * ez) / (ex * ex + ez * ez);
    bool edge = false;
    if (s <= 0.0) s = 0.0, edge = true;
    if (s >= 1.0) s = 1.0, edge = true;
    const Vec3 p{ax + s * ex, x.y, az + s * ez};
    const Vec3 rv = p - x;
    const double d = norm(rv);
    if (!(d > 0)) continue;
    const double gap = d - r;
    if (gap >= range) continue;
    cand[static_cast<std::size_t>(nc++)] = {p, rv / d, gap, k, edge};
  }
  // De-duplicate: merge coincident edge points; drop edge points inside a face contact's circle.
  for (int i = 0; i < nc; ++i) {
    const RollerContact& ci = cand[static_cast<std::size_t>(i)];
    bool keep = true;
    for (int j = 0; j < out.n && keep; ++j) {
      if (norm(ci.point - out.c[static_cast<std::size_t>(j)].point) < 1e-7 * r) keep = false;
    }
    if (keep && ci.on_edge) {
      for (int j = 0; j < nc; ++j) {
        const RollerContact& f = cand[static_cast<std::size_t>(j)];
        if (f.on_edge || f.gap >= 0) continue;
        const double rc2 = r * r - (r + f.gap) * (r + f.gap);
        const Vec3 d = ci.point - f.point;
        if (dot(d, d) <= rc2 * (1 + 1e-12)) keep = false;
      }
    }
    if (keep) out.c[static_cast<std::size_t>(out.n++)] = ci;
  }
  // Deepest first; an insertion sort keeps ties in search order (as std::sort does on so few).
  for (int i = 1; i < out.n; ++i) {
    const RollerContact v = out.c[static_cast<std::size_t>(i)];
    int j = i;
    for (; j > 0 && v.gap < out.c[static_cast<std::size_t>(j - 1)].gap; --j)
      out.c[static_cast<std::size_t>(j)] = out.c[static_cast<std::size_t>(j - 1)];
    out.c[static_cast<std::size_t>(j)] = v;
  }
}

std::vector<RollerContact> roller_contacts(const Roller& ro, const Vec3& x, double r, double range,
                                           double t) {
  RollerContactSet set;
  roller_contacts(RollerPose(ro, t), x, r, range, set);
  return {set.c.begin(), set.c.begin() + set.n};
}

}  // namespace layerscope::dem
