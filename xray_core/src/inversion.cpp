#include "layerscope/xray/inversion.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include "layerscope/error.hpp"
#include "layerscope/heap.hpp"
#include "layerscope/parallel.hpp"
#include "layerscope/select.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "layerscope/xray/forward_model.hpp"
#include "layerscope/xray/noise.hpp"

namespace layerscope::xray {

namespace {

/// Median and 1.4826·MAD of v over `good` pixels.
std::pair<double, double> robust(const std::vector<double>& v,
                                 const std::vector<std::uint8_t>& good) {
  const auto keep = [&](std::size_t i) { return good[i] != 0; };
  const double med = median_where(
      v.size(), [&](std::size_t i) { return v[i]; }, keep);
  const double mad = median_where(
      v.size(), [&](std::size_t i) { return std::abs(v[i] - med); }, keep);
  return {med, 1.4826 * mad};
}

std::optional<std::time_t> parse_datetime(const std::string& s) {
  std::tm tm{};
  if (s.size() < 19 || !strptime(s.c_str(), "%Y:%m:%d %H:%M:%S", &tm)) return std::nullopt;
  return timegm(&tm);
}

}  // namespace

std::vector<std::size_t> match_darks(const std::vector<StackSums>& darks,
                                     const std::vector<StackSums>& blocks) {
  std::vector<std::size_t> m(blocks.size(), 0);
  if (darks.size() == 1) return m;
  bool all_times = true;
  for (const auto& d : darks)
    all_times = all_times && parse_datetime(d.first_datetime).has_value();
  for (const auto& b : blocks)
    all_times = all_times && parse_datetime(b.first_datetime).has_value();
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    if (all_times) {
      const auto tb = *parse_datetime(blocks[i].first_datetime);
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < darks.size(); ++j) {
        const double dt = std::abs(std::difftime(*parse_datetime(darks[j].first_datetime), tb));
        if (dt < best) best = dt, m[i] = j;
      }
    } else if (blocks.size() > 1) {
      m[i] = static_cast<std::size_t>(
          std::lround(static_cast<double>(i) * static_cast<double>(darks.size() - 1) /
                      static_cast<double>(blocks.size() - 1)));
    }
  }
  return m;
}

namespace {

using Progress = std::function<void(std::size_t, std::size_t)>;

/// Pixels per block of the deterministic parallel sums (detail::block_reduce).
constexpr std::ptrdiff_t kReduceBlock = 1 << 16;

/// Why a pixel is masked, in order of precedence: a pixel is counted under its first reason.
enum MaskReason : std::uint8_t {
  kGood = 0,
  kSaturated,
  kHotDark,
  kNoisyDark,
  kDead,
  kBaselineLeDark,
  kTransmissionOutOfRange,
  kBeyondDepthTable,
  kMaskReasons
};
const char* const kMaskNames[kMaskReasons] = {"",
                                              "saturated",
                                              "hot_dark",
                                              "noisy_dark",
                                              "dead",
                                              "baseline_le_dark",
                                              "transmission_out_of_range",
                                              "beyond_depth_table"};

/// The summed blocks of each kind, the dark block matched to each baseline and sample block, and
/// the frame counts.
struct Stacks {
  std::vector<StackSums> darks, bases, samples;
  std::vector<std::size_t> base_dark, sample_dark;  ///< index into darks, per block
  std::size_t nd = 0, nb = 0, ns = 0;
};

/// Pooled dark mean and within-block temporal variance per pixel; `dof` degrees of freedom.
struct DarkStats {
  std::vector<double> mean, var;
  std::size_t dof = 0;
};

/// The mask reason of every pixel and the good pixels (reason 0) as of the last refresh().
struct Masks {
  std::vector<std::uint8_t> reason, good;
  void refresh() {
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < reason.size(); ++i)
      good[i] = reason[i] == 0;
  }
};

/// First-order σ²(ln T) of the dark-corrected means: shot noise (gain K), read noise σ_D² per
/// frame, and the dark correction, shared when a sample and a baseline block use the same dark.
struct NoiseModel {
  double K = 0, read_var = 0;
  double Ns = 0, Nb = 0;                 ///< sample and baseline frames
  double cs = 0.0, cb = 0.0, csb = 0.0;  // dark-correction variance coefficients (× σ_D²)
  double var_log_t(double s, double b) const {
    const double vs = (K * s + read_var) / Ns + read_var * cs;
    const double vb = (K * b + read_var) / Nb + read_var * cb;
    return vs / (s * s) + vb / (b * b) - 2.0 * read_var * csb / (s * b);
  }
};

