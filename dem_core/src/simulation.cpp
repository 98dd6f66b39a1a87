#include "layerscope/dem/simulation.hpp"

#include <emmintrin.h>
#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>

#include "cell_pairs.hpp"
#include "layerscope/dem/contact/kernel.hpp"
#include "layerscope/error.hpp"
#include "pair_batch.hpp"

namespace layerscope::dem {

namespace {
// A pair-sum record (Simulation::Acc: fx, fy, fz, tx, ty, tz) as three pairs of doubles.
static_assert(sizeof(double) * 6 == 48);
template <class A>
[[gnu::always_inline]] inline void load_acc(const A* r, __m128d& a0, __m128d& a1, __m128d& a2) {
  static_assert(sizeof(A) == 48);
  const auto* d = reinterpret_cast<const double*>(r);
  a0 = _mm_loadu_pd(d), a1 = _mm_loadu_pd(d + 2), a2 = _mm_loadu_pd(d + 4);
}
template <class A>
[[gnu::always_inline]] inline void store_acc(A* r, __m128d a0, __m128d a1, __m128d a2) {
  static_assert(sizeof(A) == 48);
  auto* d = reinterpret_cast<double*>(r);
  _mm_storeu_pd(d, a0), _mm_storeu_pd(d + 2, a1), _mm_storeu_pd(d + 4, a2);
}

/// A contact history's lines (56 bytes: one line or two), for reading and writing.
inline void prefetch_history(const ContactHistory* h) {
  static_assert(sizeof(ContactHistory) <= 64);
  __builtin_prefetch(h, 1);
  __builtin_prefetch(reinterpret_cast<const char*>(h) + sizeof(ContactHistory) - 1, 1);
}

/// v.resize(n), with a quarter more capacity when it must grow: the pair list's length changes a
/// little at every build, and an exact fit would be reallocated at most builds (fresh pages
/// faulted in and zeroed, the old contents copied).
template <class V>
void grow(V& v, std::size_t n) {
  if (n > v.capacity()) v.reserve(n + n / 4);
  v.resize(n);
}
}  // namespace

Simulation::Simulation(Particles particles, ContactLaw law, Domain domain,
                       SimulationSettings settings)
    : p_(std::move(particles)), law_(std::move(law)), dom_(domain), set_(settings) {
  law_.validate();
  lc_ = law_.constants();
  if (p_.size() == 0) throw ConfigError("simulation: no particle");
  double m_min = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < p_.size(); ++i) {
    m_min = std::min(m_min, p_.mass[i]);
    r_max_ = std::max(r_max_, p_.radius[i]);
  }
  dt_ = set_.dt_s > 0 ? set_.dt_s : critical_time_step(law_, m_min);
  if (!(set_.skin_m > 0)) throw ConfigError("simulation.skin_m: expected > 0");
  touch_.assign(p_.size(), 0);
  inv_period_y_ = dom_.period_y_m > 0 ? 1.0 / dom_.period_y_m : 0.0;
  if (dom_.period_y_m > 0 && dom_.period_y_m < 3.0 * (2.0 * r_max_ + law_.interaction_range_m())) {
    throw ConfigError(fmt::format(
        "domain.period_y_m = {} m is less than three interaction diameters", dom_.period_y_m));
  }
}

void Simulation::add_wall(const PlaneWall& w) {
  PlaneWall wall = w;
  const double len = norm(wall.normal);
  if (!(len > 0)) throw ConfigError(fmt::format("wall '{}': normal has zero length", w.name));
  wall.normal = wall.normal / len;
  if (walls_.size() >= kMaxWalls)
    throw ConfigError(fmt::format("wall '{}': at most {} plane walls", w.name, kMaxWalls));
  walls_.push_back(wall);
  wall_history_.emplace_back(p_.size());
  refresh_touch();
  forces_valid_ = false;
}

void Simulation::set_roller(const Roller& r) {
  r.validate();
  roller_ = r;
  roller_history_.assign(p_.size(), {});
  roller_f_.assign(p_.size(), {});
  roller_t_.assign(p_.size(), {});
  refresh_touch();
  forces_valid_ = false;
}

void Simulation::set_blade(const Blade& b) {
  b.validate();
  blade_ = b;
  blade_history_.assign(p_.size(), {});
  refresh_touch();
  forces_valid_ = false;
}

void PairHistories::assign_fresh(std::size_t n) {
  for (auto* v : arrays())
    v->assign(n, 0.0);
  tstick.assign(n, 1.0), rstick.assign(n, 1.0);
}

ContactHistory PairHistories::get(std::size_t k) const {
  return {{tsx[k], tsy[k], tsz[k]}, {rsx[k], rsy[k], rsz[k]}, tstick[k] != 0.0, rstick[k] != 0.0};
}

void PairHistories::set(std::size_t k, const ContactHistory& h) {
  tsx[k] = h.tangential_spring.x, tsy[k] = h.tangential_spring.y, tsz[k] = h.tangential_spring.z;
  rsx[k] = h.rolling_spring.x, rsy[k] = h.rolling_spring.y, rsz[k] = h.rolling_spring.z;
  tstick[k] = h.tangential_stick ? 1.0 : 0.0, rstick[k] = h.rolling_stick ? 1.0 : 0.0;
}

void PairHistories::set_fresh(std::size_t k) {
  tsx[k] = 0.0, tsy[k] = 0.0, tsz[k] = 0.0, rsx[k] = 0.0, rsy[k] = 0.0, rsz[k] = 0.0;
  tstick[k] = 1.0, rstick[k] = 1.0;
}

void PairHistories::copy(std::size_t k, const PairHistories& f, std::size_t q) {
  tsx[k] = f.tsx[q], tsy[k] = f.tsy[q], tsz[k] = f.tsz[q];
  rsx[k] = f.rsx[q], rsy[k] = f.rsy[q], rsz[k] = f.rsz[q];
  tstick[k] = f.tstick[q], rstick[k] = f.rstick[q];
}

std::vector<std::vector<double>*> PairHistories::arrays() {
  return {&tsx, &tsy, &tsz, &rsx, &rsy, &rsz, &tstick, &rstick};
}

std::vector<PairContact> Simulation::pairs() const {
  const auto ord = key_order();
  std::vector<PairContact> out(pi_.size());
  for (std::size_t k = 0; k < pi_.size(); ++k)
    out[k] = {pi_[ord[k]], pj_[ord[k]], ph_.get(ord[k])};
  return out;
}

namespace {
bool is_fresh(const ContactHistory& h) {
  return h.tangential_stick && h.rolling_stick && norm2(h.tangential_spring) == 0 &&
         norm2(h.rolling_spring) == 0;
}

/// A pair history as the lanes store it (springs, stick flags as 1.0 / 0.0) is in use: not a
/// fresh one.
bool in_use(double tsx, double tsy, double tsz, double rsx, double rsy, double rsz, double tst,
            double rst) {
  return tst == 0.0 || rst == 0.0 || tsx != 0.0 || tsy != 0.0 || tsz != 0.0 || rsx != 0.0 ||
         rsy != 0.0 || rsz != 0.0;
}

/// A spring component holding −0 (a re-sort's sign change of a zero spring).
bool negative_zero(double tsx, double tsy, double tsz, double rsx, double rsy, double rsz) {
  return std::signbit(tsx) || std::signbit(tsy) || std::signbit(tsz) || std::signbit(rsx) ||
         std::signbit(rsy) || std::signbit(rsz);
}
}  // namespace

void Simulation::refresh_touch() {
  touch_.assign(p_.size(), 0);
  for (std::size_t i = 0; i < p_.size(); ++i) {
    std::uint32_t t = 0;
    for (std::size_t w = 0; w < walls_.size(); ++w)
      if (!is_fresh(wall_history_[w][i])) t |= 1u << w;
    if (roller_ &&
        (!is_fresh(roller_history_[i]) || norm2(roller_f_[i]) > 0 || norm2(roller_t_[i]) > 0)) {
      t |= kRollerBit;
    }
    if (blade_ && !is_fresh(blade_history_[i])) t |= kBladeBit;
    touch_[i] = t;
  }
}

Vec3 Simulation::separation(std::size_t i, std::size_t j) const {
  Vec3 d{p_.x[j] - p_.x[i], p_.y[j] - p_.y[i], p_.z[j] - p_.z[i]};
  if (dom_.period_y_m > 0) d.y -= dom_.period_y_m * std::nearbyint(d.y * inv_period_y_);
  return d;
}

bool Simulation::skin_exceeded(std::optional<double> largest) const {
  // A pair missing from the list had d ≥ R_i + R_j + range + s_i + s_j at the build; it can
  // interact only after the partners' displacements δ_i + δ_j exceed s_i + s_j, so the list stays
  // valid while the two largest excesses δ − s sum to at most zero (some particle has moved more
  // than its s ≥ skin/2 by then).
  if (x0_.size() != p_.size() || half_skin_.size() != p_.size()) return true;
  const auto n = static_cast<std::ptrdiff_t>(p_.size());
  const double ly = dom_.period_y_m;
  const double* __restrict x = p_.x.data(), * __restrict y = p_.y.data();
  const double* __restrict z = p_.z.data(), * __restrict x0 = x0_.data();
  const double* __restrict y0 = y0_.data(), * __restrict z0 = z0_.data();
  const double* __restrict s = half_skin_.data();
  const double l = ly > 0 ? ly : std::numeric_limits<double>::infinity();
  const auto excess = [=](std::ptrdiff_t i) {
    return batch::skin_excess(x[i], y[i], z[i], x0[i], y0[i], z0[i], s[i], l);
  };
  // The largest excess e₁ (given by the drift, or found here); the list is valid when e₁ ≤ 0,
  // else when no other excess exceeds −e₁ (e₁ + e₂ > 0 exactly when e₂ > −e₁). Passes in lanes
  // instead of a top-two scan.
  double e1 = -1e300;
  if (largest) {
    e1 = *largest;
  } else {
#pragma omp parallel for simd schedule(static) reduction(max : e1)
    for (std::ptrdiff_t i = 0; i < n; ++i)
      e1 = std::max(e1, excess(i));
  }
  if (e1 <= 0.0) return false;
  std::ptrdiff_t above = 0;
#pragma omp parallel for simd schedule(static) reduction(+ : above)
  for (std::ptrdiff_t i = 0; i < n; ++i)
    above += excess(i) > -e1;
  return above >= 2;  // e₁'s own particle and another
}

