// Compiled with -fno-math-errno -fno-trapping-math -ffp-contract=off (dem_core/CMakeLists.txt):
// the first two let square roots and divisions under a condition be vectorised, the third keeps
// every clone's rounding identical to the scalar kernel's.
#include "pair_batch.hpp"

#include <immintrin.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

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

/// The law's constants in locals (stores through the arrays could otherwise alias them).
/// Without adhesion the pull-off is 0 (adds +0, as the scalar kernel's untouched zero); without
/// the tension cut-off the cap is +∞; not periodic, a huge period leaves dy exactly as it is
/// (dy − L·nearbyint(dy/L) = dy − 0).
struct Locals {
  double four_pi_gamma, a6, g0, range, damping, reg_factor, f_n_max, k_n, k_t, k_r, mu_t, mu_r,
      inv_k_t, inv_k_r, ly, inv_ly, dt;
};
[[gnu::always_inline]] inline Locals locals(const LawConstants& lc, double period_y, double dt) {
  const double ly = period_y > 0 ? period_y : 1e290;
  return {lc.adhesion ? lc.four_pi_gamma : 0.0,
          lc.hamaker_over_6,
          lc.g0,
          lc.range,
          lc.damping_per_sqrt_m,
          lc.damping_reg_factor,
          lc.tension_cutoff ? 0.0 : std::numeric_limits<double>::infinity(),
          lc.k_n,
          lc.k_t,
          lc.k_r,
          lc.mu_t,
          lc.mu_r,
          lc.inv_k_t,
          lc.inv_k_r,
          ly,
          1.0 / ly,
          dt};
}

/// Simulation::separation, the distance, the gap and the attraction across a gap, on one lane.
template <bool Shifted>
[[gnu::always_inline]] inline void geometry(const Locals& L, double xi, double yi, double zi,
                                            double ri, double xj, double yj, double zj, double rj,
                                            double r_eff, double& nx, double& ny, double& nz,
                                            double& gap, double& dist, double& f_att) {
  const double dx = xj - xi, dz = zj - zi;
  const double dy0 = yj - yi;
  const double dy = dy0 - L.ly * std::nearbyint(dy0 * L.inv_ly);
  dist = std::sqrt(dx * dx + dy * dy + dz * dz);
  gap = dist - ri - rj;
  const double inv_dist = 1.0 / dist;
  nx = dx * inv_dist, ny = dy * inv_dist, nz = dz * inv_dist;
  // Across a gap: the shifted curve A R*/(6 (g + g0)²), or unshifted the plateau F_po up to g0
  // and A R*/(6 g²) beyond.
  if constexpr (Shifted) {
    f_att = L.a6 * r_eff / ((gap + L.g0) * (gap + L.g0));
  } else {
    f_att = gap >= L.g0 ? L.a6 * r_eff / (gap * gap) : L.four_pi_gamma * r_eff;
  }
}

/// kernel::contact in contact (gap < 0), on one lane: force on i, torques on i and j, the
/// histories updated in place.
template <bool Tangential, bool Rolling, bool Regularised, bool Wall = false>
[[gnu::always_inline]] inline void contact_law(
    const Locals& L, double nx, double ny, double nz, double gap, double r_eff, double ri,
    double rj, double sqrt_m, double vix, double viy, double viz, double wix, double wiy,
    double wiz, double vjx, double vjy, double vjz, double wjx, double wjy, double wjz, double& tsx,
    double& tsy, double& tsz, double& tst, double& rsx, double& rsy, double& rsz, double& rst,
    double& fx, double& fy, double& fz, double& tix, double& tiy, double& tiz, double& tjx,
    double& tjy, double& tjz) {
  // The pull-off force 4πγR*, then the springs.
  const double f_ad = L.four_pi_gamma * r_eff;
  fx = 0.0 + nx * f_ad, fy = 0.0 + ny * f_ad, fz = 0.0 + nz * f_ad;
  // Lever arms and relative velocity at the contact point.
  const double a = ri + 0.5 * gap, bj = -(rj + 0.5 * gap);
  const double rcix = nx * a, rciy = ny * a, rciz = nz * a;
  const double rcjx = nx * bj, rcjy = ny * bj, rcjz = nz * bj;
  const double vrx = (vix + (wiy * rciz - wiz * rciy)) - (vjx + (wjy * rcjz - wjz * rcjy));
  const double vry = (viy + (wiz * rcix - wix * rciz)) - (vjy + (wjz * rcjx - wjx * rcjz));
  const double vrz = (viz + (wix * rciy - wiy * rcix)) - (vjz + (wjx * rcjy - wjy * rcjx));
  const double v_n = vrx * nx + vry * ny + vrz * nz;
  const double vtx = vrx - nx * v_n, vty = vry - ny * v_n, vtz = vrz - nz * v_n;
  // Normal spring and damping.
  const double d_n = L.damping * sqrt_m;
  double f_n;
  if constexpr (Regularised) {
    const double lim = L.reg_factor * (rj < ri ? rj : ri);
    const double s_reg = -gap < lim ? -gap / lim : 1.0;
    f_n = L.k_n * gap - d_n * v_n * s_reg;
  } else {
    f_n = L.k_n * gap - d_n * v_n;  // s_reg = 1 exactly: the same bits without the division
  }
  f_n = L.f_n_max < f_n ? L.f_n_max : f_n;  // std::min(f_n, 0.0) with the cut-off
  fx = fx + nx * f_n, fy = fy + ny * f_n, fz = fz + nz * f_n;
  const double limit_n = std::abs(f_n);
  tix = 0.0, tiy = 0.0, tiz = 0.0, tjx = 0.0, tjy = 0.0, tjz = 0.0;
  // Tangential spring–dashpot with Coulomb cap (history kept when the slot is off).
  if constexpr (Tangential) {
    double ftx, fty, ftz;
    capped_spring(tsx, tsy, tsz, tst, nx, ny, nz, vtx, vty, vtz, L.k_t, L.inv_k_t, d_n,
                  L.mu_t * limit_n, L.dt, ftx, fty, ftz);
    fx = fx + ftx, fy = fy + fty, fz = fz + ftz;
    tix = tix + (rciy * ftz - rciz * fty);
    tiy = tiy + (rciz * ftx - rcix * ftz);
    tiz = tiz + (rcix * fty - rciy * ftx);
    tjx = tjx + (fty * rcjz - ftz * rcjy);
    tjy = tjy + (ftz * rcjx - ftx * rcjz);
    tjz = tjz + (ftx * rcjy - fty * rcjx);
  }
  // Rolling resistance, Coulomb type.
  if constexpr (Rolling) {
    double r_r, vx, vy, vz;
    if constexpr (Wall) {  // r_r = R_i + g, v_r = −r_r (ω_i × n)
      r_r = ri + gap;
      const double m = -r_r;
      vx = m * (wiy * nz - wiz * ny), vy = m * (wiz * nx - wix * nz),
      vz = m * (wix * ny - wiy * nx);
    } else {
      r_r = (ri + 0.5 * gap) * (rj + 0.5 * gap) / (ri + rj + gap);
      const double ux = wjx - wix, uy = wjy - wiy, uz = wjz - wiz;
      vx = (uy * nz - uz * ny) * r_r, vy = (uz * nx - ux * nz) * r_r,
      vz = (ux * ny - uy * nx) * r_r;
    }
    double frx, fry, frz;
    capped_spring(rsx, rsy, rsz, rst, nx, ny, nz, vx, vy, vz, L.k_r, L.inv_k_r, d_n,
                  L.mu_r * limit_n, L.dt, frx, fry, frz);
    const double mx = (fry * nz - frz * ny) * r_r, my = (frz * nx - frx * nz) * r_r,
                 mz = (frx * ny - fry * nx) * r_r;
    tix = tix + mx, tiy = tiy + my, tiz = tiz + mz;
    tjx = tjx - mx, tjy = tjy - my, tjz = tjz - mz;
  }
}

