// Compiled with -ffp-contract=off (dem_core/CMakeLists.txt): both forms round alike.
#include "cell_pairs.hpp"

#include <immintrin.h>

#include <cmath>
#include <cstdint>

namespace layerscope::dem::batch {

namespace {

// Written by hand: no Debian library offers a compressing cell-pair search.
std::size_t cell_pairs_scalar(const PackedCells& pk, std::uint32_t a0, std::uint32_t a1,
                              std::uint32_t b0, std::uint32_t b1, bool self, double shift,
                              double range, bool min_image, double ly, std::uint64_t* out) {
  std::size_t cnt = 0;
  for (std::uint32_t a = a0; a < a1; ++a) {
    const double ax = pk.x[a], ay = pk.y[a], az = pk.z[a], ar = pk.r[a];
    const std::uint32_t ia = pk.id[a];
    // Appended without a branch (in range or not is a coin toss for the predictor): every
    // candidate is written, the count advances only for a hit.
    for (std::uint32_t b = self ? a + 1 : b0; b < b1; ++b) {
      double dy = pk.y[b] + shift - ay;
      if (min_image) dy -= ly * std::nearbyint(dy / ly);
      const double dx = pk.x[b] - ax, dz = pk.z[b] - az, cut = ar + pk.r[b] + range;
      const std::uint32_t ib = pk.id[b];
      const std::uint64_t lo = ia < ib ? ia : ib, hi = ia < ib ? ib : ia;
      out[cnt] = lo << 32 | hi;
      cnt += dx * dx + dy * dy + dz * dz < cut * cut;
    }
  }
  return cnt;
}

// GCC 12's AVX-512 intrinsics start from _mm512_undefined_*(), which -Wmaybe-uninitialized
// reports inside every caller; the values are never read.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("arch=x86-64-v4"))) std::size_t cell_pairs_avx512(
    const PackedCells& pk, std::uint32_t a0, std::uint32_t a1, std::uint32_t b0, std::uint32_t b1,
    bool self, double shift, double range, bool min_image, double ly, std::uint64_t* out) {
  std::size_t cnt = 0;
  const __m512d vshift = _mm512_set1_pd(shift), vrange = _mm512_set1_pd(range);
  const __m512d vly = _mm512_set1_pd(ly);
  for (std::uint32_t a = a0; a < a1; ++a) {
    const __m512d ax = _mm512_set1_pd(pk.x[a]), ay = _mm512_set1_pd(pk.y[a]);
    const __m512d az = _mm512_set1_pd(pk.z[a]), ar = _mm512_set1_pd(pk.r[a]);
    const __m256i ia = _mm256_set1_epi32(static_cast<int>(pk.id[a]));
    for (std::uint32_t b = self ? a + 1 : b0; b < b1; b += 8) {
      const std::uint32_t left = b1 - b;
      const __mmask8 m = left >= 8 ? __mmask8{0xff} : static_cast<__mmask8>((1u << left) - 1);
      const __m512d bx = _mm512_maskz_loadu_pd(m, pk.x + b),
                    by = _mm512_maskz_loadu_pd(m, pk.y + b);
      const __m512d bz = _mm512_maskz_loadu_pd(m, pk.z + b),
                    br = _mm512_maskz_loadu_pd(m, pk.r + b);
      // The scalar form's operations, in its order.
      __m512d dy = _mm512_sub_pd(_mm512_add_pd(by, vshift), ay);
      if (min_image) {
        const __m512d k = _mm512_roundscale_pd(_mm512_div_pd(dy, vly),
                                               _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
        dy = _mm512_sub_pd(dy, _mm512_mul_pd(vly, k));
      }
      const __m512d dx = _mm512_sub_pd(bx, ax), dz = _mm512_sub_pd(bz, az);
      const __m512d cut = _mm512_add_pd(_mm512_add_pd(ar, br), vrange);
      const __m512d d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
                                       _mm512_mul_pd(dz, dz));
      const __mmask8 hit = _mm512_mask_cmp_pd_mask(m, d2, _mm512_mul_pd(cut, cut), _CMP_LT_OQ);
      const __m256i ib = _mm256_maskz_loadu_epi32(m, pk.id + b);
      const __m512i lo = _mm512_cvtepu32_epi64(_mm256_min_epu32(ia, ib));
      const __m512i hi = _mm512_cvtepu32_epi64(_mm256_max_epu32(ia, ib));
      const __m512i key = _mm512_or_si512(_mm512_slli_epi64(lo, 32), hi);
      // Packed in a register and stored whole (a compress straight to memory is slow on some
      // processors); the slack of 8 keys takes the unused tail.
      _mm512_storeu_si512(out + cnt, _mm512_maskz_compress_epi64(hit, key));
      cnt += static_cast<std::size_t>(__builtin_popcount(hit));
    }
  }
  return cnt;
}
#pragma GCC diagnostic pop

/// For each 4-bit hit mask: the 32-bit lanes that pack the hit keys (two lanes each) to the
/// front of a vector of four 64-bit keys (AVX2 has no compress).
struct Pack4 {
  alignas(32) std::int32_t lane[16][8];
};
constexpr Pack4 make_pack4() {
  Pack4 p{};
  for (int m = 0; m < 16; ++m) {
    int o = 0;
    for (int k = 0; k < 4; ++k) {
      if ((m >> k) & 1) p.lane[m][o++] = 2 * k, p.lane[m][o++] = 2 * k + 1;
    }
  }
  return p;
}
constexpr Pack4 kPack4 = make_pack4();

// A step of the AVX2 form from b < b1 reads up to b + 3: at most 3 elements past the last particle.
static_assert(kPackedPadding >= 3);

/// AVX2: the AVX-512 form with four candidates per instruction and a table for the packing.
__attribute__((target("arch=x86-64-v3"))) std::size_t cell_pairs_avx2(
    const PackedCells& pk, std::uint32_t a0, std::uint32_t a1, std::uint32_t b0, std::uint32_t b1,
    bool self, double shift, double range, bool min_image, double ly, std::uint64_t* out) {
  std::size_t cnt = 0;
  const __m256d vshift = _mm256_set1_pd(shift), vrange = _mm256_set1_pd(range);
  const __m256d vly = _mm256_set1_pd(ly);
  const __m256i lane = _mm256_setr_epi64x(0, 1, 2, 3);
  for (std::uint32_t a = a0; a < a1; ++a) {
    const __m256d ax = _mm256_set1_pd(pk.x[a]), ay = _mm256_set1_pd(pk.y[a]);
    const __m256d az = _mm256_set1_pd(pk.z[a]), ar = _mm256_set1_pd(pk.r[a]);
    const __m128i ia = _mm_set1_epi32(static_cast<int>(pk.id[a]));
    for (std::uint32_t b = self ? a + 1 : b0; b < b1; b += 4) {
      const std::uint32_t left = b1 - b;
      // Lanes below `left` count (the arrays' kPackedPadding: plain loads, which are faster than
      // masked ones on AMD's processors).
      const __m256i m = _mm256_cmpgt_epi64(_mm256_set1_epi64x(left), lane);
      const __m256d bx = _mm256_loadu_pd(pk.x + b), by = _mm256_loadu_pd(pk.y + b);
      const __m256d bz = _mm256_loadu_pd(pk.z + b), br = _mm256_loadu_pd(pk.r + b);
      // The scalar form's operations, in its order.
      __m256d dy = _mm256_sub_pd(_mm256_add_pd(by, vshift), ay);
      if (min_image) {
        const __m256d k =
            _mm256_round_pd(_mm256_div_pd(dy, vly), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
        dy = _mm256_sub_pd(dy, _mm256_mul_pd(vly, k));
      }
      const __m256d dx = _mm256_sub_pd(bx, ax), dz = _mm256_sub_pd(bz, az);
      const __m256d cut = _mm256_add_pd(_mm256_add_pd(ar, br), vrange);
      const __m256d d2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                                       _mm256_mul_pd(dz, dz));
      const __m256d hit = _mm256_and_pd(_mm256_cmp_pd(d2, _mm256_mul_pd(cut, cut), _CMP_LT_OQ),
                                        _mm256_castsi256_pd(m));
      const int bits = _mm256_movemask_pd(hit);
      const __m128i ib = _mm_loadu_si128(reinterpret_cast<const __m128i*>(pk.id + b));
      const __m256i lo = _mm256_cvtepu32_epi64(_mm_min_epu32(ia, ib));
      const __m256i hi = _mm256_cvtepu32_epi64(_mm_max_epu32(ia, ib));
      const __m256i key = _mm256_or_si256(_mm256_slli_epi64(lo, 32), hi);
      // Packed in a register and stored whole; the slack of 8 keys takes the unused tail.
      const __m256i perm = _mm256_load_si256(reinterpret_cast<const __m256i*>(kPack4.lane[bits]));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + cnt),
                          _mm256_permutevar8x32_epi32(key, perm));
      cnt += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(bits)));
    }
  }
  return cnt;
}

}  // namespace

std::size_t cell_pairs(const PackedCells& pk, std::uint32_t a0, std::uint32_t a1, std::uint32_t b0,
                       std::uint32_t b1, bool self, double shift, double range, bool min_image,
                       double ly, std::uint64_t* out, Isa isa) {
  if (isa == Isa::avx512)
    return cell_pairs_avx512(pk, a0, a1, b0, b1, self, shift, range, min_image, ly, out);
  if (isa == Isa::avx2)
    return cell_pairs_avx2(pk, a0, a1, b0, b1, self, shift, range, min_image, ly, out);
  return cell_pairs_scalar(pk, a0, a1, b0, b1, self, shift, range, min_image, ly, out);
}

}  // namespace layerscope::dem::batch
