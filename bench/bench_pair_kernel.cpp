// The vectorised pair kernel alone (batch::pairs) on the seed benchmark's pair list: loads the
// settled heap cached by bench_dem_seed (run it first), takes the pair list after 50 steps with
// the roller, and times the kernel over every block of the list, many times. Prints the fastest
// pass in ns per listed pair and per contact. A steadier figure than whole steps for kernel
// changes (short, so A/B runs can alternate quickly).
//
//   build/bench/bench_pair_kernel [repetitions=40]   (BENCH_DIR as for bench_dem_seed)
//   DENSE=1: every pair in the dense form; SPLIT=1: the pairs in contact in the dense form, the
//   rest in the sparse form (as the engine); default: every pair in the sparse form.
//   COLD=1: a simulation step between passes (caches as a step leaves them).
//   ISA=baseline|avx2|avx512: that form of the lanes instead of the best the processor has.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "layerscope/dem/simulation.hpp"
#include "pair_batch.hpp"

using namespace layerscope::dem;

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::atoi(argv[1]) : 40;
  batch::Isa isa = batch::best_isa();
  if (const char* want = std::getenv("ISA")) {
    bool found = false;
    const std::pair<const char*, batch::Isa> forms[] = {{"baseline", batch::Isa::baseline},
                                                        {"avx2", batch::Isa::avx2},
                                                        {"avx512", batch::Isa::avx512}};
    for (const auto& [key, form] : forms)
      if (std::string(want) == key) isa = form, found = true;
    if (!found || !batch::available(isa)) {
      std::fprintf(stderr, "ISA=%s: not a form this processor runs (baseline, avx2, avx512)\n",
                   want);
      return 2;
    }
  }
  const char* env = std::getenv("BENCH_DIR");
  const std::string cache = std::string(env ? env : "/tmp/layerscope-dem-bench") + "/heap.h5";
  if (!std::filesystem::exists(cache)) {
    std::fprintf(stderr, "bench_pair_kernel: %s not found (run bench_dem_seed first)\n",
                 cache.c_str());
    return 1;
  }
  ContactLaw law;
  law.adhesion = AdhesionVdWDMT{0.1e-3, 4e-19, 2.5e-6, true};
  Domain dom;
  dom.period_y_m = 1e-3;
  SimulationSettings set;
  set.dt_s = 0.8e-6;
  set.skin_m = 3e-6;
  const std::vector<PlaneWall> walls = {{{0, 0, 0}, {0, 0, 1}, {}, "substrate"},
                                        {{0.5e-3, 0, 0}, {1, 0, 0}, {}, "x_lo"},
                                        {{3.5e-3, 0, 0}, {-1, 0, 0}, {}, "x_hi"}};
  Simulation sim = Simulation::load_checkpoint(cache, law, dom, set, walls, std::nullopt);
  sim.run(50);
  const auto list = sim.pairs();
  const Particles& p = sim.particles();
  std::vector<std::uint32_t> pi, pj;
  PairHistories h;
  h.assign_fresh(list.size());
  // SPLIT=1: the pairs in contact first (the dense form), then the others (the sparse form).
  const bool split = std::getenv("SPLIT") != nullptr;
  std::size_t n_dense = 0;
  std::vector<std::size_t> order;
  for (int pass = 0; pass < 2; ++pass) {
    for (std::size_t k = 0; k < list.size(); ++k) {
      const bool touching =
          norm(sim.separation(list[k].i, list[k].j)) < p.radius[list[k].i] + p.radius[list[k].j];
      if (!split ? pass == 0 : touching == (pass == 0)) order.push_back(k);
    }
    if (pass == 0) n_dense = order.size();
  }
  for (std::size_t q = 0; q < order.size(); ++q) {
    const auto& pc = list[order[q]];
    pi.push_back(pc.i), pj.push_back(pc.j);
    h.set(q, pc.history);
  }
  std::vector<std::uint8_t> live(list.size(), 1);  // (the sparse form keeps them up to date)
  std::vector<double> sqrt_m(pi.size());
  batch::pair_sqrt_masses(pi.data(), pj.data(), pi.size(), p.mass.data(), sqrt_m.data());
  const batch::PairArrays pr{pi.data(),       pj.data(),       h.tsx.data(), h.tsy.data(),
                             h.tsz.data(),    h.rsx.data(),    h.rsy.data(), h.rsz.data(),
                             h.tstick.data(), h.rstick.data(), live.data(),  sqrt_m.data()};
  // AOS=0: the lanes read the arrays only (gathers), not the records.
  std::vector<double> rec;
  double* pos4 = batch::aligned_records(rec, p.size());
  double* mot8 = pos4 + batch::mot8_offset(p.size());
  for (std::size_t i = 0; i < p.size(); ++i)
    batch::set_record(pos4, mot8, i, p.x[i], p.y[i], p.z[i], p.radius[i], p.vx[i], p.vy[i], p.vz[i],
                      p.wx[i], p.wy[i], p.wz[i], p.mass[i]);
  const char* aos = std::getenv("AOS");
  const bool use_rec = !(aos && std::string(aos) == "0");
  const batch::ParticleArrays pa{p.x.data(),
                                 p.y.data(),
                                 p.z.data(),
                                 p.vx.data(),
                                 p.vy.data(),
                                 p.vz.data(),
                                 p.wx.data(),
                                 p.wy.data(),
                                 p.wz.data(),
                                 p.radius.data(),
                                 p.mass.data(),
                                 dom.period_y_m,
                                 use_rec ? pos4 : nullptr,
                                 use_rec ? mot8 : nullptr};
  const LawConstants lc = law.constants();
  batch::BlockOut o{};
  const bool dense = std::getenv("DENSE") != nullptr;
  double best = 1e300, sink = 0;
  std::size_t contacts = 0;
  const bool cold = std::getenv("COLD") != nullptr;
  for (int r = 0; r < reps; ++r) {
    if (cold) sim.run(1);  // caches as a step leaves them (the list's data is not updated)
    const auto t0 = std::chrono::steady_clock::now();
    std::size_t nc = 0;
    // Blocks of kBlock pairs; with SPLIT no block straddles the two parts.
    for (std::size_t k0 = 0; k0 < list.size();) {
      const bool d = split ? k0 < n_dense : dense;
      const std::size_t end = split && k0 < n_dense ? n_dense : list.size();
      const int nb = static_cast<int>(std::min<std::size_t>(batch::kBlock, end - k0));
      batch::pairs(pr, static_cast<std::uint32_t>(k0), nb, set.dt_s, pa, lc, o, isa, d);
      for (int b = 0; b < nb; ++b)
        nc += o.kind[b] == 2.0;
      sink += o.fx[0];
      k0 += static_cast<std::size_t>(nb);
    }
    best = std::min(best,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    contacts = nc;
  }
  std::printf(
      "%zu pairs, %zu contacts (%s): fastest pass %.3f ms, %.2f ns per pair, %.2f ns per "
      "contact (checksum %g)\n",
      list.size(), contacts, batch::name(isa), best * 1e3,
      best * 1e9 / static_cast<double>(list.size()), best * 1e9 / static_cast<double>(contacts),
      sink);
}