/// The block's arrays as restrict-qualified locals (stores through them could otherwise alias
/// the structs holding them); pair arrays from k0 on, indexed by lane.
#define LS_POSITIONS                                                               \
  const double* __restrict px = p.x, * __restrict py = p.y, * __restrict pz = p.z; \
  const double* __restrict pr_ = p.r
#define LS_MOTION                                                                        \
  const double* __restrict pvx = p.vx, * __restrict pvy = p.vy, * __restrict pvz = p.vz; \
  const double* __restrict pwx = p.wx, * __restrict pwy = p.wy, * __restrict pwz = p.wz
#define LS_PAIRS                                                               \
  const std::uint32_t* __restrict pi = pr.i + k0, * __restrict pj = pr.j + k0; \
  double* __restrict htsx = pr.tsx + k0, * __restrict htsy = pr.tsy + k0;      \
  double* __restrict htsz = pr.tsz + k0, * __restrict hrsx = pr.rsx + k0;      \
  double* __restrict hrsy = pr.rsy + k0, * __restrict hrsz = pr.rsz + k0;      \
  double* __restrict htst = pr.tstick + k0, * __restrict hrst = pr.rstick + k0

/// AVX-512: the 4 doubles at rec + stride·idx[q] (records of the particles' copy, ParticleArrays::
/// pos4 / mot8) for q < n into a[q], b[q], c[q], d[q]: 8 records per step, loaded whole and
/// transposed (fewer loads than 4 gathers of 8 lanes); the values are copied, not computed.
// GCC 12 warns about its own intrinsics (_mm512_undefined_pd in their headers).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("arch=x86-64-v4"), noinline)) void transposed(
    const double* __restrict rec, std::size_t stride, const std::uint32_t* __restrict idx, int n,
    double* __restrict a, double* __restrict b, double* __restrict c, double* __restrict d) {
  const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
  const __m512i hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  int q = 0;
  for (; q + 8 <= n; q += 8) {
    __m512d h[4];  // records q + k (low half) and q + k + 4 (high half)
    for (int k = 0; k < 4; ++k) {
      h[k] = _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(rec + stride * idx[q + k])),
                                _mm256_loadu_pd(rec + stride * idx[q + k + 4]), 1);
    }
    const __m512d t0 = _mm512_unpacklo_pd(h[0], h[1]), t1 = _mm512_unpackhi_pd(h[0], h[1]);
    const __m512d t2 = _mm512_unpacklo_pd(h[2], h[3]), t3 = _mm512_unpackhi_pd(h[2], h[3]);
    _mm512_storeu_pd(a + q, _mm512_permutex2var_pd(t0, lo, t2));
    _mm512_storeu_pd(c + q, _mm512_permutex2var_pd(t0, hi, t2));
    _mm512_storeu_pd(b + q, _mm512_permutex2var_pd(t1, lo, t3));
    _mm512_storeu_pd(d + q, _mm512_permutex2var_pd(t1, hi, t3));
  }
  for (; q < n; ++q) {
    const double* r = rec + stride * idx[q];
    a[q] = r[0], b[q] = r[1], c[q] = r[2], d[q] = r[3];
  }
}

/// AVX2: as transposed, 4 records per step (loaded whole, transposed in two shuffles per pair of
/// outputs; on first-generation Zen, AVX2's 4-lane gathers are slow and the lanes read the records
/// with 2–5 % less CPU time in all).
__attribute__((target("arch=x86-64-v3"), noinline)) void transposed_avx2(
    const double* __restrict rec, std::size_t stride, const std::uint32_t* __restrict idx, int n,
    double* __restrict a, double* __restrict b, double* __restrict c, double* __restrict d) {
  int q = 0;
  for (; q + 4 <= n; q += 4) {
    const __m256d r0 = _mm256_loadu_pd(rec + stride * idx[q]);
    const __m256d r1 = _mm256_loadu_pd(rec + stride * idx[q + 1]);
    const __m256d r2 = _mm256_loadu_pd(rec + stride * idx[q + 2]);
    const __m256d r3 = _mm256_loadu_pd(rec + stride * idx[q + 3]);
    // (r0[0], r1[0], r0[2], r1[2]), (r0[1], r1[1], r0[3], r1[3]), the same of r2 and r3; then
    // their 128-bit halves put together.
    const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
    const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
    _mm256_storeu_pd(a + q, _mm256_permute2f128_pd(t0, t2, 0x20));
    _mm256_storeu_pd(b + q, _mm256_permute2f128_pd(t1, t3, 0x20));
    _mm256_storeu_pd(c + q, _mm256_permute2f128_pd(t0, t2, 0x31));
    _mm256_storeu_pd(d + q, _mm256_permute2f128_pd(t1, t3, 0x31));
  }
  for (; q < n; ++q) {
    const double* r = rec + stride * idx[q];
    a[q] = r[0], b[q] = r[1], c[q] = r[2], d[q] = r[3];
  }
}

/// How the lanes read the partners' data: gathers from the arrays, or the records transposed by
/// AVX-512 or AVX2 (the same values).
enum PartnerReads : int { kArrays = 0, kRecords512 = 1, kRecords256 = 2 };
template <int A>
[[gnu::always_inline]] inline void records(const double* __restrict rec, std::size_t stride,
                                           const std::uint32_t* __restrict idx, int n,
                                           double* __restrict a, double* __restrict b,
                                           double* __restrict c, double* __restrict d) {
  if constexpr (A == kRecords512) {
    transposed(rec, stride, idx, n, a, b, c, d);
  } else {
    transposed_avx2(rec, stride, idx, n, a, b, c, d);
  }
}

