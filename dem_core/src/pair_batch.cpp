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
                                                 double vy, double vz, double k, double inv_k,
                                                 double d, double cap, double dt, double& fx,
                                                 double& fy, double& fz) {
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
  x = slip ? -(cx + vx * d) * inv_k : qx;
  y = slip ? -(cy + vy * d) * inv_k : qy;
  z = slip ? -(cz + vz * d) * inv_k : qz;
  stick = slip ? 0.0 : 1.0;
}

/// The loop over lanes for one combination of the law's switches (compile-time: a select on a
/// loop-invariant condition would keep the loop from being vectorised).
template <bool Tangential, bool Rolling, bool Shifted, bool Regularised>
[[gnu::always_inline]] inline void lanes(const PairArrays& pr, std::uint32_t k0, int n, double dt,
                                         const ParticleArrays& p, const LawConstants& lc,
                                         BlockOut& o) {
  // Constants in locals (the stores could otherwise alias them). Without adhesion the pull-off
  // is 0 (adds +0, as the scalar kernel's untouched zero); without regularisation the limit is 0
  // and −g < 0 never holds in contact; without the tension cut-off the cap is +∞.
  const double four_pi_gamma = lc.adhesion ? lc.four_pi_gamma : 0.0;
  const double a6 = lc.hamaker_over_6, g0 = lc.g0, range = lc.range;
  const double damping = lc.damping_per_sqrt_m, reg_factor = lc.damping_reg_factor;
  const double f_n_max = lc.tension_cutoff ? 0.0 : std::numeric_limits<double>::infinity();
  const double k_n = lc.k_n, k_t = lc.k_t, k_r = lc.k_r, mu_t = lc.mu_t, mu_r = lc.mu_r;
  const double inv_k_t = lc.inv_k_t, inv_k_r = lc.inv_k_r;
  // Not periodic: a huge period leaves dy exactly as it is (dy − L·nearbyint(dy/L) = dy − 0).
  const double ly = p.period_y > 0 ? p.period_y : 1e290, inv_ly = 1.0 / ly;
  // Pointers in locals: the stores through them could otherwise alias the structs holding them.
  const double* __restrict px = p.x, * __restrict py = p.y, * __restrict pz = p.z;
  const double* __restrict pvx = p.vx, * __restrict pvy = p.vy, * __restrict pvz = p.vz;
  const double* __restrict pwx = p.wx, * __restrict pwy = p.wy, * __restrict pwz = p.wz;
  const double* __restrict pr_ = p.r;
  // The block's pairs from k0 on, indexed by lane (affine in the lane).
  const std::uint32_t* __restrict pi = pr.i + k0, * __restrict pj = pr.j + k0;
  double* __restrict htsx = pr.tsx + k0, * __restrict htsy = pr.tsy + k0, * __restrict htsz = pr.tsz + k0;
  double* __restrict hrsx = pr.rsx + k0, * __restrict hrsy = pr.rsy + k0, * __restrict hrsz = pr.rsz + k0;
  double* __restrict htst = pr.tstick + k0, * __restrict hrst = pr.rstick + k0;
  const double* __restrict pre = pr.r_eff + k0, * __restrict psm = pr.sqrt_m_eff + k0;
  // Pass 1, every pair: separation, gap, kind, the attraction across a gap; fresh histories for
  // the pairs not in contact; the contacts' normal, gap and R* kept for pass 3.
  alignas(64) double snx[kBlock], sny[kBlock], snz[kBlock], sreff[kBlock];
#pragma omp simd
  for (int b = 0; b < n; ++b) {
    // Signed indices: the gathers sign-extend (fewer than 2³¹ particles).
    const auto i = static_cast<std::int32_t>(pi[b]), j = static_cast<std::int32_t>(pj[b]);
    // Simulation::separation and the gap.
    const double dx = px[j] - px[i], dz = pz[j] - pz[i];
    const double dy0 = py[j] - py[i];
    const double dy = dy0 - ly * std::nearbyint(dy0 * inv_ly);
    const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
    const double ri = pr_[i], rj = pr_[j];
    const double gap = dist - ri - rj;
    const bool far = gap >= range || !(dist > 0);
    const bool touch = !far && gap < 0.0;
    const double inv_dist = 1.0 / dist;
    const double nx = dx * inv_dist, ny = dy * inv_dist, nz = dz * inv_dist;
    const double r_eff = pre[b];
    // Across a gap: the shifted curve A R*/(6 (g + g0)²), or unshifted the plateau F_po up to g0
    // and A R*/(6 g²) beyond.
    double f_att;
    if constexpr (Shifted) {
      f_att = a6 * r_eff / ((gap + g0) * (gap + g0));
    } else {
      f_att = gap >= g0 ? a6 * r_eff / (gap * gap) : four_pi_gamma * r_eff;
    }
    snx[b] = nx, sny[b] = ny, snz[b] = nz, sreff[b] = r_eff;
    htsx[b] = touch ? htsx[b] : 0.0, htsy[b] = touch ? htsy[b] : 0.0;
    htsz[b] = touch ? htsz[b] : 0.0, htst[b] = touch ? htst[b] : 1.0;
    hrsx[b] = touch ? hrsx[b] : 0.0, hrsy[b] = touch ? hrsy[b] : 0.0;
    hrsz[b] = touch ? hrsz[b] : 0.0, hrst[b] = touch ? hrst[b] : 1.0;
    o.kind[b] = far ? 0.0 : touch ? 2.0 : 1.0;
    o.gap[b] = gap;
    o.fx[b] = far ? 0.0 : 0.0 + nx * f_att;
    o.fy[b] = far ? 0.0 : 0.0 + ny * f_att;
    o.fz[b] = far ? 0.0 : 0.0 + nz * f_att;
    o.tix[b] = 0.0, o.tiy[b] = 0.0, o.tiz[b] = 0.0;
    o.tjx[b] = 0.0, o.tjy[b] = 0.0, o.tjz[b] = 0.0;
  }
  // Pass 2: the contacts, packed into lanes (branch-free: in contact or not is a coin toss for
  // the branch predictor). The count is padded to a multiple of 8 lanes with copies of the last
  // contact, so no contact runs in a scalar remainder loop; the copies' results are not used.
  alignas(64) std::int32_t cl[kBlock];
  int nc = 0;
  for (int b = 0; b < n; ++b) {
    cl[nc] = b;
    nc += o.kind[b] == 2.0;
  }
  const int n_lanes = nc == 0 ? 0 : (nc + 7) & ~7;
  for (int c = nc; c < n_lanes; ++c)
    cl[c] = cl[nc - 1];
  // Pass 3, the contacts: the law (kernel::contact in contact), results by lane.
  alignas(64) double ctsx[kBlock], ctsy[kBlock], ctsz[kBlock], ctst[kBlock];
  alignas(64) double crsx[kBlock], crsy[kBlock], crsz[kBlock], crst[kBlock];
  // (Through pointers: gathers from the arrays themselves are not recognised.)
  const double* __restrict gnx = snx, * __restrict gny = sny, * __restrict gnz = snz;
  const double* __restrict ggap = o.gap, * __restrict greff = sreff;
  const std::int32_t* __restrict lanes_b = cl;
#pragma omp simd
  for (int c = 0; c < n_lanes; ++c) {
    const std::int32_t b = lanes_b[c];
    const auto i = static_cast<std::int32_t>(pi[b]), j = static_cast<std::int32_t>(pj[b]);
    const double nx = gnx[b], ny = gny[b], nz = gnz[b], gap = ggap[b], r_eff = greff[b];
    const double ri = pr_[i], rj = pr_[j];
    // The pull-off force 4πγR*, then the springs.
    const double f_ad = four_pi_gamma * r_eff;
    double fx = 0.0 + nx * f_ad, fy = 0.0 + ny * f_ad, fz = 0.0 + nz * f_ad;
    // Lever arms and relative velocity at the contact point.
    const double a = ri + 0.5 * gap, bj = -(rj + 0.5 * gap);
    const double rcix = nx * a, rciy = ny * a, rciz = nz * a;
    const double rcjx = nx * bj, rcjy = ny * bj, rcjz = nz * bj;
    const double wix = pwx[i], wiy = pwy[i], wiz = pwz[i];
    const double wjx = pwx[j], wjy = pwy[j], wjz = pwz[j];
    const double vrx = (pvx[i] + (wiy * rciz - wiz * rciy)) - (pvx[j] + (wjy * rcjz - wjz * rcjy));
    const double vry = (pvy[i] + (wiz * rcix - wix * rciz)) - (pvy[j] + (wjz * rcjx - wjx * rcjz));
    const double vrz = (pvz[i] + (wix * rciy - wiy * rcix)) - (pvz[j] + (wjx * rcjy - wjy * rcjx));
    const double v_n = vrx * nx + vry * ny + vrz * nz;
    const double vtx = vrx - nx * v_n, vty = vry - ny * v_n, vtz = vrz - nz * v_n;
    // Normal spring and damping.
    const double d_n = damping * psm[b];
    double f_n;
    if constexpr (Regularised) {
      const double lim = reg_factor * (rj < ri ? rj : ri);
      const double s_reg = -gap < lim ? -gap / lim : 1.0;
      f_n = k_n * gap - d_n * v_n * s_reg;
    } else {
      f_n = k_n * gap - d_n * v_n;  // s_reg = 1 exactly: the same bits without the division
    }
    f_n = f_n_max < f_n ? f_n_max : f_n;  // std::min(f_n, 0.0) with the cut-off
    fx = fx + nx * f_n, fy = fy + ny * f_n, fz = fz + nz * f_n;
    const double limit_n = std::abs(f_n);
    double tix = 0.0, tiy = 0.0, tiz = 0.0, tjx = 0.0, tjy = 0.0, tjz = 0.0;
    // Tangential spring–dashpot with Coulomb cap (history kept when the slot is off).
    double tsx = htsx[b], tsy = htsy[b], tsz = htsz[b], tst = htst[b];
    if constexpr (Tangential) {
      double ftx, fty, ftz;
      capped_spring(tsx, tsy, tsz, tst, nx, ny, nz, vtx, vty, vtz, k_t, inv_k_t, d_n,
                    mu_t * limit_n, dt, ftx, fty, ftz);
      fx = fx + ftx, fy = fy + fty, fz = fz + ftz;
      tix = tix + (rciy * ftz - rciz * fty);
      tiy = tiy + (rciz * ftx - rcix * ftz);
      tiz = tiz + (rcix * fty - rciy * ftx);
      tjx = tjx + (fty * rcjz - ftz * rcjy);
      tjy = tjy + (ftz * rcjx - ftx * rcjz);
      tjz = tjz + (ftx * rcjy - fty * rcjx);
    }
    // Rolling resistance, Coulomb type.
    double rsx = hrsx[b], rsy = hrsy[b], rsz = hrsz[b], rst = hrst[b];
    if constexpr (Rolling) {
      const double r_r = (ri + 0.5 * gap) * (rj + 0.5 * gap) / (ri + rj + gap);
      const double ux = wjx - wix, uy = wjy - wiy, uz = wjz - wiz;
      const double vx = (uy * nz - uz * ny) * r_r, vy = (uz * nx - ux * nz) * r_r,
                   vz = (ux * ny - uy * nx) * r_r;
      double frx, fry, frz;
      capped_spring(rsx, rsy, rsz, rst, nx, ny, nz, vx, vy, vz, k_r, inv_k_r, d_n, mu_r * limit_n,
                    dt, frx, fry, frz);
      const double mx = (fry * nz - frz * ny) * r_r, my = (frz * nx - frx * nz) * r_r,
                   mz = (frx * ny - fry * nx) * r_r;
      tix = tix + mx, tiy = tiy + my, tiz = tiz + mz;
      tjx = tjx - mx, tjy = tjy - my, tjz = tjz - mz;
    }
    ctsx[c] = tsx, ctsy[c] = tsy, ctsz[c] = tsz, ctst[c] = tst;
    crsx[c] = rsx, crsy[c] = rsy, crsz[c] = rsz, crst[c] = rst;
    o.cfx[c] = fx, o.cfy[c] = fy, o.cfz[c] = fz;
    o.ctix[c] = tix, o.ctiy[c] = tiy, o.ctiz[c] = tiz;
    o.ctjx[c] = tjx, o.ctjy[c] = tjy, o.ctjz[c] = tjz;
  }
  // Pass 4: the contacts' histories and results back in place (so the caller reads every pair's
  // results at its own index, without a branch on its kind).
  for (int c = 0; c < nc; ++c) {
    const int b = cl[c];
    htsx[b] = ctsx[c], htsy[b] = ctsy[c], htsz[b] = ctsz[c], htst[b] = ctst[c];
    hrsx[b] = crsx[c], hrsy[b] = crsy[c], hrsz[b] = crsz[c], hrst[b] = crst[c];
    o.fx[b] = o.cfx[c], o.fy[b] = o.cfy[c], o.fz[b] = o.cfz[c];
    o.tix[b] = o.ctix[c], o.tiy[b] = o.ctiy[c], o.tiz[b] = o.ctiz[c];
    o.tjx[b] = o.ctjx[c], o.tjy[b] = o.ctjy[c], o.tjz[b] = o.ctjz[c];
  }
}

