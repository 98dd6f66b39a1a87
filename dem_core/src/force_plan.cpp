/// The force plan: the pair list split into chunks of particles (the unit of the fixed summation
/// order), each chunk's pairs in contact first (the dense lanes) and the rest after, the slots of
/// the pairs that cross chunks, and the re-split between builds.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"
#include "pair_batch.hpp"
#include "simulation_arrays.hpp"

namespace layerscope::dem {

namespace {
/// A pair history as the lanes store it (springs, stick flags as 1.0 / 0.0) is in use: not a
/// fresh one.
bool in_use(double tsx, double tsy, double tsz, double rsx, double rsy, double rsz, double tst,
            double rst) {
  return tst == 0.0 || rst == 0.0 || tsx != 0.0 || tsy != 0.0 || tsz != 0.0 || rsx != 0.0 ||
         rsy != 0.0 || rsz != 0.0;
}

/// A spring component holding −0 (a re-sort's sign change of a zero spring).
bool negative_zero(double tsx, double tsy, double tsz, double rsx, double rsy, double rsz) {
  return std::signbit(tsx) || std::signbit(tsy) || std::signbit(tsz) || std::signbit(rsx) ||
         std::signbit(rsy) || std::signbit(rsz);
}
}  // namespace

void Simulation::build_force_plan(const std::vector<std::uint32_t>* src) {
  // The list is in (i, j) order and is split here, or already split (split_, from a
  // checkpoint) at the given points. With src (a build), pair k's history is the current
  // history src[k] (kFresh: a fresh one), gathered here straight into the split order.
  const std::size_t n = p_.size(), np = pair_i_.size();
  // Automatic: about 24 chunks (a dozen per thread on two cores, balanced however the pairs
  // fall), of 256 to 4096 particles. The size depends on the particle count only.
  chunk_ = settings_.force_chunk_particles > 0 ? settings_.force_chunk_particles
                                               : std::clamp<std::size_t>((n + 23) / 24, 256, 4096);
  const std::size_t chunk = chunk_;
  const std::size_t nchunks = (n + chunk - 1) / chunk;
  // A checkpoint's split saved with another chunk size: the list back in (i, j) order first.
  if (split_ && (split_chunk_ != chunk || chunk_split_.size() != nchunks)) sort_pairs_by_key();
  chunk_pair_.assign(nchunks + 1, 0);
  std::size_t k = 0;
  for (std::size_t c = 0; c <= nchunks; ++c) {
    while (k < np && pair_i_[k] < c * chunk)
      ++k;
    chunk_pair_[c] = static_cast<std::uint32_t>(c == nchunks ? np : k);
  }
  if (split_) {  // a checkpoint's split must lie within each chunk's pairs (load_checkpoint)
    for (std::size_t c = 0; c < nchunks; ++c) {
      if (chunk_split_[c] < chunk_pair_[c] || chunk_split_[c] > chunk_pair_[c + 1]) {
        throw InputError(
            fmt::format("checkpoint chunk_split[{}] = {} lies outside the chunk's "
                        "pairs [{}, {}]",
                        c, chunk_split_[c], chunk_pair_[c], chunk_pair_[c + 1]));
      }
    }
  }
  // Split each chunk's pairs (in (i, j) order here): those whose history is in use (in contact
  // at the last force evaluation: a fresh history means not in contact) first, then the rest,
  // each part keeping its order. The histories change between builds, so checkpoints keep the
  // split (split_ on load).
  if (!split_) chunk_split_.assign(chunk_pair_.begin(), chunk_pair_.end() - 1);
  const auto held = [this](std::uint32_t q) {  // pair q's history in use
    return in_use(histories_.tsx[q], histories_.tsy[q], histories_.tsz[q], histories_.rsx[q],
                  histories_.rsy[q], histories_.rsz[q], histories_.tstick[q], histories_.rstick[q]);
  };
  const bool splitting = !split_ && np > 0;
  bool live_set = false;  // the live flags set with the split
  if (splitting && src) {
    // A build: per chunk, each new pair's history gathered once from the current histories (or
    // fresh) into a scratch block while counting those in use, then the pairs in use and the
    // rest written to their places in the split order, with their live flags.
    auto &ni = build_scratch_.ni, &nj = build_scratch_.nj;
    auto& nm = build_scratch_.nm;
    grow(ni, np), grow(nj, np), grow(pair_live_, np);
    if (narrow_) nm.resize(np);
    const auto hist = histories_.arrays(), spare = spare_histories_.arrays();
    constexpr std::size_t kH = 8;  // the history arrays (PairHistories::arrays order)
    if (hist.size() != kH || spare.size() != kH)
      throw std::logic_error("build_force_plan: PairHistories changed; update the gather");
    std::array<const double*, kH> from{};
    std::array<double*, kH> to{};
    std::array<double, kH> fresh{};
    {
      PairHistories fresh_one;
      fresh_one.assign_fresh(1);
      const auto fa = fresh_one.arrays();
      for (std::size_t a = 0; a < kH; ++a) {
        grow(*spare[a], np);
        from[a] = hist[a]->data(), to[a] = spare[a]->data(), fresh[a] = (*fa[a])[0];
      }
    }
    const auto snc = static_cast<std::ptrdiff_t>(nchunks);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
      const auto c = static_cast<std::size_t>(cc);
      const std::uint32_t lo = chunk_pair_[c], hi = chunk_pair_[c + 1];
      static thread_local std::vector<double> tmp;
      static thread_local std::vector<std::uint8_t> used;
      tmp.resize(kH * (hi - lo)), used.resize(hi - lo);
      std::uint32_t count = 0;
      for (std::uint32_t q = lo; q < hi; ++q) {
        const std::uint32_t o = (*src)[q];
        double* t = tmp.data() + kH * (q - lo);
        for (std::size_t a = 0; a < kH; ++a)
          t[a] = o == kFresh ? fresh[a] : from[a][o];
        // (arrays order: tsx, tsy, tsz, rsx, rsy, rsz, tstick, rstick)
        const bool u = in_use(t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7]);
        used[q - lo] = u;
        count += u;
      }
      chunk_split_[c] = lo + count;
      std::uint32_t wd = lo, ws = lo + count;
      for (std::uint32_t q = lo; q < hi; ++q) {
        const bool u = used[q - lo] != 0;
        const std::uint32_t d = u ? wd++ : ws++;
        ni[d] = pair_i_[q], nj[d] = pair_j_[q];
        if (narrow_) nm[d] = pair_m_[q];
        const double* t = tmp.data() + kH * (q - lo);
        for (std::size_t a = 0; a < kH; ++a)
          to[a][d] = t[a];
        pair_live_[d] = u || negative_zero(t[0], t[1], t[2], t[3], t[4], t[5]);  // (see below)
      }
    }
    std::swap(pair_i_, ni), std::swap(pair_j_, nj), std::swap(histories_, spare_histories_);
    if (narrow_) std::swap(pair_m_, nm);
    live_set = true;
  } else if (splitting) {
    std::vector<std::uint32_t> ord(np);
    const auto snc = static_cast<std::ptrdiff_t>(nchunks);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
      const auto c = static_cast<std::size_t>(cc);
      const std::uint32_t lo = chunk_pair_[c], hi = chunk_pair_[c + 1];
      std::uint32_t w = lo;
      for (std::uint32_t q = lo; q < hi; ++q)
        if (held(q)) ord[w++] = q;
      chunk_split_[c] = w;
      for (std::uint32_t q = lo; q < hi; ++q)
        if (!held(q)) ord[w++] = q;
    }
    permute_pairs(ord);
  } else if (src) {  // no pairs
    for (auto* v : histories_.arrays())
      v->clear();
  }
  split_ = true, split_chunk_ = chunk;
  // Live flags (set with the split at a build): 1 in the dense parts; in the sparse parts read
  // off the histories (all fresh when just split, by the split's criterion, but a checkpoint's
  // split may hold some in use), where a spring holding −0 (a re-sort's sign change of a zero
  // spring) counts as in use, so the lanes reset it to +0 as they always did.
  if (!live_set) {
    pair_live_.resize(np);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t cc = 0; cc < static_cast<std::ptrdiff_t>(nchunks); ++cc) {
      const auto c = static_cast<std::size_t>(cc);
      for (std::uint32_t q = chunk_pair_[c]; q < chunk_pair_[c + 1]; ++q)
        pair_live_[q] = q < chunk_split_[c] || (!splitting && held(q)) ||
                        negative_zero(histories_.tsx[q], histories_.tsy[q], histories_.tsz[q],
                                      histories_.rsx[q], histories_.rsy[q], histories_.rsz[q]);
    }
  }
  plan_targets();
}