/// AVX-512: the position records (x, y, z, r) at rec + 4 i for particles [lo, hi), 8 particles
/// per step written as 4 whole lines of two records (rec 64-byte aligned, lo even).
__attribute__((target("arch=x86-64-v4"), noinline)) void store_pos4(
    double* __restrict rec, std::size_t lo, std::size_t hi, const double* __restrict x,
    const double* __restrict y, const double* __restrict z, const double* __restrict r) {
  const __m512i even = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
  const __m512i odd = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
  std::size_t i = lo;
  for (; i + 8 <= hi; i += 8) {
    const __m512d vx = _mm512_loadu_pd(x + i), vy = _mm512_loadu_pd(y + i);
    const __m512d vz = _mm512_loadu_pd(z + i), vr = _mm512_loadu_pd(r + i);
    // (x, y) and (z, r) of particles 0, 2, 4, 6 (t0, t2) and 1, 3, 5, 7 (t1, t3); then whole
    // records of particles (0, 2 | 4, 6) and (1, 3 | 5, 7); then lines of consecutive particles.
    const __m512d t0 = _mm512_unpacklo_pd(vx, vy), t1 = _mm512_unpackhi_pd(vx, vy);
    const __m512d t2 = _mm512_unpacklo_pd(vz, vr), t3 = _mm512_unpackhi_pd(vz, vr);
    const __m512d e02 = _mm512_permutex2var_pd(t0, even, t2);  // records 0, 2
    const __m512d e13 = _mm512_permutex2var_pd(t1, even, t3);  // records 1, 3
    const __m512d e46 = _mm512_permutex2var_pd(t0, odd, t2);   // records 4, 6
    const __m512d e57 = _mm512_permutex2var_pd(t1, odd, t3);   // records 5, 7
    double* out = rec + 4 * i;
    _mm512_storeu_pd(out, _mm512_shuffle_f64x2(e02, e13, 0x44));
    _mm512_storeu_pd(out + 8, _mm512_shuffle_f64x2(e02, e13, 0xEE));
    _mm512_storeu_pd(out + 16, _mm512_shuffle_f64x2(e46, e57, 0x44));
    _mm512_storeu_pd(out + 24, _mm512_shuffle_f64x2(e46, e57, 0xEE));
  }
  for (; i < hi; ++i) {
    double* o = rec + 4 * i;
    o[0] = x[i], o[1] = y[i], o[2] = z[i], o[3] = r[i];
  }
}

/// AVX-512: the records of 8 doubles (a..g[i], 0) at rec + 8 i for particles [lo, hi), 8 particles
/// per step, each record written whole (one cache line when rec is 64-byte aligned: no line is
/// written twice, in halves, as two passes of half records would).
__attribute__((target("arch=x86-64-v4"), noinline)) void store_records8(
    double* __restrict rec, std::size_t lo, std::size_t hi, const double* __restrict a,
    const double* __restrict b, const double* __restrict c, const double* __restrict d,
    const double* __restrict e, const double* __restrict f, const double* __restrict g) {
  const __m512i lo_i = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
  const __m512i hi_i = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  std::size_t i = lo;
  for (; i + 8 <= hi; i += 8) {
    const __m512d z = _mm512_setzero_pd();
    const __m512d va = _mm512_loadu_pd(a + i), vb = _mm512_loadu_pd(b + i);
    const __m512d vc = _mm512_loadu_pd(c + i), vd = _mm512_loadu_pd(d + i);
    const __m512d ve = _mm512_loadu_pd(e + i), vf = _mm512_loadu_pd(f + i);
    const __m512d vg = _mm512_loadu_pd(g + i);
    // Pairs of fields per particle (particles 0, 2, 4, 6 in lo, 1, 3, 5, 7 in hi), then quarters
    // of records (particles k and k + 4 in the low and high halves), then whole records.
    const __m512d ab0 = _mm512_unpacklo_pd(va, vb), ab1 = _mm512_unpackhi_pd(va, vb);
    const __m512d cd0 = _mm512_unpacklo_pd(vc, vd), cd1 = _mm512_unpackhi_pd(vc, vd);
    const __m512d ef0 = _mm512_unpacklo_pd(ve, vf), ef1 = _mm512_unpackhi_pd(ve, vf);
    const __m512d g0 = _mm512_unpacklo_pd(vg, z), g1 = _mm512_unpackhi_pd(vg, z);
    // First halves (a..d) and second halves (e..g, 0) of particles (k, k + 4), k = 0..3.
    const __m512d h1[4] = {
        _mm512_permutex2var_pd(ab0, lo_i, cd0), _mm512_permutex2var_pd(ab1, lo_i, cd1),
        _mm512_permutex2var_pd(ab0, hi_i, cd0), _mm512_permutex2var_pd(ab1, hi_i, cd1)};
    const __m512d h2[4] = {
        _mm512_permutex2var_pd(ef0, lo_i, g0), _mm512_permutex2var_pd(ef1, lo_i, g1),
        _mm512_permutex2var_pd(ef0, hi_i, g0), _mm512_permutex2var_pd(ef1, hi_i, g1)};
    for (int k = 0; k < 4; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      _mm512_storeu_pd(rec + 8 * (i + kk), _mm512_shuffle_f64x2(h1[k], h2[k], 0x44));
      _mm512_storeu_pd(rec + 8 * (i + kk + 4), _mm512_shuffle_f64x2(h1[k], h2[k], 0xEE));
    }
  }
  for (; i < hi; ++i) {
    double* r = rec + 8 * i;
    r[0] = a[i], r[1] = b[i], r[2] = c[i], r[3] = d[i], r[4] = e[i], r[5] = f[i], r[6] = g[i];
    r[7] = 0.0;
  }
}
#pragma GCC diagnostic pop