/// The provenance's input_checksums: every input file's digest (taken while its frames were
/// summed), one line each, darks, baselines, samples.
std::string input_checksums(const Stacks& st, bool on) {
  if (!on) return "not computed (--no-checksums)";
  std::string out;
  for (const auto* group : {&st.darks, &st.bases, &st.samples})
    for (const auto& s : *group)
      for (std::size_t k = 0; k < s.files.size() && k < s.file_hashes.size(); ++k)
        out += s.file_hashes[k] + "  " + s.files[k] + "\n";
  return out;
}

/// Frames in every input stack, the total of the progress.
std::size_t count_input_frames(const InversionInputs& in) {
  std::size_t total = 0;
  for (const auto* list : {&in.dark, &in.baseline, &in.sample}) {
    for (const auto& spec : *list)
      total += count_frames(spec, "input");
  }
  return total;
}

/// Reads and sums the blocks of one role ("dark[1]" in messages when there are several).
/// Temporal variance: every dark frame (read noise, noisy pixels), the first 64 frames of each
/// baseline block (photon-transfer gain: averaged over all pixels, 64 frames are plenty), none of
/// the sample.
std::vector<StackSums> read_blocks(const std::vector<std::string>& specs, StackRole role,
                                   AccumulateOptions ao, const Progress& progress,
                                   std::size_t& done_before, std::size_t total) {
  ao.variance_frames = role == StackRole::dark       ? static_cast<std::size_t>(-1)
                       : role == StackRole::baseline ? 64
                                                     : 0;
  std::vector<StackSums> out;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const std::string r =
        specs.size() > 1 ? fmt::format("{}[{}]", role_name(role), i) : role_name(role);
    if (progress) {
      ao.progress = [&](std::size_t k, std::size_t) { progress(done_before + k, total); };
      ao.progress_total = total;
    }
    out.push_back(accumulate_stack(specs[i], r, ao));
    done_before += out.back().frames;
  }
  return out;
}

/// Frames in all the blocks.
std::size_t frames_of(const std::vector<StackSums>& blocks) {
  std::size_t n = 0;
  for (const auto& b : blocks)
    n += b.frames;
  return n;
}

/// The inversion's buffers (the stacks' sums and accumulators, the masks and the maps: about
/// 100 bytes per pixel after crop and binning, from the peak RSS of a full-frame inversion)
/// faulted in by every thread at once before they are carved from the heap (prefault_heap).
void prefault_buffers(const XrayConfig& c, const InversionInputs& in) {
  constexpr double kBytesPerPixel = 100;
  const StackFormat f = first_frame_format(in.dark.front(), role_name(StackRole::dark));
  const auto& crop = c.frames.crop;
  const double w = crop ? (*crop)[2] : f.width, h = crop ? (*crop)[3] : f.height;
  const double b = std::max(1, c.frames.binning);
  // (prefault_heap caps the amount; the clamp only keeps the conversion defined.)
  const double bytes = std::clamp(w * h / (b * b) * kBytesPerPixel, 0.0, 1e12);
  prefault_heap(static_cast<std::size_t>(bytes));
}

/// Reads the dark, baseline and sample blocks (cropped and binned) and counts their frames.
Stacks read_stacks(const XrayConfig& c, const InversionInputs& in, const Progress& progress) {
  AccumulateOptions ao;
  ao.crop = c.frames.crop;
  ao.binning = c.frames.binning;
  ao.saturation_dn = c.detector.saturation_dn;
  ao.hash_files = in.checksums;
  const std::size_t total = progress ? count_input_frames(in) : 0;
  std::size_t done_before = 0;
  Stacks st;
  st.darks = read_blocks(in.dark, StackRole::dark, ao, progress, done_before, total);
  st.bases = read_blocks(in.baseline, StackRole::baseline, ao, progress, done_before, total);
  st.samples = read_blocks(in.sample, StackRole::sample, ao, progress, done_before, total);
  st.nd = frames_of(st.darks), st.nb = frames_of(st.bases), st.ns = frames_of(st.samples);
  return st;
}