void Simulation::plan_targets() {
  const std::size_t n = p_.size(), np = pair_i_.size(), chunk = chunk_;
  const std::size_t nchunks = chunk_pair_.size() - 1;
  dense_pairs_ = 0;
  for (std::size_t c = 0; c < nchunks; ++c)
    dense_pairs_ += chunk_split_[c] - chunk_pair_[c];
  // A crossing pair's slot is its place among partner j's slots, so the partner reads its slots
  // contiguously (in pair order). Pairs are sorted by i and j > i, so pair q of chunk c crosses
  // when j is at or beyond the chunk's end (no division).
  grow(pair_target_, np);
  std::copy(pair_j_.begin(), pair_j_.end(), pair_target_.begin());
  grow(pair_sqrt_m_, np);
  batch::pair_sqrt_masses(pair_i_.data(), pair_j_.data(), np, p_.mass.data(), pair_sqrt_m_.data());
  cross_start_.assign(n + 1, 0);
  const auto crossing = [&](auto&& f) {
    for (std::size_t c = 0; c < nchunks; ++c) {
      const std::size_t end = (c + 1) * chunk;
      for (std::size_t q = chunk_pair_[c]; q < chunk_pair_[c + 1]; ++q)
        if (pair_j_[q] >= end) f(q);
    }
  };
  crossing([&](std::size_t q) { ++cross_start_[pair_j_[q] + 1]; });
  // How far ahead of partner i the pair phase prefetches: the largest j − i, and some lead, at
  // most 4096 particles (about 400 kB of records: a list not sorted by cell, or a few far
  // partners, must not prefetch the whole bed at once).
  std::uint32_t span = 0;
  for (std::size_t q = 0; q < np; ++q)
    span = std::max(span, pair_j_[q] - pair_i_[q]);
  prefetch_ahead_ = std::min<std::size_t>(span + 64, 4096);
  for (std::size_t i = 0; i < n; ++i)
    cross_start_[i + 1] += cross_start_[i];
  const std::uint32_t slots = cross_start_[n];
  auto& fill = build_scratch_.fill;
  fill.assign(cross_start_.begin(), cross_start_.end() - 1);
  crossing(
      [&](std::size_t q) { pair_target_[q] = static_cast<std::uint32_t>(n) + fill[pair_j_[q]]++; });
  grow(acc_, n + slots + 1);  // (every record and slot is written before it is read; the last
                              // one is the zero record the slots' shares are taken from)
}

