#include "layerscope/dem/walls.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "layerscope/error.hpp"

namespace layerscope::dem {

void Blade::validate() const {
  if (!(x_max_m - x_min_m > 2 * edge_radius_m) || !(z_max_m - z_min_m > 2 * edge_radius_m) ||
      edge_radius_m < 0) {
    throw ConfigError(fmt::format(
        "blade: box [{}, {}] × [{}, {}] m with edge radius {} m; expected a box wider and taller "
        "than twice the edge radius",
        x_min_m, x_max_m, z_min_m, z_max_m, edge_radius_m));
  }
}

std::array<double, 4> Blade::inner_box(double t) const {
  const double dx = shift(t);
  return {x_min_m + edge_radius_m + dx, x_max_m - edge_radius_m + dx, z_min_m + edge_radius_m,
          z_max_m - edge_radius_m};
}

std::optional<Blade::Contact> Blade::contact(const Vec3& x, double r, double t) const {
  const auto [x0, x1, z0, z1] = inner_box(t);
  const Vec3 q{std::clamp(x.x, x0, x1), x.y, std::clamp(x.z, z0, z1)};  // on the inner box
  const Vec3 d = q - x;
  const double len = norm(d);
  if (!(len > 0)) return std::nullopt;
  Contact c;
  c.n = d / len;
  c.point = q - edge_radius_m * c.n;
  c.gap = len - edge_radius_m - r;
  return c;
}

double Blade::depth_inside(const Vec3& x, double t) const {
  const auto [x0, x1, z0, z1] = inner_box(t);
  return std::max(0.0, std::min({x.x - x0, x1 - x.x, x.z - z0, z1 - x.z}));
}

}  // namespace layerscope::dem
