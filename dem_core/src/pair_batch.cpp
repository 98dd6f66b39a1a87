// Compiled with -fno-math-errno -fno-trapping-math -ffp-contract=off (dem_core/CMakeLists.txt):
// the first two let square roots and divisions under a condition be vectorised, the third keeps
// every clone's rounding identical to the scalar kernel's.
#include "pair_batch.hpp"

#include <cmath>
#include <limits>

namespace layerscope::dem::batch {

namespace {

/// kernel::capped_spring on one lane, branch-free (selects instead of branches), same operations.
[[gnu::always_inline]] inline void capped_spring(double& x, double& y, double& z, double& stick,
                                                 double nx, double ny, double nz, double vx,
                                                 double vy, double vz, double k, double d,
                                                 double cap, double dt, double& fx, double& fy,
                                                 double& fz) {
  // Rotate into the tangent plane keeping the length (skipped when already tangent).
  const double along = x * nx + y * ny + z * nz;
  const double old2 = x * x + y * y + z * z;
  const double px = x - nx * along, py = y - ny * along, pz = z - nz * along;
  const double new2 = px * px + py * py + pz * pz;
  const double s = std::sqrt(old2 / new2);
  const bool rescale = new2 > 1e-28;
  const bool rotate = along != 0.0;
  double qx = rotate ? (rescale ? px * s : px) : x;
  double qy = rotate ? (rescale ? py * s : py) : y;
  double qz = rotate ? (rescale ? pz * s : pz) : z;
  // Grow while sticking, trial force, Coulomb cap.
  const bool stuck = stick != 0.0;
  qx = stuck ? qx + vx * dt : qx;
  qy = stuck ? qy + vy * dt : qy;
  qz = stuck ? qz + vz * dt : qz;
  const double mk = -k;
  const double tx = qx * mk - vx * d, ty = qy * mk - vy * d, tz = qz * mk - vz * d;
  const double fm2 = tx * tx + ty * ty + tz * tz;
  const bool slip = fm2 > cap * cap;
  const double fm = std::sqrt(fm2);
  const double sc = cap / fm;
  const bool pos = fm > 0.0;
  const double cx = pos ? tx * sc : 0.0, cy = pos ? ty * sc : 0.0, cz = pos ? tz * sc : 0.0;
  fx = slip ? cx : tx;
  fy = slip ? cy : ty;
  fz = slip ? cz : tz;
  x = slip ? -(cx + vx * d) / k : qx;
  y = slip ? -(cy + vy * d) / k : qy;
  z = slip ? -(cz + vz * d) / k : qz;
  stick = slip ? 0.0 : 1.0;
}

}  // namespace

namespace {

/// The loop over lanes for one combination of the law's slot switches (compile-time, so the loop
/// has no branch and no select on them).
template <bool Tangential, bool Rolling>
[[gnu::always_inline]] inline void lanes(Contacts& c, int n, double dt, const ParticleArrays& p,
                                         const LawConstants& lc) {
  // Constants in locals (the stores into `c` could otherwise alias them). Without adhesion the
  // pull-off is 0 (adds +0, as the scalar kernel's untouched zero); without regularisation the
  // limit is 0 and −g < 0 never holds; without the tension cut-off the cap is +∞.
  const double four_pi_gamma = lc.adhesion ? lc.four_pi_gamma : 0.0;
  const double damping = lc.damping_per_sqrt_m, reg_factor = lc.damping_reg_factor;
  const double f_n_max = lc.tension_cutoff ? 0.0 : std::numeric_limits<double>::infinity();
  const double k_n = lc.k_n, k_t = lc.k_t, k_r = lc.k_r, mu_t = lc.mu_t, mu_r = lc.mu_r;
#pragma omp simd
  for (int b = 0; b < n; ++b) {
    const double dist = c.dist[b];
    const double nx = c.dx[b] / dist, ny = c.dy[b] / dist, nz = c.dz[b] / dist;
    const std::int32_t i = c.i[b], j = c.j[b];
    const double gap = c.gap[b], ri = p.r[i], rj = p.r[j];
    // Adhesion in contact: the pull-off force 4πγR*.
    const double r_eff = ri * rj / (ri + rj);
    const double f_ad = four_pi_gamma * r_eff;
    double fx = 0.0 + nx * f_ad, fy = 0.0 + ny * f_ad, fz = 0.0 + nz * f_ad;
    // Lever arms and relative velocity at the contact point.
    const double a = ri + 0.5 * gap, bj = -(rj + 0.5 * gap);
    const double rcix = nx * a, rciy = ny * a, rciz = nz * a;
    const double rcjx = nx * bj, rcjy = ny * bj, rcjz = nz * bj;
    const double wix = p.wx[i], wiy = p.wy[i], wiz = p.wz[i];
    const double wjx = p.wx[j], wjy = p.wy[j], wjz = p.wz[j];
    const double vrx =
        (p.vx[i] + (wiy * rciz - wiz * rciy)) - (p.vx[j] + (wjy * rcjz - wjz * rcjy));
    const double vry =
        (p.vy[i] + (wiz * rcix - wix * rciz)) - (p.vy[j] + (wjz * rcjx - wjx * rcjz));
    const double vrz =
        (p.vz[i] + (wix * rciy - wiy * rcix)) - (p.vz[j] + (wjx * rcjy - wjy * rcjx));
    const double v_n = vrx * nx + vry * ny + vrz * nz;
    const double vtx = vrx - nx * v_n, vty = vry - ny * v_n, vtz = vrz - nz * v_n;
    // Normal spring and damping.
    const double mi = p.m[i], mj = p.m[j];
    const double d_n = damping * std::sqrt(mi * mj / (mi + mj));
    const double lim = reg_factor * (rj < ri ? rj : ri);
    const double s_reg = -gap < lim ? -gap / lim : 1.0;
    double f_n = k_n * gap - d_n * v_n * s_reg;
    f_n = f_n_max < f_n ? f_n_max : f_n;  // std::min(f_n, 0.0) with the cut-off
    fx = fx + nx * f_n, fy = fy + ny * f_n, fz = fz + nz * f_n;
    const double limit_n = std::abs(f_n);
    double tix = 0.0, tiy = 0.0, tiz = 0.0, tjx = 0.0, tjy = 0.0, tjz = 0.0;
    // Tangential spring–dashpot with Coulomb cap.
    {
      double x = c.tsx[b], y = c.tsy[b], z = c.tsz[b], st = c.tstick[b], ftx, fty, ftz;
      capped_spring(x, y, z, st, nx, ny, nz, vtx, vty, vtz, k_t, d_n, mu_t * limit_n, dt, ftx, fty,
                    ftz);
      // The slot off: history kept, no force (selects, so the loop has no branch).
      c.tsx[b] = Tangential ? x : c.tsx[b];
      c.tsy[b] = Tangential ? y : c.tsy[b];
      c.tsz[b] = Tangential ? z : c.tsz[b];
      c.tstick[b] = Tangential ? st : c.tstick[b];
      const double ux = Tangential ? ftx : 0.0, uy = Tangential ? fty : 0.0,
                   uz = Tangential ? ftz : 0.0;
      fx = Tangential ? fx + ux : fx;
      fy = Tangential ? fy + uy : fy;
      fz = Tangential ? fz + uz : fz;
      tix = Tangential ? tix + (rciy * uz - rciz * uy) : tix;
      tiy = Tangential ? tiy + (rciz * ux - rcix * uz) : tiy;
      tiz = Tangential ? tiz + (rcix * uy - rciy * ux) : tiz;
      tjx = Tangential ? tjx + (uy * rcjz - uz * rcjy) : tjx;
      tjy = Tangential ? tjy + (uz * rcjx - ux * rcjz) : tjy;
      tjz = Tangential ? tjz + (ux * rcjy - uy * rcjx) : tjz;
    }
    // Rolling resistance, Coulomb type.
    {
      const double r_r = (ri + 0.5 * gap) * (rj + 0.5 * gap) / (ri + rj + gap);
      const double ux = wjx - wix, uy = wjy - wiy, uz = wjz - wiz;
      const double vx = (uy * nz - uz * ny) * r_r, vy = (uz * nx - ux * nz) * r_r,
                   vz = (ux * ny - uy * nx) * r_r;
      double x = c.rsx[b], y = c.rsy[b], z = c.rsz[b], st = c.rstick[b], frx, fry, frz;
      capped_spring(x, y, z, st, nx, ny, nz, vx, vy, vz, k_r, d_n, mu_r * limit_n, dt, frx, fry,
                    frz);
      c.rsx[b] = Rolling ? x : c.rsx[b];
      c.rsy[b] = Rolling ? y : c.rsy[b];
      c.rsz[b] = Rolling ? z : c.rsz[b];
      c.rstick[b] = Rolling ? st : c.rstick[b];
      const double mx = (fry * nz - frz * ny) * r_r, my = (frz * nx - frx * nz) * r_r,
                   mz = (frx * ny - fry * nx) * r_r;
      tix = Rolling ? tix + mx : tix;
      tiy = Rolling ? tiy + my : tiy;
      tiz = Rolling ? tiz + mz : tiz;
      tjx = Rolling ? tjx - mx : tjx;
      tjy = Rolling ? tjy - my : tjy;
      tjz = Rolling ? tjz - mz : tjz;
    }
    c.fx[b] = fx, c.fy[b] = fy, c.fz[b] = fz;
    c.tix[b] = tix, c.tiy[b] = tiy, c.tiz[b] = tiz;
    c.tjx[b] = tjx, c.tjy[b] = tjy, c.tjz[b] = tjz;
  }
}

[[gnu::always_inline]] inline void separations_impl(Block& b, int n, const ParticleArrays& p) {
  const double ly = p.period_y;
  const bool periodic = ly > 0;
#pragma omp simd
  for (int q = 0; q < n; ++q) {
    const std::int32_t i = b.i[q], j = b.j[q];
    const double dx = p.x[j] - p.x[i], dz = p.z[j] - p.z[i];
    const double dy0 = p.y[j] - p.y[i];
    const double dy = periodic ? dy0 - ly * std::nearbyint(dy0 / ly) : dy0;
    const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
    b.dx[q] = dx, b.dy[q] = dy, b.dz[q] = dz, b.dist[q] = dist;
    b.gap[q] = dist - p.r[i] - p.r[j];
  }
}

[[gnu::always_inline]] inline void attractions_impl(Attractions& a, int n, const ParticleArrays& p,
                                                    const LawConstants& lc) {
  // kernel::contact for 0 ≤ g < range: the shifted curve A R*/(6 (g + g0)²), or unshifted the
  // plateau F_po up to g0 and A R*/(6 g²) beyond; F_i = 0 + f n.
  const double a6 = lc.hamaker_over_6, g0 = lc.g0, four_pi_gamma = lc.four_pi_gamma;
  const bool shifted = lc.shifted, on = lc.adhesion;
#pragma omp simd
  for (int q = 0; q < n; ++q) {
    const double dist = a.dist[q], gap = a.gap[q];
    const double nx = a.dx[q] / dist, ny = a.dy[q] / dist, nz = a.dz[q] / dist;
    const double ri = p.r[a.i[q]], rj = p.r[a.j[q]];
    const double r_eff = ri * rj / (ri + rj);
    const double f_sh = a6 * r_eff / ((gap + g0) * (gap + g0));
    const double f_un = gap >= g0 ? a6 * r_eff / (gap * gap) : four_pi_gamma * r_eff;
    const double f = !on ? 0.0 : shifted ? f_sh : f_un;  // range > 0 with γ = 0: no force
    a.fx[q] = 0.0 + nx * f, a.fy[q] = 0.0 + ny * f, a.fz[q] = 0.0 + nz * f;
  }
}

}  // namespace

[[gnu::always_inline]] inline void contacts_impl(Contacts& c, int n, double dt,
                                                 const ParticleArrays& p, const LawConstants& lc) {
  const bool t = lc.mu_t > 0.0, r = lc.rolling == 1;
  if (t && r) {
    lanes<true, true>(c, n, dt, p, lc);
  } else if (t) {
    lanes<true, false>(c, n, dt, p, lc);
  } else if (r) {
    lanes<false, true>(c, n, dt, p, lc);
  } else {
    lanes<false, false>(c, n, dt, p, lc);
  }
}

// One function per instruction set (the bodies are the same inline code; the attribute lets
// the compiler use that set's vectors), and a dispatch on what the processor has.
#define LAYERSCOPE_BATCH_ISA(NAME, TARGET)                                                   \
  TARGET static void separations_##NAME(Block& b, int n, const ParticleArrays& p) {          \
    separations_impl(b, n, p);                                                               \
  }                                                                                          \
  TARGET static void attractions_##NAME(Attractions& a, int n, const ParticleArrays& p,      \
                                        const LawConstants& lc) {                            \
    attractions_impl(a, n, p, lc);                                                           \
  }                                                                                          \
  TARGET static void contacts_##NAME(Contacts& c, int n, double dt, const ParticleArrays& p, \
                                     const LawConstants& lc) {                               \
    contacts_impl(c, n, dt, p, lc);                                                          \
  }