void Simulation::resplit() {
  // Per chunk: the dense part merged with the sparse pairs in contact (both in (i, j) order),
  // then the other sparse pairs in their order. Their live flags: 1 in the dense part (as a
  // build sets them); the sparse pairs left were not in contact, so their flags stay 0.
  const std::size_t np = pair_i_.size(), nchunks = chunk_pair_.size() - 1;
  auto& ord = build_scratch_.ord;
  grow(ord, np);
  const std::uint8_t* live = pair_live_.data();
  const auto snc = static_cast<std::ptrdiff_t>(nchunks);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
    const auto c = static_cast<std::size_t>(cc);
    std::uint32_t a = chunk_pair_[c], b = chunk_split_[c], w = chunk_pair_[c];
    const std::uint32_t a_end = chunk_split_[c], b_end = chunk_pair_[c + 1];
    for (;;) {
      while (b < b_end && live[b] == 0)
        ++b;
      if (a < a_end && (b == b_end || pair_before(a, b))) {
        ord[w++] = a++;
      } else if (b < b_end) {
        ord[w++] = b++;
      } else {
        break;
      }
    }
    chunk_split_[c] = w;
    for (std::uint32_t q = a_end; q < b_end; ++q)
      if (live[q] == 0) ord[w++] = q;
  }
  permute_pairs(ord);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
    const auto c = static_cast<std::size_t>(cc);
    std::fill(pair_live_.begin() + chunk_pair_[c], pair_live_.begin() + chunk_split_[c], 1);
    std::fill(pair_live_.begin() + chunk_split_[c], pair_live_.begin() + chunk_pair_[c + 1], 0);
  }
  plan_targets();
  ++resplits_;
}

void Simulation::permute_pairs(const std::vector<std::uint32_t>& ord) {
  // Into the spare buffers (their capacity kept between builds), then swapped in.
  const std::size_t np = pair_i_.size();
  const auto snp = static_cast<std::ptrdiff_t>(np);
  const auto into = [&](auto& v, auto& spare) {
    spare.resize(np);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t q = 0; q < snp; ++q)
      spare[static_cast<std::size_t>(q)] = v[ord[static_cast<std::size_t>(q)]];
    v.swap(spare);
  };
  into(pair_i_, build_scratch_.ni), into(pair_j_, build_scratch_.nj);
  if (narrow_) into(pair_m_, build_scratch_.nm);
  const auto hist = histories_.arrays(), spare = spare_histories_.arrays();
  for (std::size_t a = 0; a < hist.size(); ++a)
    into(*hist[a], *spare[a]);
}

std::vector<std::uint32_t> Simulation::key_order() const {
  std::vector<std::uint32_t> ord;
  key_order(ord);
  return ord;
}

void Simulation::key_order(std::vector<std::uint32_t>& ord) const {
  const std::size_t np = pair_i_.size();
  grow(ord, np);
  if (!split_) {  // the list is in (i, j) order
    for (std::size_t k = 0; k < np; ++k)
      ord[k] = static_cast<std::uint32_t>(k);
    return;
  }
  const auto snc = static_cast<std::ptrdiff_t>(chunk_pair_.size()) - 1;
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t cc = 0; cc < snc; ++cc) {
    const auto c = static_cast<std::size_t>(cc);
    // Merge of the chunk's two parts, each in (i, j) order.
    std::uint32_t a = chunk_pair_[c], b = chunk_split_[c], w = chunk_pair_[c];
    const std::uint32_t a_end = chunk_split_[c], b_end = chunk_pair_[c + 1];
    while (a < a_end && b < b_end)
      ord[w++] = pair_before(a, b) ? a++ : b++;
    while (a < a_end)
      ord[w++] = a++;
    while (b < b_end)
      ord[w++] = b++;
  }
}

void Simulation::restore_key_order() {
  if (!split_) return;
  const auto ord = key_order();
  permute(pair_i_, ord), permute(pair_j_, ord);
  if (narrow_) permute(pair_m_, ord);
  for (auto* v : histories_.arrays())
    permute(*v, ord);
  split_ = false;
}

}  // namespace layerscope::dem