[[gnu::always_inline]] inline void pairs_impl(const PairArrays& pr, std::uint32_t k0, int n,
                                              double dt, const ParticleArrays& p,
                                              const LawConstants& lc, BlockOut& o) {
  const bool t = lc.mu_t > 0.0, r = lc.rolling == 1, sh = lc.shifted;
  // Without damping regularisation (the default) the full law skips a division; the other
  // combinations keep the general form (fewer instantiations).
  if (t && r && sh && lc.damping_reg_factor == 0.0) {
    lanes<true, true, true, false>(pr, k0, n, dt, p, lc, o);
  } else if (t && r) {
    sh ? lanes<true, true, true, true>(pr, k0, n, dt, p, lc, o)
       : lanes<true, true, false, true>(pr, k0, n, dt, p, lc, o);
  } else if (t) {
    sh ? lanes<true, false, true, true>(pr, k0, n, dt, p, lc, o)
       : lanes<true, false, false, true>(pr, k0, n, dt, p, lc, o);
  } else if (r) {
    sh ? lanes<false, true, true, true>(pr, k0, n, dt, p, lc, o)
       : lanes<false, true, false, true>(pr, k0, n, dt, p, lc, o);
  } else {
    sh ? lanes<false, false, true, true>(pr, k0, n, dt, p, lc, o)
       : lanes<false, false, false, true>(pr, k0, n, dt, p, lc, o);
  }
}

}  // namespace

