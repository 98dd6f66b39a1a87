#pragma once
/// Vectorised evaluation of particle–particle contacts in blocks (the simulation's hot loop).
/// For a block of listed pairs the simulation fills the partner indices, `separations` computes
/// x_j − x_i (minimum image in y), its length and the gap in SIMD lanes; the simulation sorts the
/// pairs into far ones, ones attracting across a gap (`attractions`) and contacts (`contacts`),
/// whose lanes gather the particles' data themselves, and adds the results in pair order. Every
/// lane performs exactly the operations of kernel::contact in the same order, with no contraction
/// into fused multiply–adds, so the results are bit-identical to the scalar kernel (tests/dem:
/// PairBatch.*) on any x86-64; the code is compiled for SSE2, AVX2 and AVX-512 and the best
/// the processor has is used.
#include <cstdint>

#include "layerscope/dem/contact/law.hpp"

namespace layerscope::dem::batch {

inline constexpr int kBlock = 64;

/// The particle arrays the lanes read (structure of arrays, SI units).
struct ParticleArrays {
  const double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz, *r, *m;
  double period_y = 0;  ///< 0: not periodic
};

struct Block {
  alignas(64) std::int32_t i[kBlock], j[kBlock];
  alignas(64) double dx[kBlock], dy[kBlock], dz[kBlock], dist[kBlock], gap[kBlock];
};

/// Lanes of pairs at a gap in [0, range): adhesion only.
struct Attractions {
  alignas(64) std::int32_t i[kBlock], j[kBlock];
  alignas(64) double dx[kBlock], dy[kBlock], dz[kBlock], dist[kBlock], gap[kBlock];
  alignas(64) double fx[kBlock], fy[kBlock], fz[kBlock];
};

/// Lanes of contacts (gap < 0) with their histories.
struct Contacts {
  alignas(64) std::int32_t i[kBlock], j[kBlock];
  alignas(64) double dx[kBlock], dy[kBlock], dz[kBlock], dist[kBlock], gap[kBlock];
  // History, in and out (stick flags as 1.0 / 0.0).
  alignas(64) double tsx[kBlock], tsy[kBlock], tsz[kBlock], rsx[kBlock], rsy[kBlock], rsz[kBlock];
  alignas(64) double tstick[kBlock], rstick[kBlock];
  // Outputs: force on i, torques on i and j.
  alignas(64) double fx[kBlock], fy[kBlock], fz[kBlock];
  alignas(64) double tix[kBlock], tiy[kBlock], tiz[kBlock], tjx[kBlock], tjy[kBlock], tjz[kBlock];
};

/// True when `contacts` implements the law's options (everything but viscous rolling).
bool supports(const LawConstants& lc);

/// Instruction sets the lanes are compiled for (x86-64 levels); the results are the same.
enum class Isa { baseline = 0, avx2 = 1, avx512 = 2 };
Isa best_isa();  ///< the best this processor runs
bool available(Isa isa);
const char* name(Isa isa);

/// Separation, distance and gap of pairs [0, n) of `b` (Simulation::separation's arithmetic).
void separations(Block& b, int n, const ParticleArrays& p, Isa isa = best_isa());
/// Adhesion forces of lanes [0, n) (all with 0 ≤ gap < range).
void attractions(Attractions& a, int n, const ParticleArrays& p, const LawConstants& lc,
                 Isa isa = best_isa());
/// Evaluates contacts [0, n) of `c` (all with gap < 0) with time step dt.
void contacts(Contacts& c, int n, double dt, const ParticleArrays& p, const LawConstants& lc,
              Isa isa = best_isa());

}  // namespace layerscope::dem::batch