/// The first pass of lanes over every pair: geometry, kind, the attraction across a gap
/// (results of the pairs not in contact; the dense form keeps them in the contact arrays), fresh
/// histories for those of them whose history may be in use (Fresh; the dense form writes them
/// itself), the live flags (Fresh); the normals and R* kept.
template <bool Shifted, bool Fresh, int Aos>
[[gnu::always_inline]] inline void first_pass(const Locals& L, const PairArrays& pr,
                                              std::uint32_t k0, int n, const ParticleArrays& p,
                                              BlockOut& o, double* __restrict snx,
                                              double* __restrict sny, double* __restrict snz,
                                              double* __restrict sreff, double* __restrict sri,
                                              double* __restrict srj) {
  LS_POSITIONS;
  LS_PAIRS;
  std::uint8_t* __restrict plive = pr.live + k0;
  // Aos: the partners' positions from the records, transposed into the block, and their radii
  // straight into the radii kept for the law.
  alignas(64) double axi[Aos ? kBlock : 1], ayi[Aos ? kBlock : 1], azi[Aos ? kBlock : 1];
  alignas(64) double axj[Aos ? kBlock : 1], ayj[Aos ? kBlock : 1], azj[Aos ? kBlock : 1];
  if constexpr (Aos) {
    records<Aos>(p.pos4, 4, pi, n, axi, ayi, azi, sri);
    records<Aos>(p.pos4, 4, pj, n, axj, ayj, azj, srj);
  }
  // The attraction's forces: the results (Fresh: the sparse form), or for the dense form, which
  // writes every result itself, kept in the contact arrays.
  double* __restrict afx = Fresh ? o.fx : o.cfx, * __restrict afy = Fresh ? o.fy : o.cfy;
  double* __restrict afz = Fresh ? o.fz : o.cfz;
#pragma omp simd
  for (int b = 0; b < n; ++b) {
    // Signed indices: the gathers sign-extend (fewer than 2³¹ particles).
    const auto i = static_cast<std::int32_t>(pi[b]), j = static_cast<std::int32_t>(pj[b]);
    const double ri = Aos ? sri[b] : pr_[i], rj = Aos ? srj[b] : pr_[j];
    const double r_eff = reduced(ri, rj);
    double nx, ny, nz, gap, dist, f_att;
    geometry<Shifted>(L, Aos ? axi[b] : px[i], Aos ? ayi[b] : py[i], Aos ? azi[b] : pz[i], ri,
                      Aos ? axj[b] : px[j], Aos ? ayj[b] : py[j], Aos ? azj[b] : pz[j], rj, r_eff,
                      nx, ny, nz, gap, dist, f_att);
    if constexpr (!Aos) sri[b] = ri, srj[b] = rj;
    const bool far = gap >= L.range || !(dist > 0);
    const bool touch = !far && gap < 0.0;
    snx[b] = nx, sny[b] = ny, snz[b] = nz, sreff[b] = r_eff;
    o.kind[b] = far ? 0.0 : touch ? 2.0 : 1.0;
    o.gap[b] = gap;
    afx[b] = far ? 0.0 : 0.0 + nx * f_att;
    afy[b] = far ? 0.0 : 0.0 + ny * f_att;
    afz[b] = far ? 0.0 : 0.0 + nz * f_att;
    if constexpr (Fresh) {
      o.tix[b] = 0.0, o.tiy[b] = 0.0, o.tiz[b] = 0.0;
      o.tjx[b] = 0.0, o.tjy[b] = 0.0, o.tjz[b] = 0.0;
    }
  }
  // Fresh histories where one may be in use and the pair is not in contact (rare: a history
  // known to be fresh is neither read nor written); the live flags (a loop of its own: bytes in
  // the lanes' loop would set its vector length).
  if constexpr (Fresh) {
    for (int b = 0; b < n; ++b) {
      const bool touch = o.kind[b] == 2.0;
      if (!touch && plive[b] != 0) {
        htsx[b] = 0.0, htsy[b] = 0.0, htsz[b] = 0.0, htst[b] = 1.0;
        hrsx[b] = 0.0, hrsy[b] = 0.0, hrsz[b] = 0.0, hrst[b] = 1.0;
      }
      plive[b] = touch;
    }
  }
}

/// One block in either form, after a first pass of lanes over every pair (geometry, kind,
/// attraction across a gap; the normals, R* and radii kept for the law):
/// - sparse, for pairs mostly not in contact: the contacts packed, the law in lanes of contacts
///   only, the results put back at their pairs (the first pass leaves fresh histories for the
///   pairs not in contact);
/// - dense, for pairs mostly in contact (those in contact at the last neighbour build): the whole
///   law on every lane, keeping per lane the contact's results or the attraction's and a fresh
///   history (no packing; the pair's own data read contiguously).
template <bool Dense, bool Tangential, bool Rolling, bool Shifted, bool Regularised,
          int Aos = kArrays>