namespace {
/// Cell grid of the neighbour search: cubic cells of side `reach` in x and z over the particles'
/// extent, and ny ≥ 3 cells across the period in y (else one). Cells are numbered with x slowest
/// and y fastest, so a range of cells (and of particles re-sorted by cell) is a slab across the
/// bed: compact for the long, thin beds of spreading runs.
struct CellGrid {
  double xmin = 0, zmin = 0, reach = 1, ly = 0, cy = 1;
  long nx = 1, ny = 1, nz = 1;
  long cell(double x, double y, double z, long& ix, long& iy, long& iz) const {
    ix = std::min(nx - 1, static_cast<long>((x - xmin) / reach));
    iz = std::min(nz - 1, static_cast<long>((z - zmin) / reach));
    if (ny > 1) {
      const double w = y - ly * std::floor(y / ly);
      iy = std::min(ny - 1, static_cast<long>(w / cy));
    } else {
      iy = 0;
    }
    return (ix * nz + iz) * ny + iy;
  }
};

CellGrid make_grid(const Particles& p, double reach, double ly) {
  CellGrid g;
  double xmin = 1e300, xmax = -1e300, zmin = 1e300, zmax = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) {
    xmin = std::min(xmin, p.x[i]), xmax = std::max(xmax, p.x[i]);
    zmin = std::min(zmin, p.z[i]), zmax = std::max(zmax, p.z[i]);
  }
  const auto cells = [&](double lo, double hi) {
    return std::max<long>(1, static_cast<long>(std::floor((hi - lo) / reach)) + 1);
  };
  g.xmin = xmin, g.zmin = zmin, g.reach = reach, g.ly = ly;
  g.nx = cells(xmin, xmax), g.nz = cells(zmin, zmax);
  if (ly > 0) g.ny = std::max<long>(1, static_cast<long>(std::floor(ly / reach)));
  if (g.ny < 3) g.ny = 1;
  g.cy = ly > 0 ? ly / static_cast<double>(g.ny) : 1.0;
  return g;
}

template <class T>
void permute(std::vector<T>& v, const std::vector<std::uint32_t>& perm) {
  if (v.size() != perm.size()) return;
  std::vector<T> out(v.size());
  for (std::size_t k = 0; k < perm.size(); ++k)
    out[k] = v[perm[k]];
  v.swap(out);
}
}  // namespace

void Simulation::resort_by_cell(double reach) {
  const std::size_t n = p_.size();
  const CellGrid grid = make_grid(p_, reach, dom_.period_y_m);
  std::vector<std::pair<long, std::uint32_t>> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    long ix, iy, iz;
    key[i] = {grid.cell(p_.x[i], p_.y[i], p_.z[i], ix, iy, iz), static_cast<std::uint32_t>(i)};
  }
  std::sort(key.begin(), key.end());
  std::vector<std::uint32_t> perm(n), inv(n);  // perm[new] = old
  for (std::size_t k = 0; k < n; ++k)
    perm[k] = key[k].second, inv[key[k].second] = static_cast<std::uint32_t>(k);
  for (auto* v : {&p_.x, &p_.y, &p_.z, &p_.vx, &p_.vy, &p_.vz, &p_.wx, &p_.wy, &p_.wz, &p_.fx,
                  &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.radius, &p_.mass, &p_.inertia})
    permute(*v, perm);
  permute(p_.id, perm);
  for (auto& h : wall_history_)
    permute(h, perm);
  permute(roller_history_, perm), permute(roller_f_, perm), permute(roller_t_, perm);
  permute(blade_history_, perm);
  permute(touch_, perm);
  permute(half_skin_, perm);
  // Pairs keep their histories under the new indices (i < j; a swapped pair's tangential spring
  // changes sign with the relative velocity, the rolling spring does not).
  const std::size_t np = pi_.size();
  for (std::size_t k = 0; k < np; ++k) {
    std::uint32_t i = inv[pi_[k]], j = inv[pj_[k]];
    if (i > j) {
      std::swap(i, j);
      ph_.tsx[k] = ph_.tsx[k] * -1.0, ph_.tsy[k] = ph_.tsy[k] * -1.0;
      ph_.tsz[k] = ph_.tsz[k] * -1.0;
    }
    pi_[k] = i, pj_[k] = j;
  }
  sort_pairs_by_key();
}

void Simulation::sort_pairs_by_key() {
  const std::size_t np = pi_.size();
  std::vector<std::uint32_t> ord(np);  // the pairs in (i, j) order
  for (std::size_t k = 0; k < np; ++k)
    ord[k] = static_cast<std::uint32_t>(k);
  std::sort(ord.begin(), ord.end(), [this](std::uint32_t a, std::uint32_t b) {
    return pi_[a] != pi_[b] ? pi_[a] < pi_[b] : pj_[a] < pj_[b];
  });
  permute(pi_, ord), permute(pj_, ord);
  for (auto* v : ph_.arrays())
    permute(*v, ord);
  split_ = false;
}

void Simulation::build_neighbours() {
  // A non-finite position has no cell: stop with the particle named (the guard after the forces
  // catches what a step makes; this, what a state was given or a caller kept after a guard stop).
  {
    const auto sn = static_cast<std::ptrdiff_t>(p_.size());
    std::ptrdiff_t bad = sn;
#pragma omp parallel for schedule(static) reduction(min : bad)
    for (std::ptrdiff_t ii = 0; ii < sn; ++ii) {
      const auto i = static_cast<std::size_t>(ii);
      if (!std::isfinite(p_.x[i] + p_.y[i] + p_.z[i])) bad = std::min(bad, ii);
    }
    if (bad < sn) {
      throw AnalysisError(fmt::format(
          "DEM neighbour build at t = {:.6g} s (step {}): particle {} has a non-finite position",
          time_, step_, p_.id[static_cast<std::size_t>(bad)]));
    }
  }
  const double reach = 2.0 * r_max_ + lc_.range + set_.skin_m;
  if (set_.resort_every_builds > 0 && p_.size() >= set_.resort_min_particles && builds_ > 0 &&
      builds_ % static_cast<std::size_t>(set_.resort_every_builds) == 0) {
    resort_by_cell(reach);
    ++resorts_;
  }
  const std::size_t n = p_.size();
  // Each particle's half-skin from its speed (SimulationSettings::skin_lookahead_steps); the
  // cells cover the largest pair cut-off.
  const double h0 = 0.5 * set_.skin_m, h_max = h0 * std::max(1.0, set_.skin_max_factor);
  const double ahead = 1.5 * set_.skin_lookahead_steps * dt_;
  half_skin_.resize(n);
  double s_max = h0;
  const auto sn = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static) reduction(max : s_max)
  for (std::ptrdiff_t ii = 0; ii < sn; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    const double v =
        std::sqrt(p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]) * ahead;
    half_skin_[i] = std::clamp(v, h0, h_max);
    s_max = std::max(s_max, half_skin_[i]);
  }
  const CellGrid grid = make_grid(p_, 2.0 * r_max_ + lc_.range + 2.0 * s_max, dom_.period_y_m);
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const double ly = dom_.period_y_m;
  // Counting sort of the particles into cells, and a packed copy (x, y wrapped into the period
  // when y is divided into cells, z, r) in cell order so each cell's candidates are contiguous.
  const auto ncell = static_cast<std::size_t>(nx * ny * nz);
  // Scratch kept between builds (no fresh pages to fault in and zero at every build).
  auto& sc = build_scratch_;
  auto &head = sc.head, &order = sc.order, &cid = sc.cid;
  head.assign(ncell + 1, 0), order.resize(n + batch::kPackedPadding), cid.resize(n);
  const auto nn_c = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t ii = 0; ii < nn_c; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    long ix, iy, iz;
    cid[i] = static_cast<std::uint32_t>(grid.cell(p_.x[i], p_.y[i], p_.z[i], ix, iy, iz));
  }
  for (std::size_t i = 0; i < n; ++i)
    ++head[cid[i] + 1];
  for (std::size_t c = 0; c < ncell; ++c)
    head[c + 1] += head[c];
  {
    auto& fill = sc.fill;
    fill.assign(head.begin(), head.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      order[fill[cid[i]]++] = static_cast<std::uint32_t>(i);
  }
  const std::size_t padded = n + batch::kPackedPadding;
  sc.px.resize(padded), sc.py.resize(padded), sc.pz.resize(padded), sc.pr.resize(padded);
  const bool wrap_cells = ny > 1;
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t i = order[k];
    sc.px[k] = p_.x[i], sc.pz[k] = p_.z[i];
    sc.py[k] = wrap_cells ? p_.y[i] - ly * std::floor(p_.y[i] / ly) : p_.y[i];
    sc.pr[k] = p_.radius[i] + half_skin_[i];  // r + s: the pair's cut-off
  }
  const batch::PackedCells pk{sc.px.data(), sc.py.data(), sc.pz.data(), sc.pr.data(), order.data()};
  // The candidate test in AVX-512 or AVX2 lanes where the processor has them (the same pairs).
  const batch::Isa isa = set_.vectorised_pairs ? batch::best_isa() : batch::Isa::baseline;
  // Half stencil: each cell against itself (b after a) and the 13 neighbour cells whose offset
  // (dx, dz, dy) is lexicographically positive; with ny ≥ 3 the ±1 neighbours in y are distinct
  // cells, so every pair of neighbouring cells is visited once.
  struct Offset {
    long dx, dz, dy;
  };
  std::vector<Offset> fwd;
  for (long dx = 0; dx <= 1; ++dx)
    for (long dz = -1; dz <= 1; ++dz)
      for (long dy = (wrap_cells ? -1 : 0); dy <= (wrap_cells ? 1 : 0); ++dy)
        if (dx > 0 || dz > 0 || (dz == 0 && dy > 0)) fwd.push_back({dx, dz, dy});
  const double range = lc_.range;                // the skins are in the packed radii
  const bool min_image = ly > 0 && !wrap_cells;  // one cell across the period
  const int nthreads = omp_get_max_threads();
  auto& found = sc.found;
  found.resize(static_cast<std::size_t>(nthreads));
  for (auto& part : found)  // (a smaller team would leave old pairs in the others)
    part.clear();
