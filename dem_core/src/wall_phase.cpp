/// The walls phase: each particle's pair sums gathered from its record and slots into the force
/// arrays, its contacts with the plane walls, the roller and the blade found and evaluated in
/// lanes (particle-wall contacts: the particle is partner i, the wall partner j with R_j = 0 and
/// m* = m_i), the guard's wall and finiteness tests, and block by block the kicks that follow.
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include "layerscope/dem/contact/kernel.hpp"
#include "layerscope/dem/simulation.hpp"
#include "pair_batch.hpp"
#include "simulation_arrays.hpp"

namespace layerscope::dem {

namespace {
bool is_fresh(const ContactHistory& h) {
  return h.tangential_stick && h.rolling_stick && norm2(h.tangential_spring) == 0 &&
         norm2(h.rolling_spring) == 0;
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

void Simulation::wall_phase(Kicks kicks) {
  const auto t0 = Clock::now();
  const std::size_t n = p_.size();
  Acc* const acc = acc_.data();
  const double lim = settings_.overlap_limit_fraction;
  const batch::ParticleArrays pa = particle_arrays();
  const bool drift = kicks == Kicks::fused_with_next_step;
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
  const double roller_reach = roller_ ? roller_->radius_m + r_max_ + constants_.range : 0.0;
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
  const double range = constants_.range;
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
  const bool wall_lanes = settings_.vectorised_pairs && batch::supports(constants_);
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
            const auto c = kernel::contact(g, kin, h, history_dt(), constants_);
            if (e.history) *e.history = h;
            wb.fx[q] = c.force_i.x, wb.fy[q] = c.force_i.y, wb.fz[q] = c.force_i.z;
            wb.tx[q] = c.torque_i.x, wb.ty[q] = c.torque_i.y, wb.tz[q] = c.torque_i.z;
          }
        }
        if (wall_lanes) batch::walls(wb, nb, dt_, pa, constants_, batch::best_isa());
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
      if (kicks != Kicks::none) {
        const auto k0 = Clock::now();
        batch::kick(ka, b_lo, b_hi, half_dt, dt_, drift ? 2 : 1, drift, track, excess);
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
  forces_valid_ = kicks != Kicks::fused_with_next_step && finite;
}

}  // namespace layerscope::dem