[[gnu::always_inline]] inline void form(const PairArrays& pr, std::uint32_t k0, int n, double dt,
                                        const ParticleArrays& p, const LawConstants& lc,
                                        BlockOut& o) {
  const Locals L = locals(lc, p.period_y, dt);
  LS_MOTION;
  LS_PAIRS;
  const double* __restrict psqm = pr.sqrt_m + k0;
  // Pass 1, every pair.
  alignas(64) double snx[kBlock], sny[kBlock], snz[kBlock], sreff[kBlock], sri[kBlock], srj[kBlock];
  first_pass<Shifted, !Dense, Aos>(L, pr, k0, n, p, o, snx, sny, snz, sreff, sri, srj);
  // Aos: the velocities and spins of the partners of the lanes (every pair in the dense form, the
  // packed contacts in the sparse one) from the records, transposed into the block.
  constexpr int kA = Aos ? kBlock : 1;
  // Aos: sqrt(m*) from the masses in the records (the same operations as pair_sqrt_mass), not
  // read per pair: the records' lines are read anyway, the per-pair stream is not.
  alignas(64) double mvix[kA], mviy[kA], mviz[kA], mwix[kA], mwiy[kA], mwiz[kA], mmi[kA], mpad[kA];
  alignas(64) double mvjx[kA], mvjy[kA], mvjz[kA], mwjx[kA], mwjy[kA], mwjz[kA], mmj[kA];
  const auto motion = [&](const std::uint32_t* ii, const std::uint32_t* jj, int m) {
    if constexpr (Aos) {
      records<Aos>(p.mot8, 8, ii, m, mvix, mviy, mviz, mwix);
      records<Aos>(p.mot8 + 4, 8, ii, m, mwiy, mwiz, mmi, mpad);
      records<Aos>(p.mot8, 8, jj, m, mvjx, mvjy, mvjz, mwjx);
      records<Aos>(p.mot8 + 4, 8, jj, m, mwjy, mwjz, mmj, mpad);
    } else {
      (void)ii, (void)jj, (void)m;
    }
  };
  // (Through pointers: gathers from the arrays themselves are not recognised.)
  const double* __restrict gnx = snx, * __restrict gny = sny, * __restrict gnz = snz;
  const double* __restrict ggap = o.gap, * __restrict greff = sreff;
  const double* __restrict gri = sri, * __restrict grj = srj;
  if constexpr (Dense) {
    const double* __restrict gkind = o.kind;
    // Every result written whole, the attraction's kept by the first pass or the contact's (a
    // select, not a store of the contacts only: GCC makes that an AVX2 masked store, which costs
    // more on first-generation Zen, 1-2 % of the CPU time in all).
    const double* __restrict afx = o.cfx, * __restrict afy = o.cfy, * __restrict afz = o.cfz;
    double* __restrict ofx = o.fx, * __restrict ofy = o.fy, * __restrict ofz = o.fz;
    double* __restrict otix = o.tix, * __restrict otiy = o.tiy, * __restrict otiz = o.tiz;
    double* __restrict otjx = o.tjx, * __restrict otjy = o.tjy, * __restrict otjz = o.tjz;
    motion(pi, pj, n);
#pragma omp simd
    for (int b = 0; b < n; ++b) {
      const auto i = static_cast<std::int32_t>(pi[b]), j = static_cast<std::int32_t>(pj[b]);
      const double nx = gnx[b], ny = gny[b], nz = gnz[b], kind = gkind[b];
      const bool touch = kind == 2.0;
      double tsx = htsx[b], tsy = htsy[b], tsz = htsz[b], tst = htst[b];
      double rsx = hrsx[b], rsy = hrsy[b], rsz = hrsz[b], rst = hrst[b];
      double fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz;
      contact_law<Tangential, Rolling, Regularised>(
          L, nx, ny, nz, ggap[b], sreff[b], gri[b], grj[b],
          Aos ? std::sqrt(reduced(mmi[b], mmj[b])) : psqm[b], Aos ? mvix[b] : pvx[i],
          Aos ? mviy[b] : pvy[i], Aos ? mviz[b] : pvz[i], Aos ? mwix[b] : pwx[i],
          Aos ? mwiy[b] : pwy[i], Aos ? mwiz[b] : pwz[i], Aos ? mvjx[b] : pvx[j],
          Aos ? mvjy[b] : pvy[j], Aos ? mvjz[b] : pvz[j], Aos ? mwjx[b] : pwx[j],
          Aos ? mwjy[b] : pwy[j], Aos ? mwjz[b] : pwz[j], tsx, tsy, tsz, tst, rsx, rsy, rsz, rst,
          fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz);
      // Fresh histories for the other lanes; the first pass left their results.
      htsx[b] = touch ? tsx : 0.0, htsy[b] = touch ? tsy : 0.0;
      htsz[b] = touch ? tsz : 0.0, htst[b] = touch ? tst : 1.0;
      hrsx[b] = touch ? rsx : 0.0, hrsy[b] = touch ? rsy : 0.0;
      hrsz[b] = touch ? rsz : 0.0, hrst[b] = touch ? rst : 1.0;
      ofx[b] = touch ? fx : afx[b], ofy[b] = touch ? fy : afy[b], ofz[b] = touch ? fz : afz[b];
      otix[b] = touch ? tix : 0.0, otiy[b] = touch ? tiy : 0.0, otiz[b] = touch ? tiz : 0.0;
      otjx[b] = touch ? tjx : 0.0, otjy[b] = touch ? tjy : 0.0, otjz[b] = touch ? tjz : 0.0;
    }
  } else {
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
    if constexpr (Aos) {
      alignas(64) std::uint32_t ci[kBlock], cj[kBlock];
      for (int c = 0; c < n_lanes; ++c)
        ci[c] = pi[cl[c]], cj[c] = pj[cl[c]];
      motion(ci, cj, n_lanes);
    }
    // Pass 3, the contacts: the law, results by lane.
    alignas(64) double ctsx[kBlock], ctsy[kBlock], ctsz[kBlock], ctst[kBlock];
    alignas(64) double crsx[kBlock], crsy[kBlock], crsz[kBlock], crst[kBlock];
    const std::int32_t* __restrict lanes_b = cl;
#pragma omp simd
    for (int c = 0; c < n_lanes; ++c) {
      const std::int32_t b = lanes_b[c];
      const auto i = static_cast<std::int32_t>(pi[b]), j = static_cast<std::int32_t>(pj[b]);
      double tsx = htsx[b], tsy = htsy[b], tsz = htsz[b], tst = htst[b];
      double rsx = hrsx[b], rsy = hrsy[b], rsz = hrsz[b], rst = hrst[b];
      double fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz;
      contact_law<Tangential, Rolling, Regularised>(
          L, gnx[b], gny[b], gnz[b], ggap[b], greff[b], gri[b], grj[b],
          Aos ? std::sqrt(reduced(mmi[c], mmj[c])) : psqm[b], Aos ? mvix[c] : pvx[i],
          Aos ? mviy[c] : pvy[i], Aos ? mviz[c] : pvz[i], Aos ? mwix[c] : pwx[i],
          Aos ? mwiy[c] : pwy[i], Aos ? mwiz[c] : pwz[i], Aos ? mvjx[c] : pvx[j],
          Aos ? mvjy[c] : pvy[j], Aos ? mvjz[c] : pvz[j], Aos ? mwjx[c] : pwx[j],
          Aos ? mwjy[c] : pwy[j], Aos ? mwjz[c] : pwz[j], tsx, tsy, tsz, tst, rsx, rsy, rsz, rst,
          fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz);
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
}

/// Wall contacts, every lane through the whole law (most entries are in contact), keeping the
/// contact's results or, across a gap, the attraction's and a fresh history.
template <bool Tangential, bool Rolling, bool Shifted>
[[gnu::always_inline]] inline void wall_lanes(WallBlock& w, int n, double dt,
                                              const ParticleArrays& p, const LawConstants& lc) {
  const Locals L = locals(lc, p.period_y, dt);
  LS_MOTION;
  const double* __restrict pr_ = p.r, * __restrict pm = p.m;
  const std::int32_t* __restrict wi = w.i;
  const double* __restrict wnx = w.nx, * __restrict wny = w.ny, * __restrict wnz = w.nz;
  const double* __restrict wgap = w.gap, * __restrict wvx = w.vx, * __restrict wvy = w.vy;
  const double* __restrict wvz = w.vz;
  double* __restrict htsx = w.tsx, * __restrict htsy = w.tsy, * __restrict htsz = w.tsz;
  double* __restrict htst = w.tst, * __restrict hrsx = w.rsx, * __restrict hrsy = w.rsy;
  double* __restrict hrsz = w.rsz, * __restrict hrst = w.rst;
  double* __restrict ofx = w.fx, * __restrict ofy = w.fy, * __restrict ofz = w.fz;
  double* __restrict otx = w.tx, * __restrict oty = w.ty, * __restrict otz = w.tz;
#pragma omp simd
  for (int b = 0; b < n; ++b) {
    const std::int32_t i = wi[b];
    const double ri = pr_[i], gap = wgap[b], nx = wnx[b], ny = wny[b], nz = wnz[b];
    const double sqrt_m = std::sqrt(pm[i]);
    const bool touch = gap < 0.0;
    // Across a gap (0 ≤ g < range): the attraction with R* = R_i, as geometry().
    double f_att;
    if constexpr (Shifted) {
      f_att = L.a6 * ri / ((gap + L.g0) * (gap + L.g0));
    } else {
      f_att = gap >= L.g0 ? L.a6 * ri / (gap * gap) : L.four_pi_gamma * ri;
    }
    double tsx = htsx[b], tsy = htsy[b], tsz = htsz[b], tst = htst[b];
    double rsx = hrsx[b], rsy = hrsy[b], rsz = hrsz[b], rst = hrst[b];
    double fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz;
    contact_law<Tangential, Rolling, false, true>(
        L, nx, ny, nz, gap, ri, ri, 0.0, sqrt_m, pvx[i], pvy[i], pvz[i], pwx[i], pwy[i], pwz[i],
        wvx[b], wvy[b], wvz[b], 0.0, 0.0, 0.0, tsx, tsy, tsz, tst, rsx, rsy, rsz, rst, fx, fy, fz,
        tix, tiy, tiz, tjx, tjy, tjz);
    htsx[b] = touch ? tsx : 0.0, htsy[b] = touch ? tsy : 0.0;
    htsz[b] = touch ? tsz : 0.0, htst[b] = touch ? tst : 1.0;
    hrsx[b] = touch ? rsx : 0.0, hrsy[b] = touch ? rsy : 0.0;
    hrsz[b] = touch ? rsz : 0.0, hrst[b] = touch ? rst : 1.0;
    ofx[b] = touch ? fx : 0.0 + nx * f_att, ofy[b] = touch ? fy : 0.0 + ny * f_att;
    ofz[b] = touch ? fz : 0.0 + nz * f_att;
    otx[b] = touch ? tix : 0.0, oty[b] = touch ? tiy : 0.0, otz[b] = touch ? tiz : 0.0;
  }
}

[[gnu::always_inline]] inline void walls_impl(WallBlock& w, int n, double dt,
                                              const ParticleArrays& p, const LawConstants& lc) {
  const bool t = lc.mu_t > 0.0, r = lc.rolling == RollingKind::coulomb, sh = lc.shifted;
  if (t && r) {
    sh ? wall_lanes<true, true, true>(w, n, dt, p, lc)
       : wall_lanes<true, true, false>(w, n, dt, p, lc);
  } else if (t) {
    sh ? wall_lanes<true, false, true>(w, n, dt, p, lc)
       : wall_lanes<true, false, false>(w, n, dt, p, lc);
  } else if (r) {
    sh ? wall_lanes<false, true, true>(w, n, dt, p, lc)
       : wall_lanes<false, true, false>(w, n, dt, p, lc);
  } else {
    sh ? wall_lanes<false, false, true>(w, n, dt, p, lc)
       : wall_lanes<false, false, false>(w, n, dt, p, lc);
  }
}

template <bool Dense, int Aos = kArrays>
[[gnu::always_inline]] inline void pairs_impl(const PairArrays& pr, std::uint32_t k0, int n,
                                              double dt, const ParticleArrays& p,
                                              const LawConstants& lc, BlockOut& o) {
  const bool t = lc.mu_t > 0.0, r = lc.rolling == RollingKind::coulomb, sh = lc.shifted;
  // Without damping regularisation (the default) the full law skips a division; the other
  // combinations keep the general form (fewer instantiations). Aos (the records, AVX-512 or AVX2):
  // the default law only.
  if (t && r && sh && lc.damping_reg_factor == 0.0) {
    form<Dense, true, true, true, false, Aos>(pr, k0, n, dt, p, lc, o);
  } else if (t && r) {
    sh ? form<Dense, true, true, true, true>(pr, k0, n, dt, p, lc, o)
       : form<Dense, true, true, false, true>(pr, k0, n, dt, p, lc, o);
  } else if (t) {
    sh ? form<Dense, true, false, true, true>(pr, k0, n, dt, p, lc, o)
       : form<Dense, true, false, false, true>(pr, k0, n, dt, p, lc, o);
  } else if (r) {
    sh ? form<Dense, false, true, true, true>(pr, k0, n, dt, p, lc, o)
       : form<Dense, false, true, false, true>(pr, k0, n, dt, p, lc, o);
  } else {
    sh ? form<Dense, false, false, true, true>(pr, k0, n, dt, p, lc, o)
       : form<Dense, false, false, false, true>(pr, k0, n, dt, p, lc, o);
  }
}

}  // namespace

namespace {
template <int Kicks, bool Drift, bool Track>
[[gnu::always_inline]] inline void kick_impl(const KickArrays& a, std::size_t lo, std::size_t hi,
                                             double h, double dt, double& excess) {
  double* __restrict vx = a.vx, * __restrict vy = a.vy, * __restrict vz = a.vz;
  double* __restrict wx = a.wx, * __restrict wy = a.wy, * __restrict wz = a.wz;
  double* __restrict x = a.x, * __restrict y = a.y, * __restrict z = a.z;
  const double* __restrict fx = a.fx, * __restrict fy = a.fy, * __restrict fz = a.fz;
  const double* __restrict tx = a.tx, * __restrict ty = a.ty, * __restrict tz = a.tz;
  const double* __restrict m = a.m, * __restrict in = a.inertia;
  const double* __restrict x0 = a.x0, * __restrict y0 = a.y0, * __restrict z0 = a.z0;
  const double* __restrict s = a.half_skin;
  const double l = a.period_y > 0 ? a.period_y : std::numeric_limits<double>::infinity();
  double e1 = excess;
#pragma omp simd reduction(max : e1)
  for (std::size_t i = lo; i < hi; ++i) {
    const double im = 1.0 / m[i], iI = 1.0 / in[i];
    const double ax = h * fx[i] * im, ay = h * fy[i] * im, az = h * fz[i] * im;
    const double bx = h * tx[i] * iI, by = h * ty[i] * iI, bz = h * tz[i] * iI;
    double ux = vx[i] + ax, uy = vy[i] + ay, uz = vz[i] + az;
    double ox = wx[i] + bx, oy = wy[i] + by, oz = wz[i] + bz;
    if constexpr (Kicks == 2) {  // the second half kick of a step and the next step's first
      ux = ux + ax, uy = uy + ay, uz = uz + az;
      ox = ox + bx, oy = oy + by, oz = oz + bz;
    }
    vx[i] = ux, vy[i] = uy, vz[i] = uz, wx[i] = ox, wy[i] = oy, wz[i] = oz;
    if constexpr (Drift) {
      const double xn = x[i] + dt * ux, yn = y[i] + dt * uy, zn = z[i] + dt * uz;
      x[i] = xn, y[i] = yn, z[i] = zn;
      if constexpr (Track) {
        const double e = skin_excess(xn, yn, zn, x0[i], y0[i], z0[i], s[i], l);
        e1 = e1 < e ? e : e1;
      }
    }
  }
  excess = e1;
  if constexpr (Drift) {
    if (a.pos4 != nullptr) {
      const ParticleArrays p{a.x,  a.y,  a.z, a.vx, a.vy, a.vz,    a.wx,
                             a.wy, a.wz, a.r, a.m,  0.0,  nullptr, nullptr};
      write_records(p, lo, hi, a.pos4, a.mot8);
    }
  }
}

[[gnu::always_inline]] inline void kick_dispatch(const KickArrays& a, std::size_t lo,
                                                 std::size_t hi, double h, double dt,
                                                 int half_kicks, bool drift, bool track,
                                                 double& e) {
  if (!drift) return kick_impl<1, false, false>(a, lo, hi, h, dt, e);
  if (half_kicks == 2) {
    track ? kick_impl<2, true, true>(a, lo, hi, h, dt, e)
          : kick_impl<2, true, false>(a, lo, hi, h, dt, e);
  } else {
    track ? kick_impl<1, true, true>(a, lo, hi, h, dt, e)
          : kick_impl<1, true, false>(a, lo, hi, h, dt, e);
  }
}
}  // namespace

namespace {
/// wall_candidates: the near flags in lanes (planes one at a time), then the guard and the
/// candidates in order.
[[gnu::always_inline]] inline int candidates_impl(const WallScan& s, std::size_t lo, std::size_t hi,
                                                  std::uint32_t* cand, std::ptrdiff_t& nonfinite) {
  const int n = static_cast<int>(hi - lo);
  const double* __restrict x = s.x + lo, * __restrict y = s.y + lo, * __restrict z = s.z + lo;
  const double* __restrict r = s.r + lo;
  alignas(64) std::uint8_t near[512];
  const std::uint32_t* __restrict touch = s.touch + lo;
  const bool blade = s.blade;
#pragma omp simd
  for (int q = 0; q < n; ++q)
    near[q] = touch[q] != 0 || blade;
  const double range = s.range;
  for (int w = 0; w < s.planes; ++w) {
    const double* pl = s.plane + 6 * w;
    const double p0 = pl[0], p1 = pl[1], p2 = pl[2], n0 = pl[3], n1 = pl[4], n2 = pl[5];
#pragma omp simd
    for (int q = 0; q < n; ++q) {
      const double gap = ((x[q] - p0) * n0 + (y[q] - p1) * n1 + (z[q] - p2) * n2) - r[q];
      near[q] |= !(gap >= range);
    }
  }
  if (s.roller) {
    const double cx = s.roller_x, cz = s.roller_z, reach2 = s.roller_reach2;
#pragma omp simd
    for (int q = 0; q < n; ++q) {
      const double dx = x[q] - cx, dz = z[q] - cz;
      near[q] |= dx * dx + dz * dz <= reach2;
    }
  }
  // The guard for the particles without wall contacts: any non-finite sum in lanes (isfinite as
  // |v| ≤ max: false for NaN), and only then the first one not near.
  // (A NaN angular velocity of a particle without contacts changes no force or position until
  // its next contact: it is tested too.)
  const double* __restrict fx = s.fx + lo, * __restrict fy = s.fy + lo, * __restrict fz = s.fz + lo;
  const double* __restrict wx = s.wx + lo, * __restrict wy = s.wy + lo, * __restrict wz = s.wz + lo;
  const auto sum = [=](int q) {
    return x[q] + y[q] + z[q] + fx[q] + fy[q] + fz[q] + (wx[q] + wy[q] + wz[q]);
  };
  int bad = 0;
#pragma omp simd reduction(| : bad)
  for (int q = 0; q < n; ++q)
    bad |= !(std::abs(sum(q)) <= std::numeric_limits<double>::max());
  if (bad) {
    for (int q = 0; q < n; ++q) {
      const double v = sum(q);
      if (!near[q] && !std::isfinite(v)) {
        nonfinite = std::min(nonfinite, static_cast<std::ptrdiff_t>(lo) + q);
        break;
      }
    }
  }
  // The candidates in order, eight flags at a time (most are 0).
  for (int q = n; q < (n + 7) / 8 * 8; ++q)
    near[q] = 0;
  int nc = 0;
  for (int q0 = 0; q0 < n; q0 += 8) {
    std::uint64_t word;
    std::memcpy(&word, near + q0, 8);
    if (word == 0) continue;
    for (int q = q0; q < q0 + 8; ++q) {
      cand[nc] = static_cast<std::uint32_t>(lo) + static_cast<std::uint32_t>(q);
      nc += near[q];
    }
  }
  return nc;
}
}  // namespace

__attribute__((target("arch=x86-64-v4"))) static int candidates_avx512(const WallScan& s,
                                                                       std::size_t lo,
                                                                       std::size_t hi,
                                                                       std::uint32_t* cand,
                                                                       std::ptrdiff_t& nonfinite) {
  return candidates_impl(s, lo, hi, cand, nonfinite);
}
__attribute__((target("arch=x86-64-v3"))) static int candidates_avx2(const WallScan& s,
                                                                     std::size_t lo, std::size_t hi,
                                                                     std::uint32_t* cand,
                                                                     std::ptrdiff_t& nonfinite) {
  return candidates_impl(s, lo, hi, cand, nonfinite);
}

int wall_candidates(const WallScan& s, std::size_t lo, std::size_t hi, std::uint32_t* cand,
                    std::ptrdiff_t& nonfinite, Isa isa) {
  if (hi < lo || hi - lo > 512) throw std::length_error("wall_candidates: more than 512 particles");
  switch (isa) {
    case Isa::avx512:
      return candidates_avx512(s, lo, hi, cand, nonfinite);
    case Isa::avx2:
      return candidates_avx2(s, lo, hi, cand, nonfinite);
    case Isa::baseline:
      break;
  }
  return candidates_impl(s, lo, hi, cand, nonfinite);
}

__attribute__((target("arch=x86-64-v4"))) static void kick_avx512(const KickArrays& a,
                                                                  std::size_t lo, std::size_t hi,
                                                                  double h, double dt,
                                                                  int half_kicks, bool drift,
                                                                  bool track, double& e) {
  kick_dispatch(a, lo, hi, h, dt, half_kicks, drift, track, e);
}
__attribute__((target("arch=x86-64-v3"))) static void kick_avx2(const KickArrays& a, std::size_t lo,
                                                                std::size_t hi, double h, double dt,
                                                                int half_kicks, bool drift,
                                                                bool track, double& e) {
  kick_dispatch(a, lo, hi, h, dt, half_kicks, drift, track, e);
}

void kick(const KickArrays& a, std::size_t lo, std::size_t hi, double h, double dt, int half_kicks,
          bool drift, bool track, double& excess, Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return kick_avx512(a, lo, hi, h, dt, half_kicks, drift, track, excess);
    case Isa::avx2:
      return kick_avx2(a, lo, hi, h, dt, half_kicks, drift, track, excess);
    case Isa::baseline:
      break;
  }
  kick_dispatch(a, lo, hi, h, dt, half_kicks, drift, track, excess);
}