#pragma omp parallel num_threads(nthreads)
  {
    auto& out = found[static_cast<std::size_t>(omp_get_thread_num())];
    // Each cell pair's hits appended at the end; the buffer is grown ahead of each cell pair
    // (with the slack of a whole vector).
    std::size_t cnt = 0;
    const auto scan = [&](std::uint32_t a0, std::uint32_t a1, std::uint32_t b0, std::uint32_t b1,
                          bool self, double shift) {
      const std::size_t more = std::size_t{a1 - a0} * (b1 - b0) + 8;
      if (cnt + more > out.size()) out.resize(std::max(cnt + more, 2 * out.size()));
      cnt += batch::cell_pairs(pk, a0, a1, b0, b1, self, shift, range, min_image, ly,
                               out.data() + cnt, isa);
    };
#pragma omp for schedule(dynamic, 64)
    for (std::size_t c = 0; c < ncell; ++c) {
      const std::uint32_t a0 = head[c], a1 = head[c + 1];
      if (a0 == a1) continue;
      scan(a0, a1, a0, a1, true, 0.0);
      const long iy = static_cast<long>(c) % ny, iz = static_cast<long>(c) / ny % nz,
                 ix = static_cast<long>(c) / (ny * nz);
      for (const auto& o : fwd) {
        const long jx = ix + o.dx, jz = iz + o.dz;
        if (jx >= nx || jz < 0 || jz >= nz) continue;
        long jy = iy + o.dy;
        double shift = 0.0;
        if (jy < 0) jy += ny, shift = -ly;
        if (jy >= ny) jy -= ny, shift = ly;
        const auto cc = static_cast<std::size_t>((jx * nz + jz) * ny + jy);
        if (head[cc] < head[cc + 1]) scan(a0, a1, head[cc], head[cc + 1], false, shift);
      }
    }
    out.resize(cnt);
  }
  // The pair list sorted by (i, j): counted per i, scattered, each i's partners sorted. The set
  // of pairs does not depend on the threads, so neither does the list.
  auto& start = sc.start;
  start.assign(n + 1, 0);
  for (const auto& part : found)
    for (const std::uint64_t ij : part)
      ++start[(ij >> 32) + 1];
  for (std::size_t i = 0; i < n; ++i)
    start[i + 1] += start[i];
  auto& js = sc.js;
  grow(js, start[n]);
  {
    auto& fill = sc.fill;
    fill.assign(start.begin(), start.end() - 1);
    for (const auto& part : found)
      for (const std::uint64_t ij : part)
        js[fill[ij >> 32]++] = static_cast<std::uint32_t>(ij);
  }
  const std::size_t total = start[n];
  auto &ni = sc.ni, &nj = sc.nj;  // swapped with the pair list below
  grow(ni, total), grow(nj, total);
  const auto nn_i = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t ii = 0; ii < nn_i; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    std::sort(js.begin() + start[i], js.begin() + start[i + 1]);
    for (std::uint32_t k = start[i]; k < start[i + 1]; ++k)
      ni[k] = static_cast<std::uint32_t>(i), nj[k] = js[k];
  }
  // Each new pair's history source: the same pair in the old list (indices are stable between
  // builds; removals and re-sorting remap the old list first), found by a merge with the old
  // list read in (i, j) order, in parallel over blocks of pairs; kFresh if it is new. The
  // histories themselves are gathered once, into the split order (build_force_plan).
  auto& src = sc.src;
  grow(src, total);
  const auto key = [](std::uint32_t i, std::uint32_t j) {
    return (static_cast<std::uint64_t>(i) << 32) | j;
  };
  const std::size_t nold = pi_.size();
  auto& old_ord = sc.ord;
  key_order(old_ord);
  const auto old_key = [&](std::size_t q) { return key(pi_[old_ord[q]], pj_[old_ord[q]]); };
#pragma omp parallel num_threads(nthreads)
  {
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    const auto nt = static_cast<std::size_t>(omp_get_num_threads());
    const std::size_t lo = total * t / nt, hi = total * (t + 1) / nt;
    if (lo < hi) {
      std::size_t q = 0, top = nold;  // first old pair not before pair lo
      const std::uint64_t first = key(ni[lo], nj[lo]);
      while (q < top) {
        const std::size_t mid = (q + top) / 2;
        if (old_key(mid) < first) {
          q = mid + 1;
        } else {
          top = mid;
        }
      }
      for (std::size_t k = lo; k < hi; ++k) {
        const std::uint64_t kk = key(ni[k], nj[k]);
        while (q < nold && old_key(q) < kk)
          ++q;
        src[k] = q < nold && old_key(q) == kk ? old_ord[q] : kFresh;
      }
    }
  }
  std::swap(pi_, ni), std::swap(pj_, nj);
  split_ = false;  // the new list is in (i, j) order; build_force_plan splits it
  x0_ = p_.x, y0_ = p_.y, z0_ = p_.z;
  build_force_plan(&src);
  r_min_ = *std::min_element(p_.radius.begin(), p_.radius.end());
  ++builds_;
}

void Simulation::build_force_plan(const std::vector<std::uint32_t>* src) {
  // The list is in (i, j) order and is split here, or already split (split_, from a
  // checkpoint) at the given points. With src (a build), pair k's history is the current
  // history src[k] (kFresh: a fresh one), gathered here straight into the split order.
  const std::size_t n = p_.size(), np = pi_.size();
  // Automatic: about 24 chunks (a dozen per thread on two cores, balanced however the pairs
  // fall), of 256 to 4096 particles. The size depends on the particle count only.
  chunk_ = set_.force_chunk_particles > 0 ? set_.force_chunk_particles
                                          : std::clamp<std::size_t>((n + 23) / 24, 256, 4096);
  const std::size_t chunk = chunk_;
  const std::size_t nchunks = (n + chunk - 1) / chunk;
  // A checkpoint's split saved with another chunk size: the list back in (i, j) order first.
  if (split_ && (split_chunk_ != chunk || chunk_split_.size() != nchunks)) sort_pairs_by_key();
  chunk_pair_.assign(nchunks + 1, 0);
  std::size_t k = 0;
  for (std::size_t c = 0; c <= nchunks; ++c) {
    while (k < np && pi_[k] < c * chunk)
      ++k;
    chunk_pair_[c] = static_cast<std::uint32_t>(c == nchunks ? np : k);
  }
  if (split_) {  // a checkpoint's split must lie within each chunk's pairs (load_checkpoint)
    for (std::size_t c = 0; c < nchunks; ++c) {
      if (chunk_split_[c] < chunk_pair_[c] || chunk_split_[c] > chunk_pair_[c + 1]) {
        throw InputError(
            fmt::format("checkpoint chunk_split[{}] = {} lies outside the chunk's "
                        "pairs [{}, {}]",
                        c, chunk_split_[c], chunk_pair_[c], chunk_pair_[c + 1]));
      }
    }
  }
  // Split each chunk's pairs (in (i, j) order here): those whose history is in use (in contact
  // at the last force evaluation: a fresh history means not in contact) first, then the rest,
  // each part keeping its order. The histories change between builds, so checkpoints keep the
  // split (split_ on load).
  if (!split_) chunk_split_.assign(chunk_pair_.begin(), chunk_pair_.end() - 1);
  const auto held = [this](std::uint32_t q) {  // pair q's history in use
    return in_use(ph_.tsx[q], ph_.tsy[q], ph_.tsz[q], ph_.rsx[q], ph_.rsy[q], ph_.rsz[q],
                  ph_.tstick[q], ph_.rstick[q]);
  };
  const bool splitting = !split_ && np > 0;
  bool live_set = false;  // the live flags set with the split
  if (splitting && src) {
    // A build: per chunk, each new pair's history gathered once from the current histories (or
    // fresh) into a scratch block while counting those in use, then the pairs in use and the
    // rest written to their places in the split order, with their live flags.
    auto &ni = build_scratch_.ni, &nj = build_scratch_.nj;
    grow(ni, np), grow(nj, np), grow(pair_live_, np);
    const auto hist = ph_.arrays(), spare = ph_spare_.arrays();
    constexpr std::size_t kH = 8;  // the history arrays (PairHistories::arrays order)
    if (hist.size() != kH || spare.size() != kH)
      throw std::logic_error("build_force_plan: PairHistories changed; update the gather");
    std::array<const double*, kH> from{};
    std::array<double*, kH> to{};
    std::array<double, kH> fresh{};
    {
      PairHistories fresh_one;
      fresh_one.assign_fresh(1);
      const auto fa = fresh_one.arrays();
      for (std::size_t a = 0; a < kH; ++a) {
        grow(*spare[a], np);
        from[a] = hist[a]->data(), to[a] = spare[a]->data(), fresh[a] = (*fa[a])[0];
      }
    }
    const auto snc = static_cast<std::ptrdiff_t>(nchunks);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
      const auto c = static_cast<std::size_t>(cc);
      const std::uint32_t lo = chunk_pair_[c], hi = chunk_pair_[c + 1];
      static thread_local std::vector<double> tmp;
      static thread_local std::vector<std::uint8_t> used;
      tmp.resize(kH * (hi - lo)), used.resize(hi - lo);
      std::uint32_t count = 0;
      for (std::uint32_t q = lo; q < hi; ++q) {
        const std::uint32_t o = (*src)[q];
        double* t = tmp.data() + kH * (q - lo);
        for (std::size_t a = 0; a < kH; ++a)
          t[a] = o == kFresh ? fresh[a] : from[a][o];
        // (arrays order: tsx, tsy, tsz, rsx, rsy, rsz, tstick, rstick)
        const bool u = in_use(t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7]);
        used[q - lo] = u;
        count += u;
      }
      chunk_split_[c] = lo + count;
      std::uint32_t wd = lo, ws = lo + count;
      for (std::uint32_t q = lo; q < hi; ++q) {
        const bool u = used[q - lo] != 0;
        const std::uint32_t d = u ? wd++ : ws++;
        ni[d] = pi_[q], nj[d] = pj_[q];
        const double* t = tmp.data() + kH * (q - lo);
        for (std::size_t a = 0; a < kH; ++a)
          to[a][d] = t[a];
        pair_live_[d] = u || negative_zero(t[0], t[1], t[2], t[3], t[4], t[5]);  // (see below)
      }
    }
    std::swap(pi_, ni), std::swap(pj_, nj), std::swap(ph_, ph_spare_);
    live_set = true;
  } else if (splitting) {
    std::vector<std::uint32_t> ord(np);
    const auto snc = static_cast<std::ptrdiff_t>(nchunks);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
      const auto c = static_cast<std::size_t>(cc);
      const std::uint32_t lo = chunk_pair_[c], hi = chunk_pair_[c + 1];
      std::uint32_t w = lo;
      for (std::uint32_t q = lo; q < hi; ++q)
        if (held(q)) ord[w++] = q;
      chunk_split_[c] = w;
      for (std::uint32_t q = lo; q < hi; ++q)
        if (!held(q)) ord[w++] = q;
    }
    permute_pairs(ord);
  } else if (src) {  // no pairs
    for (auto* v : ph_.arrays())
      v->clear();
  }
  split_ = true, split_chunk_ = chunk;
  // Live flags (set with the split at a build): 1 in the dense parts; in the sparse parts read
  // off the histories (all fresh when just split, by the split's criterion, but a checkpoint's
  // split may hold some in use), where a spring holding −0 (a re-sort's sign change of a zero
  // spring) counts as in use, so the lanes reset it to +0 as they always did.
  if (!live_set) {
    pair_live_.resize(np);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t cc = 0; cc < static_cast<std::ptrdiff_t>(nchunks); ++cc) {
      const auto c = static_cast<std::size_t>(cc);
      for (std::uint32_t q = chunk_pair_[c]; q < chunk_pair_[c + 1]; ++q)
        pair_live_[q] =
            q < chunk_split_[c] || (!splitting && held(q)) ||
            negative_zero(ph_.tsx[q], ph_.tsy[q], ph_.tsz[q], ph_.rsx[q], ph_.rsy[q], ph_.rsz[q]);
    }
  }
  plan_targets();
}