/// Refuses blocks whose frames differ in size or bit depth from the (first) dark block's.
void check_formats(const Stacks& st) {
  const StackSums& ref = st.darks.front();
  for (const auto* group : {&st.darks, &st.bases, &st.samples}) {
    for (const auto& s : *group) {
      if (!(s.format == ref.format)) {
        throw InputError(fmt::format(
            "{} stack ({}) has {}×{} {}-bit frames but the dark stack ({}) has {}×{} {}-bit frames",
            s.label, s.files.front(), s.format.width, s.format.height, s.format.bits,
            ref.files.front(), ref.format.width, ref.format.height, ref.format.bits));
      }
    }
  }
}

/// Matches a dark block to every baseline and sample block (match_darks) and reports the frames.
void match_blocks(Stacks& st, InversionReport& rep) {
  st.base_dark = match_darks(st.darks, st.bases);
  st.sample_dark = match_darks(st.darks, st.samples);
  for (std::size_t i = 0; i < st.base_dark.size(); ++i)
    rep.dark_match.push_back(fmt::format("baseline[{}] -> dark[{}]", i, st.base_dark[i]));
  for (std::size_t i = 0; i < st.sample_dark.size(); ++i)
    rep.dark_match.push_back(fmt::format("sample[{}] -> dark[{}]", i, st.sample_dark[i]));
  rep.dark_frames = st.nd, rep.baseline_frames = st.nb, rep.sample_frames = st.ns;
}

/// D̄ and the dark's temporal variance per pixel, pooled over the dark blocks.
DarkStats dark_statistics(const Stacks& st) {
  const std::size_t n = st.darks.front().sum.size();
  DarkStats dk;
  dk.mean.assign(n, 0.0);
  dk.var.assign(n, 0.0);
  for (const auto& d : st.darks)
    dk.dof += d.frames - 1;
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    double m = 0.0, v = 0.0;
    for (const auto& d : st.darks) {
      m += d.sum[i];
      v += d.variance(i) * static_cast<double>(d.variance_frames > 0 ? d.variance_frames - 1 : 0);
    }
    dk.mean[i] = m / static_cast<double>(st.nd);
    dk.var[i] = dk.dof ? v / static_cast<double>(dk.dof) : 0.0;
  }
  return dk;
}

/// The dark-corrected mean signal per pixel (S̄ − D̄ or B̄ − D̄), each block corrected with its
/// matched dark; `frames` in all blocks.
std::vector<double> corrected_mean(const std::vector<StackSums>& blocks,
                                   const std::vector<std::size_t>& match,
                                   const std::vector<StackSums>& darks, std::size_t frames) {
  std::vector<double> out(darks.front().sum.size(), 0.0);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const auto& d = darks[match[b]];
    const double nbk = static_cast<double>(blocks[b].frames), ndk = static_cast<double>(d.frames);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < out.size(); ++i)
      out[i] += blocks[b].sum[i] - nbk * d.sum[i] / ndk;
  }
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] /= static_cast<double>(frames);
  return out;
}

/// Masks (as `code`) the unmasked pixels of `v` above median + k·1.4826·MAD, `stats` being
/// robust(v, good pixels): (median, 1.4826·MAD).
void mask_above(const std::vector<double>& v, std::pair<double, double> stats, double k,
                MaskReason code, Masks& mk) {
  const double med = stats.first, mad = stats.second;  // (clang: no bindings in an omp region)
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!mk.reason[i] && mad > 0 && v[i] > med + k * mad) mk.reason[i] = code;
  }
}