LAYERSCOPE_BATCH_ISA(baseline, )
LAYERSCOPE_BATCH_ISA(avx2, __attribute__((target("arch=x86-64-v3"))))
LAYERSCOPE_BATCH_ISA(avx512, __attribute__((target("arch=x86-64-v4"))))
#undef LAYERSCOPE_BATCH_ISA

bool supports(const LawConstants& lc) {
  return lc.rolling != 2;
}

Isa best_isa() {
  static const Isa best = [] {
    __builtin_cpu_init();
    if (__builtin_cpu_supports("x86-64-v4")) return Isa::avx512;
    if (__builtin_cpu_supports("x86-64-v3")) return Isa::avx2;
    return Isa::baseline;
  }();
  return best;
}

bool available(Isa isa) {
  return static_cast<int>(isa) <= static_cast<int>(best_isa());
}

const char* name(Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return "x86-64-v4 (AVX-512)";
    case Isa::avx2:
      return "x86-64-v3 (AVX2)";
    case Isa::baseline:
      break;
  }
  return "x86-64 (SSE2)";
}

void separations(Block& b, int n, const ParticleArrays& p, Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return separations_avx512(b, n, p);
    case Isa::avx2:
      return separations_avx2(b, n, p);
    case Isa::baseline:
      break;
  }
  separations_baseline(b, n, p);
}

void attractions(Attractions& a, int n, const ParticleArrays& p, const LawConstants& lc, Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return attractions_avx512(a, n, p, lc);
    case Isa::avx2:
      return attractions_avx2(a, n, p, lc);
    case Isa::baseline:
      break;
  }
  attractions_baseline(a, n, p, lc);
}

void contacts(Contacts& c, int n, double dt, const ParticleArrays& p, const LawConstants& lc,
              Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return contacts_avx512(c, n, dt, p, lc);
    case Isa::avx2:
      return contacts_avx2(c, n, dt, p, lc);
    case Isa::baseline:
      break;
  }
  contacts_baseline(c, n, dt, p, lc);
}

}  // namespace layerscope::dem::batch