void Simulation::plan_targets() {
  const std::size_t n = p_.size(), np = pi_.size(), chunk = chunk_;
  const std::size_t nchunks = chunk_pair_.size() - 1;
  dense_pairs_ = 0;
  for (std::size_t c = 0; c < nchunks; ++c)
    dense_pairs_ += chunk_split_[c] - chunk_pair_[c];
  // A crossing pair's slot is its place among partner j's slots, so the partner reads its slots
  // contiguously (in pair order). Pairs are sorted by i and j > i, so pair q of chunk c crosses
  // when j is at or beyond the chunk's end (no division).
  grow(pair_target_, np);
  std::copy(pj_.begin(), pj_.end(), pair_target_.begin());
  grow(pair_sqrt_m_, np);
  batch::pair_sqrt_masses(pi_.data(), pj_.data(), np, p_.mass.data(), pair_sqrt_m_.data());
  cross_start_.assign(n + 1, 0);
  const auto crossing = [&](auto&& f) {
    for (std::size_t c = 0; c < nchunks; ++c) {
      const std::size_t end = (c + 1) * chunk;
      for (std::size_t q = chunk_pair_[c]; q < chunk_pair_[c + 1]; ++q)
        if (pj_[q] >= end) f(q);
    }
  };
  crossing([&](std::size_t q) { ++cross_start_[pj_[q] + 1]; });
  // How far ahead of partner i the pair phase prefetches: the largest j − i, and some lead, at
  // most 4096 particles (about 400 kB of records: a list not sorted by cell, or a few far
  // partners, must not prefetch the whole bed at once).
  std::uint32_t span = 0;
  for (std::size_t q = 0; q < np; ++q)
    span = std::max(span, pj_[q] - pi_[q]);
  prefetch_ahead_ = std::min<std::size_t>(span + 64, 4096);
  for (std::size_t i = 0; i < n; ++i)
    cross_start_[i + 1] += cross_start_[i];
  const std::uint32_t slots = cross_start_[n];
  auto& fill = build_scratch_.fill;
  fill.assign(cross_start_.begin(), cross_start_.end() - 1);
  crossing(
      [&](std::size_t q) { pair_target_[q] = static_cast<std::uint32_t>(n) + fill[pj_[q]]++; });
  grow(acc_, n + slots + 1);  // (every record and slot is written before it is read; the last
                              // one is the zero record the slots' shares are taken from)
}

void Simulation::resplit() {
  // Per chunk: the dense part merged with the sparse pairs in contact (both in (i, j) order),
  // then the other sparse pairs in their order. Their live flags: 1 in the dense part (as a
  // build sets them); the sparse pairs left were not in contact, so their flags stay 0.
  const std::size_t np = pi_.size(), nchunks = chunk_pair_.size() - 1;
  auto& ord = build_scratch_.ord;
  grow(ord, np);
  const std::uint8_t* live = pair_live_.data();
  const auto snc = static_cast<std::ptrdiff_t>(nchunks);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
    const auto c = static_cast<std::size_t>(cc);
    std::uint32_t a = chunk_pair_[c], b = chunk_split_[c], w = chunk_pair_[c];
    const std::uint32_t a_end = chunk_split_[c], b_end = chunk_pair_[c + 1];
    for (;;) {
      while (b < b_end && live[b] == 0)
        ++b;
      if (a < a_end && (b == b_end || pair_key(a) < pair_key(b))) {
        ord[w++] = a++;
      } else if (b < b_end) {
        ord[w++] = b++;
      } else {
        break;
      }
    }
    chunk_split_[c] = w;
    for (std::uint32_t q = a_end; q < b_end; ++q)
      if (live[q] == 0) ord[w++] = q;
  }
  permute_pairs(ord);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
    const auto c = static_cast<std::size_t>(cc);
    std::fill(pair_live_.begin() + chunk_pair_[c], pair_live_.begin() + chunk_split_[c], 1);
    std::fill(pair_live_.begin() + chunk_split_[c], pair_live_.begin() + chunk_pair_[c + 1], 0);
  }
  plan_targets();
  ++resplits_;
}

void Simulation::permute_pairs(const std::vector<std::uint32_t>& ord) {
  // Into the spare buffers (their capacity kept between builds), then swapped in.
  const std::size_t np = pi_.size();
  const auto snp = static_cast<std::ptrdiff_t>(np);
  const auto into = [&](auto& v, auto& spare) {
    spare.resize(np);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t q = 0; q < snp; ++q)
      spare[static_cast<std::size_t>(q)] = v[ord[static_cast<std::size_t>(q)]];
    v.swap(spare);
  };
  into(pi_, build_scratch_.ni), into(pj_, build_scratch_.nj);
  const auto hist = ph_.arrays(), spare = ph_spare_.arrays();
  for (std::size_t a = 0; a < hist.size(); ++a)
    into(*hist[a], *spare[a]);
}

std::vector<std::uint32_t> Simulation::key_order() const {
  std::vector<std::uint32_t> ord;
  key_order(ord);
  return ord;
}

void Simulation::key_order(std::vector<std::uint32_t>& ord) const {
  const std::size_t np = pi_.size();
  grow(ord, np);
  if (!split_) {  // the list is in (i, j) order
    for (std::size_t k = 0; k < np; ++k)
      ord[k] = static_cast<std::uint32_t>(k);
    return;
  }
  const auto snc = static_cast<std::ptrdiff_t>(chunk_pair_.size()) - 1;
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
    const auto c = static_cast<std::size_t>(cc);
    // Merge of the chunk's two parts, each in (i, j) order.
    std::uint32_t a = chunk_pair_[c], b = chunk_split_[c], w = chunk_pair_[c];
    const std::uint32_t a_end = chunk_split_[c], b_end = chunk_pair_[c + 1];
    while (a < a_end && b < b_end)
      ord[w++] = pair_key(a) < pair_key(b) ? a++ : b++;
    while (a < a_end)
      ord[w++] = a++;
    while (b < b_end)
      ord[w++] = b++;
  }
}

void Simulation::restore_key_order() {
  if (!split_) return;
  const auto ord = key_order();
  permute(pi_, ord), permute(pj_, ord);
  for (auto* v : ph_.arrays())
    permute(*v, ord);
  split_ = false;
}

bool Simulation::remove_wall(const std::string& name) {
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    if (walls_[w].name == name) {
      walls_.erase(walls_.begin() + static_cast<std::ptrdiff_t>(w));
      wall_history_.erase(wall_history_.begin() + static_cast<std::ptrdiff_t>(w));
      refresh_touch();
      return true;
    }
  }
  return false;
}

