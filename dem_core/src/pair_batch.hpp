#pragma once
/// Vectorised evaluation of a block of listed particle pairs (the simulation's hot loop). A first
/// pass of SIMD lanes takes every pair: it reads the partners' data (structure of arrays), finds
/// the minimum-image separation and the gap, sorts the pair into far, attracting across a gap
/// (0 ≤ gap < range: adhesion only) or in contact (gap < 0) and evaluates the attraction. In the
/// sparse form it also resets the history of every pair not in contact, and the contacts are then
/// packed into lanes of their own, which evaluate the whole contact law with the pair histories;
/// in the dense form (for blocks of pairs that were in contact at the last neighbour build) every
/// lane evaluates the law and keeps the contact's results, or the attraction's and a fresh
/// history. The simulation adds the outputs in pair order.
///
/// Every lane performs exactly the operations of Simulation::separation, n = d·(1/|d|) and
/// kernel::contact in the same order, with no contraction into fused multiply–adds, so the results
/// are bit-identical to the scalar kernel (tests/dem: PairBatch.*) whichever instruction set runs
/// them: the code is compiled for SSE2, AVX2 and AVX-512 and the best the processor has is used.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "layerscope/dem/contact/law.hpp"

namespace layerscope::dem::batch {

/// Pairs per block of lanes (BlockOut and the lanes' block arrays): 256 used 0.5–0.9 % less CPU
/// time than 128 on the seed bench (same-core A/B, AVX-512 and first-generation Zen); smaller
/// blocks used more.
inline constexpr int kBlock = 256;

/// The particle arrays the lanes read (structure of arrays, SI units). Optionally a copy as
/// records, 64-byte aligned, read by the AVX2 and AVX-512 lanes with whole loads instead of
/// gathers: pos4 = (x, y, z, r) and mot8 = (vx, vy, vz, wx, wy, wz, m, 0) per particle; the same
/// values.
struct ParticleArrays {
  const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *r, *m;
  double period_y = 0;  ///< 0: not periodic
  const double* pos4 = nullptr;
  const double* mot8 = nullptr;
};

/// The particles' copy as records for ParticleArrays::pos4 / mot8 in `buf`, 64-byte aligned:
/// aligned_records sizes it for n particles and returns pos4; mot8 = pos4 + mot8_offset(n), also
/// 64-byte aligned (each mot8 record is one cache line).
inline std::size_t mot8_offset(std::size_t n) {
  return 4 * (n + (n & 1));
}
inline double* aligned_records(std::vector<double>& buf, std::size_t n) {
  if (buf.size() != 12 * n + 16) buf.assign(12 * n + 16, 0.0);
  const auto addr = reinterpret_cast<std::uintptr_t>(buf.data());
  return buf.data() + ((64 - addr % 64) % 64) / sizeof(double);
}
[[gnu::always_inline]] inline void set_record(double* __restrict pos4, double* __restrict mot8,
                                              std::size_t i, double x, double y, double z, double r,
                                              double vx, double vy, double vz, double wx, double wy,
                                              double wz, double mass) {
  double* p = pos4 + 4 * i;
  p[0] = x, p[1] = y, p[2] = z, p[3] = r;
  double* m = mot8 + 8 * i;
  m[0] = vx, m[1] = vy, m[2] = vz, m[3] = wx, m[4] = wy, m[5] = wz, m[6] = mass;
}

/// δ − s of a particle for the neighbour-list check: the displacement since the build, its y part
/// to the nearest periodic image as min(|dy|, ||dy| − L|) (no rounding, so it runs in lanes;
/// exact up to |dy| = 1.5 L, an over-estimate beyond), L = ∞ when not periodic.
[[gnu::always_inline]] inline double skin_excess(double x, double y, double z, double x0, double y0,
                                                 double z0, double s, double l) {
  const double ady = std::abs(y - y0);
  const double dy = std::min(ady, std::abs(ady - l));
  const double dx = x - x0, dz = z - z0;
  return std::sqrt(dx * dx + dy * dy + dz * dz) - s;
}

/// Writes the records of particles [lo, hi) from the arrays of p (AVX-512: whole stores).
void write_records(const ParticleArrays& p, std::size_t lo, std::size_t hi, double* pos4,
                   double* mot8);

/// The pair list: partners (i < j) and histories (springs, stick flags as 1.0 / 0.0; the lanes
/// compute R* from the partners' radii, as the scalar kernel, and read sqrt(m*)). live:
/// per pair, 0 only if its history is fresh (the sparse form then leaves it untouched instead of
/// writing a fresh one), updated by the sparse form (1 when in contact, else 0).
struct PairArrays {
  const std::uint32_t *i, *j;
  double *tsx, *tsy, *tsz, *rsx, *rsy, *rsz, *tstick, *rstick;
  std::uint8_t* live;
  /// per pair sqrt(m*) (pair_sqrt_masses: fixed for the pair's life), read by the lanes that
  /// gather from the arrays; the lanes reading records compute it from the records' masses.
  const double* sqrt_m;
};

/// a b / (a + b): R* from the radii and m* from the masses, as the scalar kernel computes them.
[[gnu::always_inline]] inline double reduced(double a, double b) {
  return a * b / (a + b);
}
/// sqrt(m*) of a pair, with the scalar kernel's operations (so the lanes reading it per pair, or
/// computing it from the records, give the same bits).
inline double pair_sqrt_mass(double mi, double mj) {
  return std::sqrt(reduced(mi, mj));
}
/// out[k] = pair_sqrt_mass(m[i[k]], m[j[k]]) for the n pairs.
inline void pair_sqrt_masses(const std::uint32_t* i, const std::uint32_t* j, std::size_t n,
                             const double* m, double* out) {
  for (std::size_t k = 0; k < n; ++k)
    out[k] = pair_sqrt_mass(m[i[k]], m[j[k]]);
}

/// Per pair b of a block: kind (0 far, 1 attracting across a gap, 2 in contact), gap, force on i
/// and torques on i and j (zero when far); cf*, ct*: the contacts' results by packed lane
/// (scratch).
struct BlockOut {
  alignas(64) double kind[kBlock], gap[kBlock];
  alignas(64) double fx[kBlock], fy[kBlock], fz[kBlock];
  alignas(64) double tix[kBlock], tiy[kBlock], tiz[kBlock], tjx[kBlock], tjy[kBlock], tjz[kBlock];
  alignas(64) double cfx[kBlock], cfy[kBlock], cfz[kBlock];
  alignas(64) double ctix[kBlock], ctiy[kBlock], ctiz[kBlock];
  alignas(64) double ctjx[kBlock], ctjy[kBlock], ctjz[kBlock];
};

/// True when the lanes implement the law's options (all but viscous rolling, which runs the
/// scalar kernel).
bool supports(const LawConstants& lc);

/// Instruction sets the lanes are compiled for (x86-64 levels); the results are the same.
enum class Isa { baseline = 0, avx2 = 1, avx512 = 2 };
Isa best_isa();  ///< the best this processor runs
bool available(Isa isa);
const char* name(Isa isa);

/// Evaluates pairs [k0, k0 + n) (n ≤ kBlock) with time step dt into `out[0, n)`. `dense`: the
/// form for pairs mostly in contact (the whole law on every lane, no packing); the results are
/// the same either way.
void pairs(const PairArrays& pr, std::uint32_t k0, int n, double dt, const ParticleArrays& p,
           const LawConstants& lc, BlockOut& out, Isa isa = best_isa(), bool dense = false);

/// A block of wall contacts (planes, roller facets, blade), in lanes: the particle is partner i,
/// the wall partner j with R_j = 0 and m* = m_i, as kernel::contact with ContactGeometry::wall.
/// Per entry: the particle, the unit normal from its centre towards the wall, the gap (below the
/// interaction range), the wall's velocity at the contact and the history (stick flags as 1.0 /
/// 0.0, updated in place); out: the force and torque on the particle. Bit-identical to the
/// scalar kernel, as the pair lanes.
struct WallBlock {
  alignas(64) std::int32_t i[kBlock];
  alignas(64) double nx[kBlock], ny[kBlock], nz[kBlock], gap[kBlock];
  alignas(64) double vx[kBlock], vy[kBlock], vz[kBlock];
  alignas(64) double tsx[kBlock], tsy[kBlock], tsz[kBlock], tst[kBlock];
  alignas(64) double rsx[kBlock], rsy[kBlock], rsz[kBlock], rst[kBlock];
  alignas(64) double fx[kBlock], fy[kBlock], fz[kBlock], tx[kBlock], ty[kBlock], tz[kBlock];
};

/// Evaluates entries [0, n) (n ≤ kBlock) of `w` with time step dt.
void walls(WallBlock& w, int n, double dt, const ParticleArrays& p, const LawConstants& lc,
           Isa isa = best_isa());

/// The walls phase's scan of a block of particles: which may touch a wall or hold a wall history
/// that may be in use (the candidates for the wall tests), and the non-finite guard of the others.
struct WallScan {
  /// positions, radii, forces (pair sums so far), angular velocities
  const double *x, *y, *z, *r, *fx, *fy, *fz, *wx, *wy, *wz;
  const std::uint32_t* touch;  ///< per particle: wall history bits
  const double* plane;         ///< per plane: point, unit normal (6 doubles)
  int planes = 0;
  double range = 0;  ///< a plane is near when the gap x·n − R is not ≥ range (NaN: near)
  bool roller = false, blade = false;  ///< a blade makes every particle a candidate
  double roller_x = 0, roller_z = 0, roller_reach2 = 0;  ///< near: (dx² + dz²) ≤ reach²
};

/// Particles [lo, hi) (hi − lo ≤ 512): the candidates' indices into `cand` in order (returns
/// their count); `nonfinite` = min(nonfinite, the first other particle whose x + y + z + f + ω is
/// not finite).
int wall_candidates(const WallScan& s, std::size_t lo, std::size_t hi, std::uint32_t* cand,
                    std::ptrdiff_t& nonfinite, Isa isa = best_isa());

/// The integrator's particle arrays (velocity Verlet's kicks and drift).
struct KickArrays {
  double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz;
  const double *fx, *fy, *fz, *tx, *ty, *tz, *m, *inertia, *r;
  const double *x0, *y0, *z0, *half_skin;  ///< the skin check (track)
  double period_y = 0;                     ///< 0: not periodic
  double* pos4 = nullptr;                  ///< records written when set (drift)
  double* mot8 = nullptr;
};

/// Particles [lo, hi): `half_kicks` (1 or 2) half kicks v += (h F / m), ω += (h τ / I) with the
/// same forces, then, with `drift`, x += dt v, the records (when pos4 is set) and, with `track`,
/// the largest skin excess into `excess` (a maximum with its value on entry).
void kick(const KickArrays& a, std::size_t lo, std::size_t hi, double h, double dt, int half_kicks,
          bool drift, bool track, double& excess, Isa isa = best_isa());

}  // namespace layerscope::dem::batch
