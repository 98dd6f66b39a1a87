#pragma once
/// The neighbour build's candidate test between two cells of the packed, cell-ordered copy of
/// the particles: every (a, b) whose spheres, grown by their half-skins, come within the
/// interaction range is appended as the key (min(id) << 32) | max(id). The AVX-512 form tests
/// eight candidates per instruction and packs the hits with a compress, the AVX2 form four with a
/// permutation from a table; they perform the same operations as the scalar form (no fused
/// multiply–adds), so all find the same pairs
/// (tests/dem: PairBatch.ScalarAndVectorisedSimulationsAreBitIdentical compares the lists).
#include <cstddef>
#include <cstdint>

#include "pair_batch.hpp"

namespace layerscope::dem::batch {

/// The packed particles (structure of arrays): position with y wrapped into the period when the
/// period is divided into cells, radius plus half-skin, and the particle's index; each array
/// with kPackedPadding elements after the last particle (read, never counted, by the AVX2 form).
inline constexpr std::size_t kPackedPadding = 4;
struct PackedCells {
  const double *x, *y, *z, *r;
  const std::uint32_t* id;
};

/// Appends to `out` the pairs of a in [a0, a1) and b in [b0, b1) (self: the same cell, b > a
/// only) within r_a + r_b + range, b's y moved by `shift` (and by the nearest period when
/// min_image); returns how many. `out` must have room for (a1 − a0)·(b1 − b0) + 8 keys.
std::size_t cell_pairs(const PackedCells& pk, std::uint32_t a0, std::uint32_t a1, std::uint32_t b0,
                       std::uint32_t b1, bool self, double shift, double range, bool min_image,
                       double ly, std::uint64_t* out, Isa isa = best_isa());

}  // namespace layerscope::dem::batch