std::size_t Simulation::remove_particles(const std::vector<std::uint8_t>& keep) {
  const std::size_t n = p_.size();
  if (keep.size() != n)
    throw ConfigError("remove_particles: mask size differs from particle count");
  std::vector<std::uint32_t> new_index(n, UINT32_MAX);
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (keep[i]) new_index[i] = static_cast<std::uint32_t>(m++);
  if (m == n) return 0;
  if (m == 0) throw AnalysisError("every particle has left the domain");
  restore_key_order();
  auto squeeze = [&](auto& v) {
    if (v.size() != n) return;
    std::size_t k = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (keep[i]) v[k++] = v[i];
    v.resize(m);
  };
  p_.compact(keep);
  for (auto& h : wall_history_)
    squeeze(h);
  squeeze(roller_history_), squeeze(roller_f_), squeeze(roller_t_), squeeze(blade_history_);
  squeeze(touch_);
  squeeze(x0_), squeeze(y0_), squeeze(z0_), squeeze(half_skin_);
  // The index map is monotonic, so the (i, j) order of the pair list is preserved.
  std::size_t k = 0;
  const auto arrays = ph_.arrays();
  for (std::size_t q = 0; q < pi_.size(); ++q) {
    if (!keep[pi_[q]] || !keep[pj_[q]]) continue;
    pi_[k] = new_index[pi_[q]], pj_[k] = new_index[pj_[q]];
    for (auto* v : arrays)
      (*v)[k] = (*v)[q];
    ++k;
  }
  pi_.resize(k), pj_.resize(k);
  for (auto* v : arrays)
    v->resize(k);
  build_force_plan();
  return n - m;
}

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Items of a parallel loop shared out with stealing: thread t starts with its own range and
/// takes items from its front; when it has none left it takes the last item of the thread with
/// the most left. Cost models are approximate, and a core of a shared machine can run slower than
/// the other for a while (measured: one thread's pair phase 40 % longer than the other's, in turn).
/// Only for items whose results do not depend on the thread that runs them. Written here: OpenMP's
/// schedules split either statically or in arrival order, not a static split that rebalances.
class Stealing {
 public:
  /// For `items` items (indices packed in 32 bits) and up to `threads` threads.
  Stealing(std::size_t threads, std::size_t items)
      : r_(std::make_unique<Slot[]>(threads)), n_(threads) {
    if (items > kLow) throw std::length_error("Stealing: more than 2^32 - 1 items");
  }
  /// Called by every thread of the team: thread t's own items [lo, hi) (hi ≤ items), then a
  /// barrier (no thread takes from a range not yet set).
  void start(int t, std::size_t lo, std::size_t hi) {
    r_[static_cast<std::size_t>(t)].v.store(lo << 32 | hi, std::memory_order_relaxed);
#pragma omp barrier
  }
  /// start() with an even split of `items` (thread t's share of a team of nt).
  void start_even(int t, int nt, std::size_t items) {
    const auto ut = static_cast<std::size_t>(t), unt = static_cast<std::size_t>(nt);
    start(t, items * ut / unt, items * (ut + 1) / unt);
  }
  /// The next item for thread t of a team of nt, or −1 when none is left. (Out of line: inlined
  /// into the pair phase it made the phase about 5 % slower on one thread.)
  [[gnu::noinline]] std::ptrdiff_t next(int t, int nt) {
    auto& own = r_[static_cast<std::size_t>(t)].v;
    for (std::uint64_t r = own.load(std::memory_order_relaxed);;) {
      const std::uint64_t lo = r >> 32, hi = r & kLow;
      if (lo >= hi) break;
      if (own.compare_exchange_weak(r, (lo + 1) << 32 | hi, std::memory_order_relaxed))
        return static_cast<std::ptrdiff_t>(lo);
    }
    for (;;) {
      std::size_t victim = n_;
      std::uint64_t most = 0;
      for (std::size_t u = 0; u < static_cast<std::size_t>(nt) && u < n_; ++u) {
        const std::uint64_t r = r_[u].v.load(std::memory_order_relaxed);
        const std::uint64_t lo = r >> 32, hi = r & kLow;
        if (hi > lo && hi - lo > most) victim = u, most = hi - lo;
      }
      if (victim == n_) return -1;
      auto& other = r_[victim].v;
      std::uint64_t r = other.load(std::memory_order_relaxed);
      const std::uint64_t lo = r >> 32, hi = r & kLow;
      if (lo < hi && other.compare_exchange_weak(r, lo << 32 | (hi - 1), std::memory_order_relaxed))
        return static_cast<std::ptrdiff_t>(hi - 1);
    }
  }

 private:
  static constexpr std::uint64_t kLow = 0xffffffffu;
  struct alignas(64) Slot {  // one cache line per thread
    std::atomic<std::uint64_t> v{0};
  };
  std::unique_ptr<Slot[]> r_;
  std::size_t n_;
};
}  // namespace

bool Simulation::uses_records() const {
  return set_.vectorised_pairs && batch::supports(lc_) && batch::best_isa() != batch::Isa::baseline;
}

void Simulation::refresh_records() {
  const std::size_t n = p_.size();
  double* pos4 = batch::aligned_records(records_, n);
  const batch::ParticleArrays pa{p_.x.data(),  p_.y.data(),      p_.z.data(),    p_.vx.data(),
                                 p_.vy.data(), p_.vz.data(),     p_.wx.data(),   p_.wy.data(),
                                 p_.wz.data(), p_.radius.data(), p_.mass.data(), 0.0};
  batch::write_records(pa, 0, n, pos4, pos4 + batch::mot8_offset(n));
  records_valid_ = true;
}

void Simulation::compute_forces() {
  forces(0);
}

batch::KickArrays Simulation::kick_arrays(bool drift) {
  const std::size_t n = p_.size();
  double* pos4 = drift && uses_records() ? batch::aligned_records(records_, n) : nullptr;
  return {p_.x.data(),
          p_.y.data(),
          p_.z.data(),
          p_.vx.data(),
          p_.vy.data(),
          p_.vz.data(),
          p_.wx.data(),
          p_.wy.data(),
          p_.wz.data(),
          p_.fx.data(),
          p_.fy.data(),
          p_.fz.data(),
          p_.tx.data(),
          p_.ty.data(),
          p_.tz.data(),
          p_.mass.data(),
          p_.inertia.data(),
          p_.radius.data(),
          x0_.data(),
          y0_.data(),
          z0_.data(),
          half_skin_.data(),
          dom_.period_y_m,
          pos4,
          pos4 ? pos4 + batch::mot8_offset(n) : nullptr};
}

