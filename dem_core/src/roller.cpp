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

std::vector<RollerContact> roller_contacts(const Roller& ro, const Vec3& x, double r, double range,
                                           double t) {
  std::vector<RollerContact> out;
  const Vec3 c = ro.centre(t);
  const double dx = x.x - c.x, dz = x.z - c.z;
  const double d2 = dx * dx + dz * dz;
  const double outer = ro.radius_m + r + range;
  // Far from the surface (nodes lie on the circle, facets inside by at most the sagitta).
  if (d2 > outer * outer) return out;
  const double sag = ro.radius_m * (1.0 - std::cos(std::numbers::pi / ro.facets));
  const double inner = ro.radius_m - sag - r - range;
  if (inner > 0 && d2 < inner * inner) return out;
  // Only the facets facing the particle can be close: search ±2 around the nearest angle.
  const double step = 2.0 * std::numbers::pi / ro.facets;
  const double a0 = ro.angle(t);
  const double phi = std::atan2(dz, dx) - a0;
  const int k0 = static_cast<int>(std::floor(phi / step));
  std::vector<RollerContact> cand;
  for (int dk = -2; dk <= 2; ++dk) {
    const int k = ((k0 + dk) % ro.facets + ro.facets) % ro.facets;
    const double t0 = a0 + k * step, t1 = a0 + (k + 1) * step;
    const double ax = c.x + ro.radius_m * std::cos(t0), az = c.z + ro.radius_m * std::sin(t0);
    const double bx = c.x + ro.radius_m * std::cos(t1), bz = c.z + ro.radius_m * std::sin(t1);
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
    cand.push_back({p, rv / d, gap, k, edge});
  }
  // De-duplicate: merge coincident edge points; drop edge points inside a face contact's circle.
  for (std::size_t i = 0; i < cand.size(); ++i) {
    bool keep = true;
    for (std::size_t j = 0; j < out.size() && keep; ++j) {
      if (norm(cand[i].point - out[j].point) < 1e-7 * r) keep = false;
    }
    if (keep && cand[i].on_edge) {
      for (const auto& f : cand) {
        if (f.on_edge || f.gap >= 0) continue;
        const double rc2 = r * r - (r + f.gap) * (r + f.gap);
        const Vec3 d = cand[i].point - f.point;
        if (dot(d, d) <= rc2 * (1 + 1e-12)) keep = false;
      }
    }
    if (keep) out.push_back(cand[i]);
  }
  std::sort(out.begin(), out.end(),
            [](const RollerContact& a, const RollerContact& b) { return a.gap < b.gap; });
  return out;
}

}  // namespace layerscope::dem
