#pragma once
/// Vectorised evaluation of a block of listed particle pairs (the simulation's hot loop). A first
/// pass of SIMD lanes takes every pair: it reads the partners' data (structure of arrays), finds
/// the minimum-image separation and the gap, sorts the pair into far, attracting across a gap
/// (0 ≤ gap < range: adhesion only) or in contact (gap < 0), evaluates the attraction and resets
/// the history of every pair not in contact. The contacts are then packed into lanes of their
/// own, which evaluate the whole contact law with the pair histories. The simulation adds the
/// outputs in pair order.
///
/// Every lane performs exactly the operations of Simulation::separation, n = d·(1/|d|) and
/// kernel::contact in the same order, with no contraction into fused multiply–adds, so the results
/// are bit-identical to the scalar kernel (tests/dem: PairBatch.*) whichever instruction set runs
/// them: the code is compiled for SSE2, AVX2 and AVX-512 and the best the processor has is used.
#include <cstdint>

#include "layerscope/dem/contact/law.hpp"

namespace layerscope::dem::batch {

inline constexpr int kBlock = 64;

/// The particle arrays the lanes read (structure of arrays, SI units).
struct ParticleArrays {
  const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *r, *m;
  double period_y = 0;  ///< 0: not periodic
};

/// The pair list: partners (i < j) and histories (springs, stick flags as 1.0 / 0.0).
struct PairArrays {
  const std::uint32_t *i, *j;
  double *tsx, *tsy, *tsz, *rsx, *rsy, *rsz, *tstick, *rstick;
};

/// Per pair b of a block: kind (0 far, 1 attracting across a gap, 2 in contact) and gap. The
/// force on i and the torques on i and j of a pair not in contact are at b (zero when far); a
/// contact's are at its lane, lane[b] (−1 for the others): the lanes are packed contacts.
struct BlockOut {
  alignas(64) double kind[kBlock], gap[kBlock];
  alignas(64) double fx[kBlock], fy[kBlock], fz[kBlock];
  alignas(64) double tix[kBlock], tiy[kBlock], tiz[kBlock], tjx[kBlock], tjy[kBlock], tjz[kBlock];
  alignas(64) std::int32_t lane[kBlock];
  alignas(64) double cfx[kBlock], cfy[kBlock], cfz[kBlock];
  alignas(64) double ctix[kBlock], ctiy[kBlock], ctiz[kBlock];
  alignas(64) double ctjx[kBlock], ctjy[kBlock], ctjz[kBlock];
  /// Force on i and torques on i and j of pair b, whatever its kind.
  void get(int b, double f[3], double ti[3], double tj[3]) const {
    const int l = lane[b];
    if (l >= 0) {
      f[0] = cfx[l], f[1] = cfy[l], f[2] = cfz[l];
      ti[0] = ctix[l], ti[1] = ctiy[l], ti[2] = ctiz[l];
      tj[0] = ctjx[l], tj[1] = ctjy[l], tj[2] = ctjz[l];
    } else {
      f[0] = fx[b], f[1] = fy[b], f[2] = fz[b];
      ti[0] = tix[b], ti[1] = tiy[b], ti[2] = tiz[b];
      tj[0] = tjx[b], tj[1] = tjy[b], tj[2] = tjz[b];
    }
  }
};

/// True when the lanes implement the law's options (all but viscous rolling and an adhesion
/// model with zero surface energy; those run the scalar kernel).
bool supports(const LawConstants& lc);

/// Instruction sets the lanes are compiled for (x86-64 levels); the results are the same.
enum class Isa { baseline = 0, avx2 = 1, avx512 = 2 };
Isa best_isa();  ///< the best this processor runs
bool available(Isa isa);
const char* name(Isa isa);

/// Evaluates pairs [k0, k0 + n) (n ≤ kBlock) with time step dt into `out[0, n)`.
void pairs(const PairArrays& pr, std::uint32_t k0, int n, double dt, const ParticleArrays& p,
           const LawConstants& lc, BlockOut& out, Isa isa = best_isa());

}  // namespace layerscope::dem::batch
