/// The pair phase: gravity and every listed pair's contact force and torques into the pair-sum
/// records, chunk by chunk in a fixed order (bit-identical for any thread count), with the
/// guard's overlap test (Simulation's class comment has the summation order).
#include <emmintrin.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "layerscope/dem/contact/kernel.hpp"
#include "layerscope/dem/simulation.hpp"
#include "pair_batch.hpp"
#include "simulation_arrays.hpp"

namespace layerscope::dem {

std::size_t Simulation::pair_phase(bool drift_records, std::size_t resorts) {
  const auto t0 = Clock::now();
  const std::size_t n = p_.size();
  const auto np = static_cast<std::ptrdiff_t>(pair_i_.size());
  const auto nchunks = static_cast<std::ptrdiff_t>(chunk_pair_.size()) - 1;
  const std::size_t chunk = chunk_;
  const double lim = settings_.overlap_limit_fraction, lim_min = lim * r_min_;
  std::ptrdiff_t bad = np;  // guard: first pair overlapping beyond the limit, for any thread count
  std::size_t sparse_contacts = 0;  // pairs of the sparse parts found in contact
  // Pair sums go to one record per particle (force and torque together: a partner's update
  // touches one or two lines, not six) or per slot; the particle loop below moves them into the
  // arrays.
  const std::size_t slots = cross_start_.empty() ? 0 : cross_start_.back();
  if (acc_.size() != n + slots + 1) acc_.assign(n + slots + 1, {});
  Acc* acc = acc_.data();
  const auto zero_rec = static_cast<std::uint32_t>(n + slots);  // never written but here
  acc[zero_rec] = {};
  const bool use_batch = settings_.vectorised_pairs && batch::supports(constants_) && !narrow_;
  const batch::PairArrays pr{
      pair_i_.data(),           pair_j_.data(),        histories_.tsx.data(),
      histories_.tsy.data(),    histories_.tsz.data(), histories_.rsx.data(),
      histories_.rsy.data(),    histories_.rsz.data(), histories_.tstick.data(),
      histories_.rstick.data(), pair_live_.data(),     pair_sqrt_m_.data()};
  // The scalar kernel on a block (laws the lanes lack, and vectorised_pairs = false).
  const auto scalar_pairs = [&](std::uint32_t k0, int nb, batch::BlockOut& o) {
    for (int q = 0; q < nb; ++q) {
      const std::uint32_t k = k0 + static_cast<std::uint32_t>(q);
      const std::size_t i = pair_i_[k], j = pair_j_[k];
      const Vec3 d = pair_separation(k);
      const double dist = norm(d);
      const double gap = dist - p_.radius[i] - p_.radius[j];
      o.gap[q] = gap;
      pair_live_[k] = gap < 0.0;
      if (gap >= constants_.range || !(dist > 0)) {
        histories_.set(k, {});
        o.kind[q] = 0.0;
        o.fx[q] = o.fy[q] = o.fz[q] = 0.0;
        o.tix[q] = o.tiy[q] = o.tiz[q] = o.tjx[q] = o.tjy[q] = o.tjz[q] = 0.0;
        continue;
      }
      ContactHistory h = histories_.get(k);
      const ContactGeometry g{d * (1.0 / dist),
                              gap,
                              p_.radius[i],
                              p_.radius[j],
                              p_.mass[i] * p_.mass[j] / (p_.mass[i] + p_.mass[j]),
                              false};
      const ContactKinematics kin{p_.velocity(i), p_.omega(i), p_.velocity(j), p_.omega(j)};
      const auto cc = kernel::contact(g, kin, h, history_dt(), constants_);
      histories_.set(k, h);
      o.kind[q] = gap < 0.0 ? 2.0 : 1.0;
      o.fx[q] = cc.force_i.x, o.fy[q] = cc.force_i.y, o.fz[q] = cc.force_i.z;
      o.tix[q] = cc.torque_i.x, o.tiy[q] = cc.torque_i.y, o.tiz[q] = cc.torque_i.z;
      o.tjx[q] = cc.torque_j.x, o.tjy[q] = cc.torque_j.y, o.tjz[q] = cc.torque_j.z;
    }
  };
  // The lanes read the records on AVX2 and AVX-512 (the same values as the arrays).
  const bool records = uses_records();
  records_valid_ = drift_records && resorts == resorts_;
  if (records && !records_valid_) refresh_records();
  double* const pos4 = records ? batch::aligned_records(records_, n) : nullptr;
  const double* const mot8 = records ? pos4 + batch::mot8_offset(n) : nullptr;
  const batch::ParticleArrays pa = particle_arrays();
  records_valid_ = false;  // the next kick changes the velocities
  const std::array<double*, 8> hist_p{histories_.tsx.data(),    histories_.tsy.data(),
                                      histories_.tsz.data(),    histories_.rsx.data(),
                                      histories_.rsy.data(),    histories_.rsz.data(),
                                      histories_.tstick.data(), histories_.rstick.data()};
  // Pairs, chunk by chunk: gravity first, then the chunk's pairs in order; a pair inside the
  // chunk adds to both partners, one crossing chunks writes partner j's share to its slot. Each
  // thread starts with a run of consecutive chunks of about equal cost (a pair in the dense part
  // costs about 1.7 sparse ones; measured with bench_pair_kernel; spreading runs crowd the
  // contacts into part of the bed) and takes chunks of the others when it is done (Stealing).
  // Chunks are independent (the class comment): which thread runs one does not change the
  // results.
  Stealing chunks(static_cast<std::size_t>(omp_get_max_threads()),
                  static_cast<std::size_t>(nchunks));
#pragma omp parallel reduction(min : bad) reduction(+ : sparse_contacts)
  {
    const int nt = omp_get_num_threads(), t = omp_get_thread_num();
    const auto cost = [&](std::ptrdiff_t c) {
      const auto uc = static_cast<std::size_t>(c);
      return 1.7 * (chunk_split_[uc] - chunk_pair_[uc]) + (chunk_pair_[uc + 1] - chunk_split_[uc]) +
             0.2 * static_cast<double>(chunk);
    };
    double total = 0.0;
    for (std::ptrdiff_t c = 0; c < nchunks; ++c)
      total += cost(c);
    // Thread t: the chunks whose cost midpoint falls in [t, t + 1)·total/nt.
    std::ptrdiff_t c_lo = nchunks, c_hi = nchunks;
    double before = 0.0;
    for (std::ptrdiff_t c = 0; c < nchunks; ++c) {
      const double mid = (before + 0.5 * cost(c)) * nt;
      before += cost(c);
      const int owner = std::min(nt - 1, static_cast<int>(mid / total));
      if (owner == t && c_lo == nchunks) c_lo = c;
      if (owner > t && c_hi == nchunks) c_hi = c;
    }
    if (c_lo == nchunks) c_hi = nchunks;
    chunks.start(t, static_cast<std::size_t>(c_lo), static_cast<std::size_t>(c_hi));
    std::size_t pf_next = 0;  // next record to prefetch
    for (std::ptrdiff_t c = chunks.next(t, nt), prev = -2; c >= 0;
         prev = c, c = chunks.next(t, nt)) {
      if (c != prev + 1) pf_next = static_cast<std::size_t>(c) * chunk;
      const std::size_t lo = static_cast<std::size_t>(c) * chunk, hi = std::min(n, lo + chunk);
      for (std::size_t i = lo; i < hi; ++i) {
        const double m = p_.mass[i];
        store_acc(&acc[i], _mm_set_pd(m * domain_.gravity.y, m * domain_.gravity.x),
                  _mm_set_pd(0.0, m * domain_.gravity.z), _mm_setzero_pd());
      }
      // Blocks of pairs evaluated in SIMD lanes (or by the scalar kernel for a law the lanes
      // lack), then added in pair order.
      const std::uint32_t ksplit = chunk_split_[static_cast<std::size_t>(c)];
      const std::uint32_t kend = chunk_pair_[static_cast<std::size_t>(c) + 1];
      // The chunk's pairs in contact at the last build (dense lanes), then the rest; blocks do not
      // straddle the two parts.
      for (std::uint32_t k0 = chunk_pair_[static_cast<std::size_t>(c)]; k0 < kend;) {
        const bool dense = k0 < ksplit;
        const int nb =
            static_cast<int>(std::min<std::uint32_t>(batch::kBlock, (dense ? ksplit : kend) - k0));
        static thread_local batch::BlockOut o;  // one block's results per thread (L1-sized)
        // The records of the particles ahead of the block's first i (the leading edge of the
        // partners j: their first reads in the step) on their way into the cache.
        if (pos4 != nullptr) {
          const std::size_t want = std::min<std::size_t>(n, pair_i_[k0] + prefetch_ahead_);
          for (; pf_next < want; pf_next += 2) {  // (two records of pos4 per line)
            __builtin_prefetch(pos4 + 4 * pf_next);
            __builtin_prefetch(mot8 + 8 * pf_next);
            if (pf_next + 1 < n) __builtin_prefetch(mot8 + 8 * (pf_next + 1));
          }
        }
        // The dense part's histories two blocks ahead (with the records and the sums, more
        // streams than the hardware prefetcher follows; the sparse part's are rarely read).
        if (const std::uint32_t kp = k0 + 2 * static_cast<std::uint32_t>(batch::kBlock);
            kp < ksplit) {
          for (std::uint32_t a = 0; a < static_cast<std::uint32_t>(batch::kBlock) && kp + a < kend;
               a += 8) {
            for (double* hv : hist_p)
              __builtin_prefetch(hv + kp + a, 1);
          }
        }
        if (use_batch) {
          batch::pairs(pr, k0, nb, dt_, pa, constants_, o, batch::best_isa(), dense);
        } else {
          scalar_pairs(k0, nb, o);
        }
        if (!dense) {
          for (int q = 0; q < nb; ++q)
            sparse_contacts += o.kind[q] == 2.0;
        }
        // In pair order, without a branch: partner i's record (no pair of its run writes it as
        // partner j, as j > i), then partner j's record or slot. A far pair's results are zeros.
        // A slot takes one pair's share: it is written from a zero record instead of read (the
        // same 0 − f; the loop does not wait for its line, last touched in the previous walls
        // phase, to arrive; the zero record is picked by a mask, not a branch: near a chunk's end
        // slots and records alternate unpredictably). Records are read and written as the same
        // three pairs of doubles (load_acc, store_acc), so a read of a record just written gets
        // the stored values forwarded (a read spanning two writes waits for them to reach the
        // cache); the additions are those of the fields, one by one: −f is added as
        // x + (−f) = x − f.
        const std::uint32_t* __restrict pik = pair_i_.data() + k0;
        const std::uint32_t* __restrict ptk = pair_target_.data() + k0;
        const auto n32 = static_cast<std::uint32_t>(n);
        const __m128d neg_lo = _mm_set_pd(0.0, -0.0);  // flips the sign of the low double
        for (int q = 0; q < nb; ++q) {
          // Guard: the smallest radius first (overlaps are tiny; the radii are read only when
          // this conservative test fails).
          if (-o.gap[q] > lim_min) {
            const std::uint32_t k = k0 + static_cast<std::uint32_t>(q);
            if (-o.gap[q] > lim * std::min(p_.radius[pair_i_[k]], p_.radius[pair_j_[k]]))
              bad = std::min(bad, static_cast<std::ptrdiff_t>(k));
          }
          const __m128d f01 = _mm_set_pd(o.fy[q], o.fx[q]);
          const __m128d f2 = _mm_set_sd(o.fz[q]);
          Acc* ai = &acc[pik[q]];
          __m128d a0, a1, a2;
          load_acc(ai, a0, a1, a2);
          store_acc(ai, _mm_add_pd(a0, f01),
                    _mm_add_pd(a1, _mm_unpacklo_pd(f2, _mm_set_sd(o.tix[q]))),
                    _mm_add_pd(a2, _mm_set_pd(o.tiz[q], o.tiy[q])));
          const std::uint32_t tj = ptk[q];
          const std::uint32_t own = 0u - static_cast<std::uint32_t>(tj < n32);  // all ones: j
          load_acc(&acc[(tj & own) | (zero_rec & ~own)], a0, a1, a2);
          store_acc(&acc[tj], _mm_sub_pd(a0, f01),
                    _mm_add_pd(a1, _mm_unpacklo_pd(_mm_xor_pd(f2, neg_lo), _mm_set_sd(o.tjx[q]))),
                    _mm_add_pd(a2, _mm_set_pd(o.tjz[q], o.tjy[q])));
        }
        k0 += static_cast<std::uint32_t>(nb);
      }
    }
  }
  first_bad_pair_ = static_cast<std::size_t>(bad);
  times_.pairs += since(t0);
  return sparse_contacts;
}

}  // namespace layerscope::dem