/// The masks known before the inversion, in order: saturated in any frame of any block, hot and
/// noisy dark pixels, baseline ≤ dark, dead (baseline below a fraction of its median).
Masks mask_pixels(const XrayConfig& c, const Stacks& st, const DarkStats& dk,
                  const std::vector<double>& bsig) {
  const std::size_t n = bsig.size();
  Masks mk{std::vector<std::uint8_t>(n, 0), std::vector<std::uint8_t>(n)};
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    bool sat = false;
    for (const auto* g : {&st.darks, &st.bases, &st.samples})
      for (const auto& s : *g)
        sat = sat || s.saturated[i];
    if (sat) mk.reason[i] = kSaturated;
  }
  mk.refresh();
  // Hot and noisy dark pixels: both thresholds from the same good pixels.
  const auto hot = robust(dk.mean, mk.good);
  const auto noisy = dk.dof > 0 ? robust(dk.var, mk.good) : std::pair<double, double>{0, 0};
  mask_above(dk.mean, hot, c.masks.hot_dark_mad, kHotDark, mk);
  if (dk.dof > 0) mask_above(dk.var, noisy, c.masks.noisy_dark_mad, kNoisyDark, mk);
  mk.refresh();
  const double bmed = median_where(
      n, [&](std::size_t i) { return bsig[i]; }, [&](std::size_t i) { return mk.good[i] != 0; });
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    if (mk.reason[i]) continue;
    if (!(bsig[i] > 0.0))
      mk.reason[i] = kBaselineLeDark;
    else if (bsig[i] < c.masks.dead_flat_fraction * bmed)
      mk.reason[i] = kDead;
  }
  mk.refresh();
  return mk;
}

/// Read-noise variance σ_D² per binned pixel and frame: from the configuration, or the dark's
/// mean temporal variance over the good pixels.
double read_variance(const XrayConfig& c, const DarkStats& dk,
                     const std::vector<std::uint8_t>& good) {
  const double binsq = static_cast<double>(c.frames.binning) * c.frames.binning;
  if (c.noise.read_noise_dn > 0) return binsq * c.noise.read_noise_dn * c.noise.read_noise_dn;
  if (dk.dof == 0) {
    throw ConfigError(
        "cannot estimate the read noise from a single dark frame; give ≥ 2 dark frames "
        "or set noise.read_noise_dn");
  }
  const auto [acc, k] = detail::block_reduce(
      static_cast<std::ptrdiff_t>(good.size()), kReduceBlock,
      std::pair<double, std::size_t>{0.0, 0},
      [&](std::pair<double, std::size_t>& a, std::ptrdiff_t lo, std::ptrdiff_t hi) {
        for (auto i = static_cast<std::size_t>(lo); i < static_cast<std::size_t>(hi); ++i)
          if (good[i]) a.first += dk.var[i], ++a.second;
      },
      [](std::pair<double, std::size_t>& t, const std::pair<double, std::size_t>& p) {
        t.first += p.first, t.second += p.second;
      });
  return k ? acc / static_cast<double>(k) : 0.0;
}

/// Gain K into the report: from the configuration, or by photon transfer from the first baseline
/// block with ≥ 2 variance frames and its matched dark.
void estimate_gain(const XrayConfig& c, const Stacks& st, const std::vector<std::uint8_t>& good,
                   InversionReport& rep) {
  if (c.noise.gain_dn_per_quantum > 0) {
    rep.gain_dn_per_quantum = c.noise.gain_dn_per_quantum;
    rep.gain_source = "config";
    return;
  }
  const StackSums* blk = nullptr;
  std::size_t bi = 0;
  for (std::size_t b = 0; b < st.bases.size(); ++b) {
    if (st.bases[b].variance_frames >= 2) {
      blk = &st.bases[b];
      bi = b;
      break;
    }
  }
  if (!blk) {
    throw ConfigError(
        "cannot estimate the detector gain: every baseline block has one frame; set "
        "noise.gain_dn_per_quantum (e.g. from `layerscope xray gain`)");
  }
  rep.gain_dn_per_quantum = gain_from_stacks(st.darks[st.base_dark[bi]], *blk, good);
  rep.gain_source = fmt::format("baseline stack {} (photon transfer, {} frames)",
                                blk->files.front(), blk->variance_frames);
}