void Simulation::forces(int kicks) {
  // The drift's records hold unless a re-sort renumbers the particles in the build below (the
  // flag is cleared first, so an exception leaves no stale records behind).
  const bool drift_records = std::exchange(records_valid_, false);
  const std::size_t resorts = resorts_;
  auto t0 = Clock::now();
  if (skin_exceeded(std::exchange(drift_excess_, std::nullopt))) build_neighbours();
  times_.neighbours += since(t0);
  t0 = Clock::now();
  const std::size_t n = p_.size();
  const auto np = static_cast<std::ptrdiff_t>(pi_.size());
  const auto nchunks = static_cast<std::ptrdiff_t>(chunk_pair_.size()) - 1;
  const std::size_t chunk = chunk_;
  const double lim = set_.overlap_limit_fraction, lim_min = lim * r_min_;
  std::ptrdiff_t bad = np;  // guard: first pair overlapping beyond the limit, for any thread count
  std::size_t sparse_contacts = 0;  // pairs of the sparse parts found in contact
  // Pair sums go to one record per particle (force and torque together: a partner's update
  // touches one or two lines, not six) or per slot; the particle loop below moves them into the
  // arrays.
  const std::size_t slots = cross_start_.empty() ? 0 : cross_start_.back();
  if (acc_.size() != n + slots + 1) acc_.assign(n + slots + 1, {});
  Acc* acc = acc_.data();
  const auto zero_rec = static_cast<std::uint32_t>(n + slots);  // never written but here
  acc[zero_rec] = {};
  const bool use_batch = set_.vectorised_pairs && batch::supports(lc_);
  const batch::PairArrays pr{pi_.data(),        pj_.data(),        ph_.tsx.data(),
                             ph_.tsy.data(),    ph_.tsz.data(),    ph_.rsx.data(),
                             ph_.rsy.data(),    ph_.rsz.data(),    ph_.tstick.data(),
                             ph_.rstick.data(), pair_live_.data(), pair_sqrt_m_.data()};
  // The scalar kernel on a block (laws the lanes lack, and vectorised_pairs = false).
  const auto scalar_pairs = [&](std::uint32_t k0, int nb, batch::BlockOut& o) {
    for (int q = 0; q < nb; ++q) {
      const std::uint32_t k = k0 + static_cast<std::uint32_t>(q);
      const std::size_t i = pi_[k], j = pj_[k];
      const Vec3 d = separation(i, j);
      const double dist = norm(d);
      const double gap = dist - p_.radius[i] - p_.radius[j];
      o.gap[q] = gap;
      pair_live_[k] = gap < 0.0;
      if (gap >= lc_.range || !(dist > 0)) {
        ph_.set(k, {});
        o.kind[q] = 0.0;
        o.fx[q] = o.fy[q] = o.fz[q] = 0.0;
        o.tix[q] = o.tiy[q] = o.tiz[q] = o.tjx[q] = o.tjy[q] = o.tjz[q] = 0.0;
        continue;
      }
      ContactHistory h = ph_.get(k);
      const ContactGeometry g{d * (1.0 / dist),
                              gap,
                              p_.radius[i],
                              p_.radius[j],
                              p_.mass[i] * p_.mass[j] / (p_.mass[i] + p_.mass[j]),
                              false};
      const ContactKinematics kin{p_.velocity(i), p_.omega(i), p_.velocity(j), p_.omega(j)};
      const auto cc = kernel::contact(g, kin, h, dt_, lc_);
      ph_.set(k, h);
      o.kind[q] = gap < 0.0 ? 2.0 : 1.0;
      o.fx[q] = cc.force_i.x, o.fy[q] = cc.force_i.y, o.fz[q] = cc.force_i.z;
      o.tix[q] = cc.torque_i.x, o.tiy[q] = cc.torque_i.y, o.tiz[q] = cc.torque_i.z;
      o.tjx[q] = cc.torque_j.x, o.tjy[q] = cc.torque_j.y, o.tjz[q] = cc.torque_j.z;
    }
  };
  // The lanes read the records on AVX2 and AVX-512 (the same values as the arrays).
  const bool records = uses_records();
  records_valid_ = drift_records && resorts == resorts_;
  if (records && !records_valid_) refresh_records();
  double* const pos4 = records ? batch::aligned_records(records_, n) : nullptr;
  const double* const mot8 = records ? pos4 + batch::mot8_offset(n) : nullptr;
  const batch::ParticleArrays pa{
      p_.x.data(),    p_.y.data(),     p_.z.data(),  p_.vx.data(), p_.vy.data(),
      p_.vz.data(),   p_.wx.data(),    p_.wy.data(), p_.wz.data(), p_.radius.data(),
      p_.mass.data(), dom_.period_y_m, pos4,         mot8};
  records_valid_ = false;  // the next kick changes the velocities
  const std::array<double*, 8> hist_p{ph_.tsx.data(),    ph_.tsy.data(),   ph_.tsz.data(),
                                      ph_.rsx.data(),    ph_.rsy.data(),   ph_.rsz.data(),
                                      ph_.tstick.data(), ph_.rstick.data()};
  // Pairs, chunk by chunk: gravity first, then the chunk's pairs in order; a pair inside the
  // chunk adds to both partners, one crossing chunks writes partner j's share to its slot. Each
  // thread starts with a run of consecutive chunks of about equal cost (a pair in the dense part
  // costs about 1.7 sparse ones; measured with bench_pair_kernel; spreading runs crowd the
  // contacts into part of the bed) and takes chunks of the others when it is done (Stealing).
  // Chunks are independent (the class comment): which thread runs one does not change the
  // results.
  Stealing chunks(static_cast<std::size_t>(omp_get_max_threads()),
                  static_cast<std::size_t>(nchunks));
#pragma omp parallel reduction(min : bad) reduction(+ : sparse_contacts)
  {
    const int nt = omp_get_num_threads(), t = omp_get_thread_num();
    const auto cost = [&](std::ptrdiff_t c) {
      const auto uc = static_cast<std::size_t>(c);
      return 1.7 * (chunk_split_[uc] - chunk_pair_[uc]) + (chunk_pair_[uc + 1] - chunk_split_[uc]) +
             0.2 * static_cast<double>(chunk);
    };
    double total = 0.0;
    for (std::ptrdiff_t c = 0; c < nchunks; ++c)
      total += cost(c);
    // Thread t: the chunks whose cost midpoint falls in [t, t + 1)·total/nt.
    std::ptrdiff_t c_lo = nchunks, c_hi = nchunks;
    double before = 0.0;
    for (std::ptrdiff_t c = 0; c < nchunks; ++c) {
      const double mid = (before + 0.5 * cost(c)) * nt;
      before += cost(c);
      const int owner = std::min(nt - 1, static_cast<int>(mid / total));
      if (owner == t && c_lo == nchunks) c_lo = c;
      if (owner > t && c_hi == nchunks) c_hi = c;
    }
    if (c_lo == nchunks) c_hi = nchunks;
    chunks.start(t, static_cast<std::size_t>(c_lo), static_cast<std::size_t>(c_hi));
    std::size_t pf_next = 0;  // next record to prefetch
    for (std::ptrdiff_t c = chunks.next(t, nt), prev = -2; c >= 0;
         prev = c, c = chunks.next(t, nt)) {
      if (c != prev + 1) pf_next = static_cast<std::size_t>(c) * chunk;
      const std::size_t lo = static_cast<std::size_t>(c) * chunk, hi = std::min(n, lo + chunk);
      for (std::size_t i = lo; i < hi; ++i) {
        const double m = p_.mass[i];
        store_acc(&acc[i], _mm_set_pd(m * dom_.gravity.y, m * dom_.gravity.x),
                  _mm_set_pd(0.0, m * dom_.gravity.z), _mm_setzero_pd());
      }
      // Blocks of pairs evaluated in SIMD lanes (or by the scalar kernel for a law the lanes
      // lack), then added in pair order.
      const std::uint32_t ksplit = chunk_split_[static_cast<std::size_t>(c)];
      const std::uint32_t kend = chunk_pair_[static_cast<std::size_t>(c) + 1];
      // The chunk's pairs in contact at the last build (dense lanes), then the rest; blocks do not
      // straddle the two parts.
      for (std::uint32_t k0 = chunk_pair_[static_cast<std::size_t>(c)]; k0 < kend;) {
        const bool dense = k0 < ksplit;
        const int nb =
            static_cast<int>(std::min<std::uint32_t>(batch::kBlock, (dense ? ksplit : kend) - k0));
        static thread_local batch::BlockOut o;  // one block's results per thread (L1-sized)
        // The records of the particles ahead of the block's first i (the leading edge of the
        // partners j: their first reads in the step) on their way into the cache.
        if (pos4 != nullptr) {
          const std::size_t want = std::min<std::size_t>(n, pi_[k0] + prefetch_ahead_);
          for (; pf_next < want; pf_next += 2) {  // (two records of pos4 per line)
            __builtin_prefetch(pos4 + 4 * pf_next);
            __builtin_prefetch(mot8 + 8 * pf_next);
            if (pf_next + 1 < n) __builtin_prefetch(mot8 + 8 * (pf_next + 1));
          }
        }
        // The dense part's histories two blocks ahead (with the records and the sums, more
        // streams than the hardware prefetcher follows; the sparse part's are rarely read).
        if (const std::uint32_t kp = k0 + 2 * static_cast<std::uint32_t>(batch::kBlock);
            kp < ksplit) {
          for (std::uint32_t a = 0; a < static_cast<std::uint32_t>(batch::kBlock) && kp + a < kend;
               a += 8) {
            for (double* hv : hist_p)
              __builtin_prefetch(hv + kp + a, 1);
          }
        }
        if (use_batch) {
          batch::pairs(pr, k0, nb, dt_, pa, lc_, o, batch::best_isa(), dense);
        } else {
          scalar_pairs(k0, nb, o);
        }
        if (!dense) {
          for (int q = 0; q < nb; ++q)
            sparse_contacts += o.kind[q] == 2.0;
        }
        // In pair order, without a branch: partner i's record (no pair of its run writes it as
        // partner j, as j > i), then partner j's record or slot. A far pair's results are zeros.
        // A slot takes one pair's share: it is written from a zero record instead of read (the
        // same 0 − f; the loop does not wait for its line, last touched in the previous walls
        // phase, to arrive; the zero record is picked by a mask, not a branch: near a chunk's end
        // slots and records alternate unpredictably). Records are read and written as the same
        // three pairs of doubles (load_acc, store_acc), so a read of a record just written gets
        // the stored values forwarded (a read spanning two writes waits for them to reach the
        // cache); the additions are those of the fields, one by one: −f is added as
        // x + (−f) = x − f.
        const std::uint32_t* __restrict pik = pi_.data() + k0;
        const std::uint32_t* __restrict ptk = pair_target_.data() + k0;
        const auto n32 = static_cast<std::uint32_t>(n);
        const __m128d neg_lo = _mm_set_pd(0.0, -0.0);  // flips the sign of the low double
        for (int q = 0; q < nb; ++q) {
          // Guard: the smallest radius first (overlaps are tiny; the radii are read only when
          // this conservative test fails).
          if (-o.gap[q] > lim_min) {
            const std::uint32_t k = k0 + static_cast<std::uint32_t>(q);
            if (-o.gap[q] > lim * std::min(p_.radius[pi_[k]], p_.radius[pj_[k]]))
              bad = std::min(bad, static_cast<std::ptrdiff_t>(k));
          }
          const __m128d f01 = _mm_set_pd(o.fy[q], o.fx[q]);
          const __m128d f2 = _mm_set_sd(o.fz[q]);
          Acc* ai = &acc[pik[q]];
          __m128d a0, a1, a2;
          load_acc(ai, a0, a1, a2);
          store_acc(ai, _mm_add_pd(a0, f01),
                    _mm_add_pd(a1, _mm_unpacklo_pd(f2, _mm_set_sd(o.tix[q]))),
                    _mm_add_pd(a2, _mm_set_pd(o.tiz[q], o.tiy[q])));
          const std::uint32_t tj = ptk[q];
          const std::uint32_t own = 0u - static_cast<std::uint32_t>(tj < n32);  // all ones: j
          load_acc(&acc[(tj & own) | (zero_rec & ~own)], a0, a1, a2);
          store_acc(&acc[tj], _mm_sub_pd(a0, f01),
                    _mm_add_pd(a1, _mm_unpacklo_pd(_mm_xor_pd(f2, neg_lo), _mm_set_sd(o.tjx[q]))),
                    _mm_add_pd(a2, _mm_set_pd(o.tjz[q], o.tjy[q])));
        }
        k0 += static_cast<std::uint32_t>(nb);
      }
    }
  }
  first_bad_pair_ = static_cast<std::size_t>(bad);
  times_.pairs += since(t0);
  t0 = Clock::now();
  // The kicks after the forces (run()): the second half kick of a step, and within a run the next
  // step's first half kick and drift, block by block once the block's forces are complete (its
  // force arrays are still in the cache). None when a pair overlaps beyond the limit (the step
  // stops with the positions of its forces).
  if (first_bad_pair_ < pi_.size()) kicks = 0;
  const bool drift = kicks == 2;
  const bool track = drift && x0_.size() == n && half_skin_.size() == n;
  const batch::KickArrays ka = kick_arrays(drift);
  const double half_dt = 0.5 * dt_;
  double excess = -1e300;
  std::vector<double> kick_s(static_cast<std::size_t>(omp_get_max_threads()), 0.0);  // per thread
  int team = 1;  // the threads that ran the phase
  const auto nn = static_cast<std::ptrdiff_t>(n);
  // Beyond this distance from the roller axis no particle reaches its surface (the facets lie
  // inside the circle).
  const Vec3 roller_c = roller_ ? roller_->centre(force_time_) : Vec3{};
  const double roller_reach = roller_ ? roller_->radius_m + r_max_ + lc_.range : 0.0;
  const double roller_reach2 = roller_reach * roller_reach;
  // The roller's facet nodes once for the step (not per particle).
  const std::optional<RollerPose> roller_pose =
      roller_ ? std::optional<RollerPose>(std::in_place, *roller_, force_time_) : std::nullopt;
  std::ptrdiff_t nonfinite = nn;  // guard: first particle with a non-finite position, force or ω
  // Guard: per thread, the first particle overlapping a wall beyond the limit, with its deepest
  // such overlap as found (the kicks that follow move it).
  std::vector<WallOverlap> wall_bad(static_cast<std::size_t>(omp_get_max_threads()),
                                    WallOverlap{n, 0.0, WallOverlap::none, 0});
  // A centre inside the roller's inscribed circle has no facet contact (it is past the surface).
  const double roller_inside = roller_pose ? roller_pose->radius - roller_pose->sag : 0.0;
  const double roller_inside2 = roller_inside > 0 ? roller_inside * roller_inside : -1.0;
  // The walls' planes and the arrays in locals: the force stores could otherwise alias them, and
  // every wall test would reload them.
  const std::size_t nw = walls_.size();
  std::array<double, 6 * kMaxWalls> plane{};  // point, normal per wall
  for (std::size_t w = 0; w < nw; ++w) {
    const auto& wl = walls_[w];
    plane[6 * w] = wl.point.x, plane[6 * w + 1] = wl.point.y, plane[6 * w + 2] = wl.point.z;
    plane[6 * w + 3] = wl.normal.x, plane[6 * w + 4] = wl.normal.y;
    plane[6 * w + 5] = wl.normal.z;
  }
  const double range = lc_.range;
  const double* __restrict px = p_.x.data(), * __restrict py = p_.y.data();
  const double* __restrict pz = p_.z.data(), * __restrict prad = p_.radius.data();
  double* __restrict pfx = p_.fx.data(), * __restrict pfy = p_.fy.data();
  double* __restrict pfz = p_.fz.data(), * __restrict ptx = p_.tx.data();
  double* __restrict pty = p_.ty.data(), * __restrict ptz = p_.tz.data();
  const double* __restrict pwx = p_.wx.data(), * __restrict pwy = p_.wy.data();
  const double* __restrict pwz = p_.wz.data();
  std::uint32_t* __restrict touches = touch_.data();
  // Walls: the particle is partner i, the wall partner j with R_j = 0, m* = m_i. The particles
  // in blocks of kWallBlock (shared out with Stealing), each block in order: its pair sums into
  // the force arrays, the wall contacts of its particles near a wall into the thread's list
  // (planes in order, then the roller's, then the blade's), then the list in blocks of lanes (or
  // the scalar kernel), each contact added to its particle in list order: the additions of the
  // per-particle sum, whatever the thread count.
  const bool wall_lanes = set_.vectorised_pairs && batch::supports(lc_);
  const Vec3 c0 = roller_c;
  wall_entries_.resize(static_cast<std::size_t>(omp_get_max_threads()));
  constexpr std::size_t kWallBlock = 512;
  const auto nblk = static_cast<std::ptrdiff_t>((n + kWallBlock - 1) / kWallBlock);
  roller_touch_.resize(static_cast<std::size_t>(nblk));
  // dot(x − point, normal) − R for plane w, as the kernel's geometry; within the roller's reach.
  const auto plane_gap = [&plane](std::size_t w, double x, double y, double z, double r) {
    const double* pl = &plane[6 * w];
    return ((x - pl[0]) * pl[3] + (y - pl[1]) * pl[4] + (z - pl[2]) * pl[5]) - r;
  };
  // The guard's test of a particle's position, force and angular velocity (as the scan's).
  const auto finite_motion = [=](std::size_t i) {
    return std::isfinite(px[i] + py[i] + pz[i] + pfx[i] + pfy[i] + pfz[i] +
                         (pwx[i] + pwy[i] + pwz[i]));
  };
  const auto roller_d2 = [&](double x, double z) {
    const double rdx = x - roller_c.x, rdz = z - roller_c.z;
    return rdx * rdx + rdz * rdz;
  };
  const batch::WallScan scan{px,
                             py,
                             pz,
                             prad,
                             pfx,
                             pfy,
                             pfz,
                             pwx,
                             pwy,
                             pwz,
                             touches,
                             plane.data(),
                             static_cast<int>(nw),
                             range,
                             roller_.has_value(),
                             blade_.has_value(),
                             roller_c.x,
                             roller_c.z,
                             roller_reach2};
  Stealing wall_blocks(static_cast<std::size_t>(omp_get_max_threads()),
                       static_cast<std::size_t>(nblk));
#pragma omp parallel reduction(min : nonfinite) reduction(max : excess)
  {
    const int nth = omp_get_num_threads(), th = omp_get_thread_num();
    WallOverlap& bad_wall = wall_bad[static_cast<std::size_t>(th)];
    const auto note = [&bad_wall](std::size_t i, double overlap, WallOverlap::Kind kind, int w) {
      if (i < bad_wall.i || (i == bad_wall.i && overlap > bad_wall.overlap))
        bad_wall = {i, overlap, kind, w};
    };
    if (th == 0) team = nth;
    auto& list = wall_entries_[static_cast<std::size_t>(th)].v;
    static thread_local batch::WallBlock wb;
    wall_blocks.start_even(th, nth, static_cast<std::size_t>(nblk));
    for (std::ptrdiff_t blk; (blk = wall_blocks.next(th, nth)) >= 0;) {
      list.clear();
      auto& roller_touch = roller_touch_[static_cast<std::size_t>(blk)];
      roller_touch.clear();
      const std::size_t b_lo = static_cast<std::size_t>(blk) * kWallBlock;
      const std::size_t b_hi = std::min(n, b_lo + kWallBlock);
      // Every particle's pair sums into the force arrays, and the candidates: the particles near
      // a wall or with a wall history that may be in use (most have neither).
      for (std::size_t i = b_lo; i < b_hi; ++i) {
        Vec3 f{acc[i].fx, acc[i].fy, acc[i].fz}, t{acc[i].tx, acc[i].ty, acc[i].tz};
        for (std::uint32_t e = cross_start_[i]; e < cross_start_[i + 1]; ++e) {
          const Acc& s = acc[n + e];  // −f and τ_j of a pair crossing chunks
          f.x += s.fx, f.y += s.fy, f.z += s.fz, t.x += s.tx, t.y += s.ty, t.z += s.tz;
        }
        pfx[i] = f.x, pfy[i] = f.y, pfz[i] = f.z;
        ptx[i] = t.x, pty[i] = t.y, ptz[i] = t.z;
      }
      // (In lanes; the guard for the particles without wall contacts: the others below.)
      std::array<std::uint32_t, kWallBlock> cand;
      const auto nc = static_cast<std::size_t>(
          batch::wall_candidates(scan, b_lo, b_hi, cand.data(), nonfinite));
      for (std::size_t ci = 0; ci < nc; ++ci) {
        const std::size_t i = cand[ci];
        const double xi = px[i], yi = py[i], zi = pz[i], ri = prad[i];
        const auto p32 = static_cast<std::int32_t>(i);
        const std::size_t first = list.size();
        // A history (and the roller's share) is reset only when its touch bit says it may be in
        // use.
        std::uint32_t touch = touches[i];
        for (std::size_t w = 0; w < nw; ++w) {
          const double gap = plane_gap(w, xi, yi, zi, ri);
          const std::uint32_t bit = 1u << w;
          if (gap >= range) {
            if (touch & bit) wall_history_[w][i] = {}, touch &= ~bit;
            continue;
          }
          touch |= bit;
          if (gap < -lim * ri) note(i, -gap, WallOverlap::plane, static_cast<int>(w));
          const auto& wall = walls_[w];
          // The history on its way into the cache (read and written below, after the block's
          // list: most particles are not near a wall, so the prefetchers miss these lines).
          prefetch_history(&wall_history_[w][i]);
          list.push_back(
              {p32, WallEntry::plane, &wall_history_[w][i], -wall.normal, gap, wall.velocity, {}});
        }
        if (roller_) {
          // Most particles are far from the roller: one distance test before the facet search.
          static thread_local RollerContactSet contacts;  // (not zeroed for every particle)
          contacts.n = 0;
          if (const double d2 = roller_d2(xi, zi); d2 <= roller_reach2) {
            roller_contacts(*roller_pose, p_.position(i), ri, range, contacts);
            if (d2 < roller_inside2) {
              note(i, ri + (roller_inside - std::sqrt(d2)), WallOverlap::roller_inside, 0);
            } else if (contacts.n > 0 && contacts.c[0].gap < -lim * ri) {
              note(i, -contacts.c[0].gap, WallOverlap::roller, 0);
            }
          }
          if (contacts.n == 0 && (touch & kRollerBit)) {
            roller_history_[i] = {}, roller_f_[i] = {}, roller_t_[i] = {};
            touch &= ~kRollerBit;
          }
          if (contacts.n > 0) touch |= kRollerBit;
          // The deepest contact keeps the history; the others start fresh every step.
          for (int k = 0; k < contacts.n; ++k) {
            const auto& rc = contacts.c[static_cast<std::size_t>(k)];
            list.push_back({p32, k == 0 ? WallEntry::roller_first : WallEntry::roller,
                            k == 0 ? &roller_history_[i] : nullptr, rc.n, rc.gap,
                            roller_->velocity_at(rc.point, force_time_), rc.point});
          }
        }
        if (blade_) {
          const auto bc = blade_->contact(p_.position(i), ri, force_time_);
          // (Empty: the centre is inside the blade's inner box, or not finite.)
          if (!bc && std::isfinite(xi + yi + zi)) {
            note(i, ri + blade_->edge_radius_m + blade_->depth_inside(p_.position(i), force_time_),
                 WallOverlap::blade_inside, 0);
          } else if (bc && bc->gap < -lim * ri) {
            note(i, -bc->gap, WallOverlap::blade, 0);
          }
          if (!bc || bc->gap >= range) {
            if (touch & kBladeBit) blade_history_[i] = {}, touch &= ~kBladeBit;
          } else {
            touch |= kBladeBit;
            list.push_back({p32,
                            WallEntry::blade,
                            &blade_history_[i],
                            bc->n,
                            bc->gap,
                            blade_->velocity(force_time_),
                            {}});
          }
        }
        touches[i] = touch;
        if (touch & kRollerBit) roller_touch.push_back(static_cast<std::uint32_t>(i));
        if (list.size() == first && !finite_motion(i))
          nonfinite = std::min(nonfinite, static_cast<std::ptrdiff_t>(i));
      }
      // The block's wall contacts, in blocks of lanes.
      Vec3 fr, tr;  // the current particle's roller share
      for (std::size_t k0 = 0; k0 < list.size(); k0 += batch::kBlock) {
        const int nb = static_cast<int>(std::min<std::size_t>(batch::kBlock, list.size() - k0));
        for (int q = 0; q < nb; ++q) {
          const WallEntry& e = list[k0 + static_cast<std::size_t>(q)];
          ContactHistory h = e.history ? *e.history : ContactHistory{};
          if (wall_lanes) {
            wb.i[q] = e.i;
            wb.nx[q] = e.n.x, wb.ny[q] = e.n.y, wb.nz[q] = e.n.z, wb.gap[q] = e.gap;
            wb.vx[q] = e.v.x, wb.vy[q] = e.v.y, wb.vz[q] = e.v.z;
            wb.tsx[q] = h.tangential_spring.x, wb.tsy[q] = h.tangential_spring.y;
            wb.tsz[q] = h.tangential_spring.z, wb.tst[q] = h.tangential_stick ? 1.0 : 0.0;
            wb.rsx[q] = h.rolling_spring.x, wb.rsy[q] = h.rolling_spring.y;
            wb.rsz[q] = h.rolling_spring.z, wb.rst[q] = h.rolling_stick ? 1.0 : 0.0;
          } else {
            const auto i = static_cast<std::size_t>(e.i);
            const ContactGeometry g{e.n, e.gap, p_.radius[i], 0.0, p_.mass[i], true};
            const ContactKinematics kin{p_.velocity(i), p_.omega(i), e.v, {}};
            const auto c = kernel::contact(g, kin, h, dt_, lc_);
            if (e.history) *e.history = h;
            wb.fx[q] = c.force_i.x, wb.fy[q] = c.force_i.y, wb.fz[q] = c.force_i.z;
            wb.tx[q] = c.torque_i.x, wb.ty[q] = c.torque_i.y, wb.tz[q] = c.torque_i.z;
          }
        }
        if (wall_lanes) batch::walls(wb, nb, dt_, pa, lc_, batch::best_isa());
        for (int q = 0; q < nb; ++q) {
          const WallEntry& e = list[k0 + static_cast<std::size_t>(q)];
          const auto i = static_cast<std::size_t>(e.i);
          if (wall_lanes && e.history) {
            ContactHistory& h = *e.history;
            h.tangential_spring = {wb.tsx[q], wb.tsy[q], wb.tsz[q]};
            h.rolling_spring = {wb.rsx[q], wb.rsy[q], wb.rsz[q]};
            h.tangential_stick = wb.tst[q] != 0.0, h.rolling_stick = wb.rst[q] != 0.0;
          }
          const Vec3 fc{wb.fx[q], wb.fy[q], wb.fz[q]};
          pfx[i] += fc.x, pfy[i] += fc.y, pfz[i] += fc.z;
          ptx[i] += wb.tx[q], pty[i] += wb.ty[q], ptz[i] += wb.tz[q];
          if (e.kind == WallEntry::roller_first) fr = {}, tr = {};
          if (e.kind == WallEntry::roller_first || e.kind == WallEntry::roller) {
            fr -= fc;
            tr += cross(Vec3{e.point.x - c0.x, 0.0, e.point.z - c0.z}, -fc);
            roller_f_[i] = fr, roller_t_[i] = tr;
          }
          // (Non-finite is absorbing under addition: testing after each contact is testing the
          // sum.)
          if (!finite_motion(i)) nonfinite = std::min(nonfinite, static_cast<std::ptrdiff_t>(i));
        }
      }
      // The block's forces are complete: its kicks.
      if (kicks > 0) {
        const auto k0 = Clock::now();
        batch::kick(ka, b_lo, b_hi, half_dt, dt_, kicks, drift, track, excess);
        kick_s[static_cast<std::size_t>(th)] += since(k0);
      }
    }
  }
  first_nonfinite_ = static_cast<std::size_t>(nonfinite);
  bad_wall_ = WallOverlap{n, 0.0, WallOverlap::none, 0};
  for (const auto& b : wall_bad)  // (a particle's block is one thread's)
    if (b.i < bad_wall_.i) bad_wall_ = b;
  first_bad_wall_ = bad_wall_.i;
  double kick_mean = 0.0;  // the kicks' share of the phase: the threads' mean
  for (const double k : kick_s)
    kick_mean += k / team;
  // After a non-finite force the kicks went on (they run before the guard is known): the state is
  // not a step's, and neither the records nor the skin excess describe the arrays.
  const bool finite = first_nonfinite_ >= n && first_bad_wall_ >= n;
  if (track && finite) drift_excess_ = excess;
  if (ka.pos4 && finite) records_valid_ = true;
  if (roller_) {
    // The particles touching the roller, block by block: in particle order, as a scan of the
    // touch bits (after the phase only candidates have bits), but without reading them all.
    Vec3 fr, tr;  // local sums (the members would be stored on every iteration)
    for (std::ptrdiff_t blk = 0; blk < nblk; ++blk)
      for (const std::uint32_t i : roller_touch_[static_cast<std::size_t>(blk)])
        fr += roller_f_[i], tr += roller_t_[i];
    roller_force_ = fr, roller_torque_ = tr;
  }
  // Per-particle gather of pair forces + substrate + roller; the kicks to the integration.
  const double phase = since(t0);
  times_.walls += phase - kick_mean, times_.integration += kick_mean;
  forces_valid_ = kicks != 2 && finite;
  // Contacts made since the split run in the sparse lanes' slow path (after a build of a bed at
  // rest, every contact: all histories were fresh). When they are many the plan is re-split now,
  // from this evaluation's contacts: the state alone decides (not the threads), and a checkpoint
  // (between steps) stores the new split. Not after a guard stop (it names a pair by index).
  if (finite && first_bad_pair_ >= pi_.size() && set_.resplit_min_contacts != SIZE_MAX &&
      sparse_contacts > dense_pairs_ / 8 + set_.resplit_min_contacts)
    resplit();
}