void set_constants(const std::uint32_t* i, const std::uint32_t* j, const double* r, const double* m,
                   std::size_t lo, std::size_t hi, double* r_eff, double* sqrt_m_eff) {
  for (std::size_t k = lo; k < hi; ++k) {
    const double ri = r[i[k]], rj = r[j[k]], mi = m[i[k]], mj = m[j[k]];
    r_eff[k] = ri * rj / (ri + rj);
    sqrt_m_eff[k] = std::sqrt(mi * mj / (mi + mj));
  }
}

bool supports(const LawConstants& lc) {
  // Not viscous rolling, and no adhesion model with zero surface energy (a range without force).
  return lc.rolling != 2 && (lc.adhesion || lc.range == 0.0);
}

// One function per instruction set (the same inline code; the attribute lets the compiler use
// that set's vectors), and a dispatch on what the processor has.
__attribute__((target("arch=x86-64-v4"))) static void pairs_avx512(
    const PairArrays& pr, std::uint32_t k0, int n, double dt, const ParticleArrays& p,
    const LawConstants& lc, BlockOut& o) {
  pairs_impl(pr, k0, n, dt, p, lc, o);
}
__attribute__((target("arch=x86-64-v3"))) static void pairs_avx2(const PairArrays& pr,
                                                                 std::uint32_t k0, int n, double dt,
                                                                 const ParticleArrays& p,
                                                                 const LawConstants& lc,
                                                                 BlockOut& o) {
  pairs_impl(pr, k0, n, dt, p, lc, o);
}
static void pairs_baseline(const PairArrays& pr, std::uint32_t k0, int n, double dt,
                           const ParticleArrays& p, const LawConstants& lc, BlockOut& o) {
  pairs_impl(pr, k0, n, dt, p, lc, o);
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

void pairs(const PairArrays& pr, std::uint32_t k0, int n, double dt, const ParticleArrays& p,
           const LawConstants& lc, BlockOut& out, Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return pairs_avx512(pr, k0, n, dt, p, lc, out);
    case Isa::avx2:
      return pairs_avx2(pr, k0, n, dt, p, lc, out);
    case Isa::baseline:
      break;
  }
  pairs_baseline(pr, k0, n, dt, p, lc, out);
}

}  // namespace layerscope::dem::batch
