/// The neighbour list (Verlet list with per-particle skins over a cell grid): the pair list's
/// histories, the skin check, the re-sort by cell, and the build that lists every pair within
/// R_i + R_j + range + s_i + s_j.
#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "cell_pairs.hpp"
#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"
#include "pair_batch.hpp"
#include "simulation_arrays.hpp"

namespace layerscope::dem {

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
  std::vector<PairContact> out(pair_i_.size());
  for (std::size_t k = 0; k < pair_i_.size(); ++k)
    out[k] = {pair_i_[ord[k]], pair_j_[ord[k]], histories_.get(ord[k]), pair_image(ord[k])};
  return out;
}

bool Simulation::skin_exceeded(std::optional<double> largest) const {
  // A pair missing from the list had d ≥ R_i + R_j + range + s_i + s_j at the build; it can
  // interact only after the partners' displacements δ_i + δ_j exceed s_i + s_j, so the list stays
  // valid while the two largest excesses δ − s sum to at most zero (some particle has moved more
  // than its s ≥ skin/2 by then).
  if (x0_.size() != p_.size() || half_skin_.size() != p_.size()) return true;
  const auto n = static_cast<std::ptrdiff_t>(p_.size());
  const double ly = domain_.period_y_m;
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

namespace {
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
}  // namespace

void Simulation::resort_by_cell(double reach) {
  const std::size_t n = p_.size();
  const CellGrid grid = make_grid(p_, reach, domain_.period_y_m);
  // Strips across the width (SimulationSettings::resort_strip_m): cells of strip s before those
  // of strip s + 1, each strip's in the build's order.
  const double ly = domain_.period_y_m, strip = settings_.resort_strip_m;
  const long strips = grid.ny > 1 && strip > 0
                          ? std::clamp(static_cast<long>(ly / strip * (1 + 1e-12)), 1L, grid.ny)
                          : 1;
  const long strip_cells = (grid.ny + strips - 1) / strips;
  const long ncell = grid.nx * grid.ny * grid.nz;
  std::vector<std::pair<long, std::uint32_t>> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    long ix, iy, iz;
    const long c = grid.cell(p_.x[i], p_.y[i], p_.z[i], ix, iy, iz);
    key[i] = {(iy / strip_cells) * ncell + c, static_cast<std::uint32_t>(i)};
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
  // changes sign with the relative velocity, the rolling spring does not, and its image too).
  const std::size_t np = pair_i_.size();
  for (std::size_t k = 0; k < np; ++k) {
    std::uint32_t i = inv[pair_i_[k]], j = inv[pair_j_[k]];
    if (i > j) {
      std::swap(i, j);
      histories_.tsx[k] = histories_.tsx[k] * -1.0, histories_.tsy[k] = histories_.tsy[k] * -1.0;
      histories_.tsz[k] = histories_.tsz[k] * -1.0;
      if (narrow_) pair_m_[k] = -pair_m_[k];
    }
    pair_i_[k] = i, pair_j_[k] = j;
  }
  sort_pairs_by_key();
}

void Simulation::sort_pairs_by_key() {
  const std::size_t np = pair_i_.size();
  std::vector<std::uint32_t> ord(np);  // the pairs in (i, j) order
  for (std::size_t k = 0; k < np; ++k)
    ord[k] = static_cast<std::uint32_t>(k);
  std::sort(ord.begin(), ord.end(),
            [this](std::uint32_t a, std::uint32_t b) { return pair_before(a, b); });
  permute(pair_i_, ord), permute(pair_j_, ord);
  if (narrow_) permute(pair_m_, ord);
  for (auto* v : histories_.arrays())
    permute(*v, ord);
  split_ = false;
}

void Simulation::build_neighbours() {
  check_finite_positions();
  resort_if_due();
  // The cells cover the largest pair cut-off.
  const double s_max = assign_half_skins();
  // (Narrow periods: one cell across, positions unwrapped.)
  const CellGrid grid = make_grid(p_, 2.0 * r_max_ + constants_.range + 2.0 * s_max,
                                  narrow_ ? 0.0 : domain_.period_y_m);
  auto& sc = build_scratch_;
  if (narrow_) {
    const std::size_t total = find_image_pairs(grid, pack_by_cell(grid));
    match_image_history_sources(total);
    std::swap(pair_m_, sc.nm);
  } else {
    find_pairs(grid, pack_by_cell(grid));
    const std::size_t total = sort_found_pairs();
    match_history_sources(total);
  }
  std::swap(pair_i_, sc.ni), std::swap(pair_j_, sc.nj);
  split_ = false;  // the new list is in (i, j) order; build_force_plan splits it
  x0_ = p_.x, y0_ = p_.y, z0_ = p_.z;
  build_force_plan(&sc.src);
  r_min_ = *std::min_element(p_.radius.begin(), p_.radius.end());
  ++builds_;
}

void Simulation::check_finite_positions() const {
  // A non-finite position has no cell: stop with the particle named (the guard after the forces
  // catches what a step makes; this, what a state was given or a caller kept after a guard stop).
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

void Simulation::resort_if_due() {
  const double reach = 2.0 * r_max_ + constants_.range + settings_.skin_m;
  if (settings_.resort_every_builds > 0 && p_.size() >= settings_.resort_min_particles &&
      builds_ > 0 && builds_ % static_cast<std::size_t>(settings_.resort_every_builds) == 0) {
    resort_by_cell(reach);
    ++resorts_;
  }
}

double Simulation::assign_half_skins() {
  const std::size_t n = p_.size();
  // Each particle's half-skin from its speed (SimulationSettings::skin_lookahead_steps).
  const double h0 = 0.5 * settings_.skin_m, h_max = h0 * std::max(1.0, settings_.skin_max_factor);
  const double ahead = 1.5 * settings_.skin_lookahead_steps * dt_;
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
  return s_max;
}

batch::PackedCells Simulation::pack_by_cell(const CellGrid& grid) {
  const std::size_t n = p_.size();
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const double ly = domain_.period_y_m;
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
  return {sc.px.data(), sc.py.data(), sc.pz.data(), sc.pr.data(), order.data()};
}

void Simulation::find_pairs(const CellGrid& grid, const batch::PackedCells& pk) {
  const long nx = grid.nx, ny = grid.ny, nz = grid.nz;
  const double ly = domain_.period_y_m;
  const auto ncell = static_cast<std::size_t>(nx * ny * nz);
  auto& sc = build_scratch_;
  const auto& head = sc.head;
  const bool wrap_cells = ny > 1;
  // The candidate test in AVX-512 or AVX2 lanes where the processor has them (the same pairs).
  const batch::Isa isa = settings_.vectorised_pairs ? batch::best_isa() : batch::Isa::baseline;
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
  const double range = constants_.range;         // the skins are in the packed radii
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
}

std::size_t Simulation::sort_found_pairs() {
  const std::size_t n = p_.size();
  auto& sc = build_scratch_;
  const auto& found = sc.found;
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
  return total;
}

void Simulation::match_history_sources(std::size_t total) {
  auto& sc = build_scratch_;
  const auto &ni = sc.ni, &nj = sc.nj;
  const int nthreads = omp_get_max_threads();
  // Each new pair's history source: the same pair in the old list (indices are stable between
  // builds; removals and re-sorting remap the old list first), found by a merge with the old
  // list read in (i, j) order, in parallel over blocks of pairs; kFresh if it is new. The
  // histories themselves are gathered once, into the split order (build_force_plan).
  auto& src = sc.src;
  grow(src, total);
  const auto key = [](std::uint32_t i, std::uint32_t j) {
    return (static_cast<std::uint64_t>(i) << 32) | j;
  };
  const std::size_t nold = pair_i_.size();
  auto& old_ord = sc.ord;
  key_order(old_ord);
  const auto old_key = [&](std::size_t q) { return key(pair_i_[old_ord[q]], pair_j_[old_ord[q]]); };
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
}

std::size_t Simulation::find_image_pairs(const CellGrid& grid, const batch::PackedCells& pk) {
  // Cells in x and z only (one across the period, positions unwrapped): for each candidate pair
  // of the 3 × 3 neighbourhood every image m with |Δy + m·L| below the cut-off, tested in full.
  // Serial and scalar: narrow beds hold a few thousand particles.
  const long nx = grid.nx, nz = grid.nz;
  const double ly = domain_.period_y_m, range = constants_.range;
  auto& sc = build_scratch_;
  struct Found {
    std::uint32_t i, j;
    std::int32_t m;
  };
  std::vector<Found> found;
  const auto scan = [&](std::uint32_t a, std::uint32_t b) {
    std::uint32_t i = pk.id[a], j = pk.id[b];
    double dy0 = pk.y[b] - pk.y[a];
    if (i > j) std::swap(i, j), dy0 = -dy0;
    const double dx = pk.x[b] - pk.x[a], dz = pk.z[b] - pk.z[a];
    const double cut = pk.r[a] + pk.r[b] + range, cut2 = cut * cut;
    const double rest = cut2 - dx * dx - dz * dz;
    if (!(rest > 0)) return;
    const auto lo = static_cast<std::int32_t>(std::ceil((-cut - dy0) / ly));
    const auto hi = static_cast<std::int32_t>(std::floor((cut - dy0) / ly));
    for (std::int32_t m = lo; m <= hi; ++m) {
      const double dy = dy0 + m * ly;
      if (dx * dx + dy * dy + dz * dz < cut2) found.push_back({i, j, m});
    }
  };
  const auto& head = sc.head;
  for (long ix = 0; ix < nx; ++ix) {
    for (long iz = 0; iz < nz; ++iz) {
      const auto c = static_cast<std::size_t>(ix * nz + iz);
      for (std::uint32_t a = head[c]; a < head[c + 1]; ++a) {
        for (std::uint32_t b = a + 1; b < head[c + 1]; ++b)
          scan(a, b);  // (never a with itself: no self-images)
        for (long dx = 0; dx <= 1; ++dx) {
          for (long dz = -1; dz <= 1; ++dz) {
            const long jx = ix + dx, jz = iz + dz;
            if ((dx == 0 && dz <= 0) || jx >= nx || jz < 0 || jz >= nz) continue;
            const auto cc = static_cast<std::size_t>(jx * nz + jz);
            for (std::uint32_t b = head[cc]; b < head[cc + 1]; ++b)
              scan(a, b);
          }
        }
      }
    }
  }
  std::sort(found.begin(), found.end(), [](const Found& a, const Found& b) {
    return a.i != b.i ? a.i < b.i : a.j != b.j ? a.j < b.j : a.m < b.m;
  });
  const std::size_t total = found.size();
  grow(sc.ni, total), grow(sc.nj, total), sc.nm.resize(total);
  for (std::size_t k = 0; k < total; ++k)
    sc.ni[k] = found[k].i, sc.nj[k] = found[k].j, sc.nm[k] = found[k].m;
  return total;
}

void Simulation::match_image_history_sources(std::size_t total) {
  // match_history_sources with (i, j, image) keys, serially.
  auto& sc = build_scratch_;
  auto& src = sc.src;
  grow(src, total);
  auto& old_ord = sc.ord;
  key_order(old_ord);
  const std::size_t nold = pair_i_.size();
  const auto before_old = [&](std::size_t q, std::size_t k) {  // old pair q before new pair k
    const std::uint32_t o = old_ord[q];
    if (pair_i_[o] != sc.ni[k]) return pair_i_[o] < sc.ni[k];
    if (pair_j_[o] != sc.nj[k]) return pair_j_[o] < sc.nj[k];
    return pair_m_[o] < sc.nm[k];
  };
  std::size_t q = 0;
  for (std::size_t k = 0; k < total; ++k) {
    while (q < nold && before_old(q, k))
      ++q;
    const bool same = q < nold && pair_i_[old_ord[q]] == sc.ni[k] &&
                      pair_j_[old_ord[q]] == sc.nj[k] && pair_m_[old_ord[q]] == sc.nm[k];
    src[k] = same ? old_ord[q] : kFresh;
  }
}

}  // namespace layerscope::dem