void write_records(const ParticleArrays& p, std::size_t lo, std::size_t hi, double* pos4,
                   double* mot8) {
  if (best_isa() == Isa::avx512) {
    store_pos4(pos4, lo, hi, p.x, p.y, p.z, p.r);
    store_records8(mot8, lo, hi, p.vx, p.vy, p.vz, p.wx, p.wy, p.wz, p.m);
    return;
  }
  for (std::size_t i = lo; i < hi; ++i)
    set_record(pos4, mot8, i, p.x[i], p.y[i], p.z[i], p.r[i], p.vx[i], p.vy[i], p.vz[i], p.wx[i],
               p.wy[i], p.wz[i], p.m[i]);
}

bool supports(const LawConstants& lc) {
  // The rolling models the lanes implement (any other, such as viscous rolling, runs in the scalar
  // kernel), 4C's tangential and lever-arm choices, and no range without adhesion (the law never
  // gives one: an adhesion model with zero surface energy has no range).
  const bool rolling = lc.rolling == RollingKind::none || lc.rolling == RollingKind::coulomb;
  // The LAMMPS-compatible tangential and lever-arm options run in the scalar kernel.
  const bool options4c = lc.damping_ratio_t == 1.0 && !lc.history_always && !lc.lever_radius;
  return rolling && options4c && (lc.adhesion || lc.range == 0.0);
}