void Simulation::step() {
  run(1);
}

void Simulation::run(std::size_t steps) {
  if (steps == 0) return;
  if (!forces_valid_) {
    force_time_ = time_;
    forces(0);
  }
  // The first half kick and drift, in blocks of particles (the records for the AVX2 and AVX-512
  // lanes are written from the block's fresh values; with track, the largest skin excess for the
  // neighbour check).
  auto t0 = Clock::now();
  {
    const std::size_t n = p_.size();
    const batch::KickArrays a = kick_arrays(true);
    const bool track = x0_.size() == n && half_skin_.size() == n;
    constexpr std::size_t kKickBlock = 512;
    const auto nb = static_cast<std::ptrdiff_t>((n + kKickBlock - 1) / kKickBlock);
    const double h = 0.5 * dt_, dt = dt_;
    double e1 = -1e300;
#pragma omp parallel for schedule(static) reduction(max : e1)
    for (std::ptrdiff_t blk = 0; blk < nb; ++blk) {
      const std::size_t lo = static_cast<std::size_t>(blk) * kKickBlock;
      batch::kick(a, lo, std::min(n, lo + kKickBlock), h, dt, 1, true, track, e1);
    }
    if (track) drift_excess_ = e1;
    if (a.pos4) records_valid_ = true;
  }
  times_.integration += since(t0);
  for (std::size_t s = 0; s < steps; ++s) {
    // Move prescribed walls (the roller's pose is a function of the time of the forces).
    t0 = Clock::now();
    for (auto& w : walls_)
      w.point += dt_ * w.velocity;
    force_time_ = time_ + dt_;
    times_.integration += since(t0);
    // Neighbour update (inside forces() when the skin is exceeded), forces, and block by block
    // the second half kick; within a run fused with the next step's first half kick and drift.
    forces(s + 1 < steps ? 2 : 1);
    // Guard (evaluated inside forces()): NaN or runaway overlap stops the run with step,
    // particle and contact named.
    if (first_bad_pair_ < pi_.size()) {
      const PairContact pc{pi_[first_bad_pair_], pj_[first_bad_pair_], {}};
      throw AnalysisError(fmt::format(
          "DEM step {} (t = {:.6g} s): particles {} and {} overlap by {:.3g} m, more than {} of "
          "the smaller radius; reduce the time step or check the stiffness",
          step_ + 1, time_ + dt_, p_.id[pc.i], p_.id[pc.j],
          p_.radius[pc.i] + p_.radius[pc.j] - norm(separation(pc.i, pc.j)),
          set_.overlap_limit_fraction));
    }
    if (first_bad_wall_ < p_.size()) throw AnalysisError(wall_overlap_message());
    if (first_nonfinite_ < p_.size()) {
      throw AnalysisError(
          fmt::format("DEM step {} (t = {:.6g} s): particle {} has a non-finite position, force "
                      "or angular velocity",
                      step_ + 1, time_ + dt_, p_.id[first_nonfinite_]));
    }
    time_ += dt_;
    ++step_;
  }
}

