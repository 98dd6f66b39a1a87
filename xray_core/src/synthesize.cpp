#include "layerscope/xray/synthesize.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <random>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "layerscope/xray/forward_model.hpp"
#include "layerscope/xray/stack.hpp"

namespace layerscope::xray {

namespace {

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace

SimulationOutput simulate_stacks(const XrayConfig& c, const LayerMap& truth,
                                 const SimulationSettings& sim, const std::string& out_dir,
                                 bool force,
                                 const std::function<void(std::size_t, std::size_t)>& progress) {
  if (!(sim.gain_dn_per_quantum > 0) || !(sim.flat_level_dn > 0) || sim.read_noise_dn < 0 ||
      sim.dark_offset_dn < 0) {
    throw ConfigError("simulate: gain and flat level must be > 0, read noise and dark offset ≥ 0");
  }
  if (sim.dark_frames == 0 || sim.baseline_frames == 0 || sim.sample_frames == 0) {
    throw ConfigError("simulate: every stack needs at least one frame");
  }
  if (sim.dark_offset_dn + sim.flat_level_dn * 1.05 > c.detector.saturation_dn) {
    throw ConfigError(
        fmt::format("simulate: dark offset + flat level ({} DN) saturates the detector ({} DN)",
                    sim.dark_offset_dn + sim.flat_level_dn * 1.05, c.detector.saturation_dn));
  }
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(out_dir, ec)) {
    throw OutputError(fmt::format("{}: output directory does not exist", out_dir));
  }
  SimulationOutput out{(fs::path(out_dir) / "dark.tif").string(),
                       (fs::path(out_dir) / "baseline.tif").string(),
                       (fs::path(out_dir) / "sample.tif").string()};
  for (const auto* f : {&out.dark, &out.baseline, &out.sample}) {
    if (fs::exists(*f, ec) && !force) {
      throw OutputError(fmt::format("{}: exists; refusing to overwrite it (use --force)", *f));
    }
  }
  const ForwardModel model(beam_spectrum(c), c.detector, c.powder);
  const auto H = static_cast<unsigned>(truth.rows()), W = static_cast<unsigned>(truth.cols());
  std::vector<double> rt(static_cast<std::size_t>(W) * H, 1.0), heel(W, 1.0);
  for (std::size_t i = 0; i < rt.size(); ++i) {
    const bool ok = truth.valid.size() == 0 || truth.valid.data()[i];
    const double t = ok ? truth.depth_um.data()[i] : 0.0;
    rt[i] = model.transmission(std::isfinite(t) ? t : 0.0);
  }
  if (sim.heel_gradient) {
    for (unsigned x = 0; x < W; ++x)
      heel[x] = 1.0 + 0.05 * (2.0 * (x + 0.5) / W - 1.0);
  }
  const double q0 = sim.flat_level_dn / sim.gain_dn_per_quantum;
  const double sat = c.detector.saturation_dn;
  const std::size_t total = sim.dark_frames + sim.baseline_frames + sim.sample_frames;
  std::size_t done = 0;
  const std::string desc = fmt::format(
      "layerscope {} xray simulate: seed {}, gain {} DN/quantum, flat {} DN, offset {} DN, read "
      "noise {} DN",
      kVersion, sim.seed, sim.gain_dn_per_quantum, sim.flat_level_dn, sim.dark_offset_dn,
      sim.read_noise_dn);
  auto make = [&](int kind, const std::string& path, std::size_t frames) {
    write_atomically(path, force, [&](const fs::path& tmp) {
      write_stack_u16(
          tmp.string(), W, H, frames,
          [&](std::size_t f, std::vector<std::uint16_t>& buf) {
#pragma omp parallel for schedule(static)
            for (long y = 0; y < static_cast<long>(H); ++y) {
              // One generator per (stack, frame, row): independent of the thread count.
              std::mt19937_64 rng(splitmix64(sim.seed ^ (static_cast<std::uint64_t>(kind) << 60) ^
                                             (static_cast<std::uint64_t>(f) << 24) ^
                                             static_cast<std::uint64_t>(y)));
              std::normal_distribution<double> read(
                  0.0, sim.read_noise_dn > 0 ? sim.read_noise_dn : 1.0);
              for (unsigned x = 0; x < W; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * W + x;
                double dn = sim.dark_offset_dn;
                if (kind > 0) {
                  const double q = q0 * heel[x] * (kind == 2 ? rt[i] : 1.0);
                  std::poisson_distribution<long> photons(q);
                  dn += sim.gain_dn_per_quantum * static_cast<double>(photons(rng));
                }
                if (sim.read_noise_dn > 0) dn += read(rng);
                buf[i] = static_cast<std::uint16_t>(std::clamp(std::nearbyint(dn), 0.0, sat));
              }
            }
            ++done;
            if (progress) progress(done, total);
          },
          desc);
    });
  };
  make(0, out.dark, sim.dark_frames);
  make(1, out.baseline, sim.baseline_frames);
  make(2, out.sample, sim.sample_frames);
  return out;
}

}  // namespace layerscope::xray