// One function per instruction set (the same inline code; the attribute lets the compiler use
// that set's vectors), and a dispatch on what the processor has. The AVX-512 and AVX2 forms are
// scheduled before register allocation (GCC's -fschedule-insns with -fsched-pressure, for these
// two functions only; instruction order only, the same bits).
// AVX-512: 3.2–3.3 % less CPU time in all on an AMD EPYC of family 25 model 17 (same-core A/B of
// bench_dem_seed).
__attribute__((target("arch=x86-64-v4"), optimize("schedule-insns", "sched-pressure"))) static void
pairs_avx512(const PairArrays& pr, std::uint32_t k0, int n, double dt, const ParticleArrays& p,
             const LawConstants& lc, BlockOut& o, bool dense) {
  if (p.pos4 != nullptr && p.mot8 != nullptr) {
    dense ? pairs_impl<true, kRecords512>(pr, k0, n, dt, p, lc, o)
          : pairs_impl<false, kRecords512>(pr, k0, n, dt, p, lc, o);
  } else {
    dense ? pairs_impl<true>(pr, k0, n, dt, p, lc, o) : pairs_impl<false>(pr, k0, n, dt, p, lc, o);
  }
}
// AVX2: on first-generation Zen one iteration of the law, about 500 instructions of 256 bits in
// two halves each, is more than the reorder buffer holds, so its chains of divisions and square
// roots run one after another unless independent work is moved in between: 7–9 % less CPU time in
// all (same-core A/B of bench_dem_seed).
__attribute__((target("arch=x86-64-v3"), optimize("schedule-insns", "sched-pressure"))) static void
pairs_avx2(const PairArrays& pr, std::uint32_t k0, int n, double dt, const ParticleArrays& p,
           const LawConstants& lc, BlockOut& o, bool dense) {
  if (p.pos4 != nullptr && p.mot8 != nullptr) {
    dense ? pairs_impl<true, kRecords256>(pr, k0, n, dt, p, lc, o)
          : pairs_impl<false, kRecords256>(pr, k0, n, dt, p, lc, o);
  } else {
    dense ? pairs_impl<true>(pr, k0, n, dt, p, lc, o) : pairs_impl<false>(pr, k0, n, dt, p, lc, o);
  }
}
static void pairs_baseline(const PairArrays& pr, std::uint32_t k0, int n, double dt,
                           const ParticleArrays& p, const LawConstants& lc, BlockOut& o,
                           bool dense) {
  dense ? pairs_impl<true>(pr, k0, n, dt, p, lc, o) : pairs_impl<false>(pr, k0, n, dt, p, lc, o);
}