/// The noise model: read noise and gain (both into the report), and the variance coefficients of
/// the dark correction, from each block's weight and its matched dark's frames.
NoiseModel noise_model(const XrayConfig& c, const Stacks& st, const DarkStats& dk,
                       const std::vector<std::uint8_t>& good, InversionReport& rep) {
  NoiseModel nm;
  nm.read_var = read_variance(c, dk, good);
  rep.read_noise_dn = std::sqrt(nm.read_var);
  estimate_gain(c, st, good, rep);
  nm.K = rep.gain_dn_per_quantum;
  nm.Ns = static_cast<double>(st.ns), nm.Nb = static_cast<double>(st.nb);
  for (std::size_t b = 0; b < st.samples.size(); ++b) {
    const double w = static_cast<double>(st.samples[b].frames) / nm.Ns;
    const double dark_frames = static_cast<double>(st.darks[st.sample_dark[b]].frames);
    nm.cs += w * w / dark_frames;
    for (std::size_t q = 0; q < st.bases.size(); ++q) {
      if (st.base_dark[q] == st.sample_dark[b])
        nm.csb += w * (static_cast<double>(st.bases[q].frames) / nm.Nb) / dark_frames;
    }
  }
  for (std::size_t q = 0; q < st.bases.size(); ++q) {
    const double w = static_cast<double>(st.bases[q].frames) / nm.Nb;
    nm.cb += w * w / static_cast<double>(st.darks[st.base_dark[q]].frames);
  }
  return nm;
}

/// σ_t = σ(ln T) / (−d ln R/dt)(t) at depth t for the dark-corrected means s and b.
double depth_uncertainty(const NoiseModel& nm, const DepthLut& lut, double s, double b, double t) {
  return std::sqrt(std::max(nm.var_log_t(s, b), 0.0)) / lut.slope_per_um(t);
}

/// One unmasked pixel: T = s / b, t = R⁻¹(T) through the table and its uncertainty into `depth`
/// and `sigma`; returns the mask reason (T outside (0, tmax], T beyond the table) or kGood.
MaskReason invert_pixel(double s, double b, double tmax, const DepthLut& lut, const NoiseModel& nm,
                        float& depth, float& sigma) {
  const double T = s / b;
  if (!(T > 0.0) || T > tmax) return kTransmissionOutOfRange;
  bool beyond = false;
  const double t = lut.depth_um(T, &beyond);
  if (beyond) return kBeyondDepthTable;
  depth = static_cast<float>(t);
  sigma = static_cast<float>(depth_uncertainty(nm, lut, s, b, t));
  return kGood;
}

/// An H × W map of NaN depth and uncertainty, nothing valid, at the binned pixel size.
LayerMap empty_layer_map(const XrayConfig& c, unsigned H, unsigned W) {
  LayerMap m;
  m.name = "layer";
  m.depth_um = DepthGrid::Constant(H, W, std::numeric_limits<float>::quiet_NaN());
  m.uncertainty_um = DepthGrid::Constant(H, W, std::numeric_limits<float>::quiet_NaN());
  m.valid = MaskGrid::Zero(H, W);
  m.pixel_size_um = c.frames.pixel_size_um * c.frames.binning;
  return m;
}

/// Inverts every pixel not yet masked (invert_pixel, in parallel) into `m`; a pixel that fails
/// gets its mask reason.
void invert_pixels(const XrayConfig& c, const DepthLut& lut, const NoiseModel& nm,
                   const std::vector<double>& ssig, const std::vector<double>& bsig,
                   std::vector<std::uint8_t>& reason, LayerMap& m) {
  const double tmax = c.inversion.transmission_max;
  float* depth = m.depth_um.data();
  float* sigma = m.uncertainty_um->data();
  std::uint8_t* valid = m.valid.data();
  const auto nn = static_cast<std::ptrdiff_t>(reason.size());
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t ii = 0; ii < nn; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    if (reason[i]) continue;
    reason[i] = invert_pixel(ssig[i], bsig[i], tmax, lut, nm, depth[i], sigma[i]);
    if (!reason[i]) valid[i] = 1;
  }
}

/// Pixel counts (valid, each mask reason) and the median uncertainty into the report; an
/// AnalysisError when no pixel is valid.
void count_pixels(const std::vector<std::uint8_t>& reason, const LayerMap& m,
                  InversionReport& rep) {
  const std::size_t n = reason.size();
  rep.total_pixels = n;
  rep.valid_pixels = static_cast<std::size_t>((m.valid != 0).count());
  for (std::size_t r = 1; r < kMaskReasons; ++r)
    rep.masked[kMaskNames[r]] = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (reason[i]) ++rep.masked[kMaskNames[reason[i]]];
  if (rep.valid_pixels == 0) {
    throw AnalysisError(
        "no valid pixel after masking: check the stacks (all saturated, dark ≥ baseline?)");
  }
  const float* sigma = m.uncertainty_um->data();
  const std::uint8_t* valid = m.valid.data();
  rep.median_uncertainty_um = median_where(
      n, [&](std::size_t i) { return static_cast<double>(sigma[i]); },
      [&](std::size_t i) { return valid[i] != 0; });
}

