#include "layerscope/dem/particles.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

namespace layerscope::dem {

std::int64_t Particles::add(const Vec3& p, double r, double rho, const Vec3& v) {
  x.push_back(p.x), y.push_back(p.y), z.push_back(p.z);
  vx.push_back(v.x), vy.push_back(v.y), vz.push_back(v.z);
  for (auto* a : {&wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz})
    a->push_back(0.0);
  const double m = rho * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  radius.push_back(r);
  mass.push_back(m);
  inertia.push_back(0.4 * m * r * r);
  id.push_back(next_id_);
  return next_id_++;
}

void Particles::append(const Particles& more) {
  const Particles* src = &more;
  for (auto [to, from] : {std::pair{&x, &src->x},
                          {&y, &src->y},
                          {&z, &src->z},
                          {&vx, &src->vx},
                          {&vy, &src->vy},
                          {&vz, &src->vz},
                          {&wx, &src->wx},
                          {&wy, &src->wy},
                          {&wz, &src->wz},
                          {&fx, &src->fx},
                          {&fy, &src->fy},
                          {&fz, &src->fz},
                          {&tx, &src->tx},
                          {&ty, &src->ty},
                          {&tz, &src->tz},
                          {&radius, &src->radius},
                          {&mass, &src->mass},
                          {&inertia, &src->inertia}}) {
    to->insert(to->end(), from->begin(), from->end());
  }
  id.insert(id.end(), more.id.begin(), more.id.end());
  for (const std::int64_t k : more.id)
    next_id_ = std::max(next_id_, k + 1);
}

void Particles::compact(const std::vector<std::uint8_t>& keep) {
  std::size_t o = 0;
  for (std::size_t i = 0; i < size(); ++i) {
    if (!keep[i]) continue;
    for (auto* a : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius,
                    &mass, &inertia}) {
      (*a)[o] = (*a)[i];
    }
    id[o] = id[i];
    ++o;
  }
  for (auto* a : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius,
                  &mass, &inertia}) {
    a->resize(o);
  }
  id.resize(o);
}

double rms_speed(const Particles& p, const std::function<bool(std::size_t)>& include) {
  double mv2 = 0, m = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (include && !include(i)) continue;
    mv2 += p.mass[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
    m += p.mass[i];
  }
  return m > 0 ? std::sqrt(mv2 / m) : 0.0;
}

}  // namespace layerscope::dem