__attribute__((target("arch=x86-64-v4"))) static void walls_avx512(WallBlock& w, int n, double dt,
                                                                   const ParticleArrays& p,
                                                                   const LawConstants& lc) {
  walls_impl(w, n, dt, p, lc);
}
__attribute__((target("arch=x86-64-v3"))) static void walls_avx2(WallBlock& w, int n, double dt,
                                                                 const ParticleArrays& p,
                                                                 const LawConstants& lc) {
  walls_impl(w, n, dt, p, lc);
}
static void walls_baseline(WallBlock& w, int n, double dt, const ParticleArrays& p,
                           const LawConstants& lc) {
  walls_impl(w, n, dt, p, lc);
}

void walls(WallBlock& w, int n, double dt, const ParticleArrays& p, const LawConstants& lc,
           Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return walls_avx512(w, n, dt, p, lc);
    case Isa::avx2:
      return walls_avx2(w, n, dt, p, lc);
    case Isa::baseline:
      break;
  }
  walls_baseline(w, n, dt, p, lc);
}

Isa best_isa() {
  static const Isa best = [] {
    __builtin_cpu_init();
#if defined(__clang__)  // clang 14 knows the features, not the x86-64-v3/v4 level names
    const bool v3 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
                    __builtin_cpu_supports("bmi2");
    const bool v4 = v3 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                    __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
                    __builtin_cpu_supports("avx512vl");
#else
    const bool v4 = __builtin_cpu_supports("x86-64-v4"), v3 = __builtin_cpu_supports("x86-64-v3");
#endif
    if (v4) return Isa::avx512;
    if (v3) return Isa::avx2;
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
           const LawConstants& lc, BlockOut& out, Isa isa, bool dense) {
  switch (isa) {
    case Isa::avx512:
      return pairs_avx512(pr, k0, n, dt, p, lc, out, dense);
    case Isa::avx2:
      return pairs_avx2(pr, k0, n, dt, p, lc, out, dense);
    case Isa::baseline:
      break;
  }
  pairs_baseline(pr, k0, n, dt, p, lc, out, dense);
}

}  // namespace layerscope::dem::batch