/// The layer's attributes: material and process parameters from the configuration, and the
/// provenance (configuration, version, frames, masks, noise model, dark matching).
void set_layer_attributes(const XrayConfig& c, const Stacks& st, const InversionReport& rep,
                          LayerMap& m) {
  m.info.source = LayerSource::xray;
  m.info.material = c.powder.name;
  m.info.nominal_thickness_um = c.layer.nominal_thickness_um;
  m.info.traverse_mm_s = c.layer.traverse_mm_s;
  m.info.roller_rpm = c.layer.roller_rpm;
  m.info.roller_diameter_mm = c.layer.roller_diameter_mm;
  m.info.runout_um = c.layer.runout_um;
  auto& p = m.info.provenance;
  p["config"] = c.to_toml();
  p["layerscope_version"] = fmt::format("{} ({})", kVersion, kGitRevision);
  p["frames"] = fmt::format("dark {}, baseline {}, sample {}", st.nd, st.nb, st.ns);
  std::string masked;
  for (const auto& [k, v] : rep.masked)
    masked += fmt::format("{}{}={}", masked.empty() ? "" : ", ", k, v);
  p["masked_pixels"] = masked;
  p["gain_dn_per_quantum"] = fmt::format("{} ({})", rep.gain_dn_per_quantum, rep.gain_source);
  p["read_noise_dn"] = fmt::format("{}", rep.read_noise_dn);
  p["median_uncertainty_um"] = fmt::format("{}", rep.median_uncertainty_um);
  p["mean_energy_kev"] = fmt::format("{}", rep.mean_energy_kev);
  std::string match;
  for (const auto& s : rep.dark_match)
    match += s + "; ";
  p["dark_matching"] = match;
}

}  // namespace

LayerMap invert_stacks(const XrayConfig& c, const InversionInputs& in, InversionReport& rep,
                       const std::function<void(std::size_t, std::size_t)>& progress) {
  if (in.dark.empty() || in.baseline.empty() || in.sample.empty()) {
    throw InputError("xray invert needs at least one dark, one baseline and one sample stack");
  }
  using Clock = std::chrono::steady_clock;
  auto t = Clock::now();
  const auto lap = [&](const char* phase) {
    const auto now = Clock::now();
    rep.phase_s.emplace_back(phase, std::chrono::duration<double>(now - t).count());
    t = now;
  };

  // The forward model and its table first: a bad configuration fails before any frame is read.
  const Spectrum beam = beam_spectrum(c);
  const ForwardModel model(beam, c.detector, c.powder);
  const DepthLut lut(model, c.inversion.depth_step_um, c.inversion.depth_max_um);
  rep.mean_energy_kev = model.mean_energy_kev();
  rep.mu_eff_at_0_per_um = model.effective_attenuation_per_um(0.0);
  lap("model");

  prefault_buffers(c, in);
  Stacks st = read_stacks(c, in, progress);
  check_formats(st);
  match_blocks(st, rep);
  lap("read + sum");
  const DarkStats dk = dark_statistics(st);
  const auto bsig = corrected_mean(st.bases, st.base_dark, st.darks, st.nb);
  const auto ssig = corrected_mean(st.samples, st.sample_dark, st.darks, st.ns);
  Masks mk = mask_pixels(c, st, dk, bsig);
  const NoiseModel nm = noise_model(c, st, dk, mk.good, rep);
  lap("masks + noise");

  LayerMap m = empty_layer_map(c, st.darks.front().height, st.darks.front().width);
  invert_pixels(c, lut, nm, ssig, bsig, mk.reason, m);
  count_pixels(mk.reason, m, rep);
  set_layer_attributes(c, st, rep, m);
  lap("invert");
  m.info.provenance["input_checksums"] = input_checksums(st, in.checksums);
  return m;
}

}  // namespace layerscope::xray