std::string Simulation::wall_overlap_message() const {
  const WallOverlap& b = bad_wall_;
  static constexpr const char* kWhat[] = {"",       "",
                                          "roller", "roller (its centre is inside the roller)",
                                          "blade",  "blade (its centre is inside the blade)"};
  static_assert(WallOverlap::blade_inside == 5);  // (kWhat follows the kinds' order)
  const std::string what =
      b.kind == WallOverlap::plane
          ? fmt::format("wall '{}'", walls_[static_cast<std::size_t>(b.wall)].name)
          : kWhat[b.kind];
  // (As found with the forces of the step: the kicks after them moved the particle.)
  return fmt::format(
      "DEM step {} (t = {:.6g} s): particle {} overlaps the {} by {:.3g} m, more than {} of its "
      "radius; reduce the time step or check the stiffness and the walls' motion",
      step_ + 1, force_time_, p_.id[b.i], what, b.overlap, set_.overlap_limit_fraction);
}

double Simulation::kinetic_energy() const {
  double e = 0.0;
  for (std::size_t i = 0; i < p_.size(); ++i) {
    e += 0.5 * p_.mass[i] * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]);
    e += 0.5 * p_.inertia[i] * (p_.wx[i] * p_.wx[i] + p_.wy[i] * p_.wy[i] + p_.wz[i] * p_.wz[i]);
  }
  return e;
}

double Simulation::spring_energy() const {
  double e = 0.0;
  const double k = law_.normal.stiffness_n_m;
  for (std::size_t q = 0; q < pi_.size(); ++q) {
    const double gap = norm(separation(pi_[q], pj_[q])) - p_.radius[pi_[q]] - p_.radius[pj_[q]];
    if (gap < 0) e += 0.5 * k * gap * gap;
  }
  for (const auto& w : walls_) {
    for (std::size_t i = 0; i < p_.size(); ++i) {
      const double gap = dot(p_.position(i) - w.point, w.normal) - p_.radius[i];
      if (gap < 0) e += 0.5 * k * gap * gap;
    }
  }
  if (roller_) {
    const RollerPose pose(*roller_, time_);  // the facet nodes once, not per particle
    RollerContactSet contacts;
    for (std::size_t i = 0; i < p_.size(); ++i) {
      roller_contacts(pose, p_.position(i), p_.radius[i], 0.0, contacts);
      for (int c = 0; c < contacts.n; ++c) {
        const double gap = contacts.c[static_cast<std::size_t>(c)].gap;
        e += 0.5 * k * gap * gap;
      }
    }
  }
  return e;
}

}  // namespace layerscope::dem
