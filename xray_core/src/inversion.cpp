#include "layerscope/xray/inversion.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <future>
#include <limits>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "layerscope/xray/forward_model.hpp"
#include "layerscope/xray/noise.hpp"

namespace layerscope::xray {

namespace {

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// Median and 1.4826·MAD of v over `good` pixels.
std::pair<double, double> robust(const std::vector<double>& v,
                                 const std::vector<std::uint8_t>& good) {
  std::vector<double> x;
  for (std::size_t i = 0; i < v.size(); ++i)
    if (good[i]) x.push_back(v[i]);
  const double med = median_of(x);
  for (double& e : x)
    e = std::abs(e - med);
  return {med, 1.4826 * median_of(x)};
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

LayerMap invert_stacks(const XrayConfig& c, const InversionInputs& in, InversionReport& rep,
                       const std::function<void(std::size_t, std::size_t)>& progress) {
  if (in.dark.empty() || in.baseline.empty() || in.sample.empty()) {
    throw InputError("xray invert needs at least one dark, one baseline and one sample stack");
  }
  // Checksums of every input file run beside the reading (second core).
  std::vector<std::string> all_files;
  for (const auto* list : {&in.dark, &in.baseline, &in.sample}) {
    for (const auto& spec : *list)
      for (const auto& f : stack_files(spec))
        all_files.push_back(f);
  }
  auto checksums = std::async(std::launch::async, [all_files, on = in.checksums] {
    std::string out;
    if (!on) return std::string("not computed (--no-checksums)");
    for (const auto& f : all_files)
      out += sha256_file(f) + "  " + f + "\n";
    return out;
  });

  // The forward model and its table first: a bad configuration fails before any frame is read.
  const Spectrum beam = beam_spectrum(c);
  const ForwardModel model(beam, c.detector, c.powder);
  const DepthLut lut(model, c.inversion.depth_step_um, c.inversion.depth_max_um);
  rep.mean_energy_kev = model.mean_energy_kev();
  rep.mu_eff_at_0_per_um = model.effective_attenuation_per_um(0.0);

  AccumulateOptions ao;
  ao.crop = c.frames.crop;
  ao.binning = c.frames.binning;
  ao.saturation_dn = c.detector.saturation_dn;
  std::size_t total = 0, done_before = 0;
  if (progress) {
    for (const auto* list : {&in.dark, &in.baseline, &in.sample}) {
      for (const auto& spec : *list)
        total += count_frames(spec, "input");
    }
  }
  // Temporal variance: every dark frame (read noise, noisy pixels), the first 64 frames of each
  // baseline block (photon-transfer gain: averaged over all pixels, 64 frames are plenty), none of
  // the sample.
  auto read_all = [&](const std::vector<std::string>& specs, const std::string& role) {
    ao.variance_frames = role == "dark"       ? static_cast<std::size_t>(-1)
                         : role == "baseline" ? 64
                                              : 0;
    std::vector<StackSums> out;
    for (std::size_t i = 0; i < specs.size(); ++i) {
      const std::string r = specs.size() > 1 ? fmt::format("{}[{}]", role, i) : role;
      if (progress)
        ao.progress = [&](std::size_t k, std::size_t) { progress(done_before + k, total); };
      out.push_back(accumulate_stack(specs[i], r, ao));
      done_before += out.back().frames;
    }
    return out;
  };
  const auto darks = read_all(in.dark, "dark");
  const auto bases = read_all(in.baseline, "baseline");
  const auto samples = read_all(in.sample, "sample");
  const StackSums& ref = darks.front();
  for (const auto* group : {&darks, &bases, &samples}) {
    for (const auto& s : *group) {
      if (!(s.format == ref.format)) {
        throw InputError(fmt::format(
            "{} stack ({}) has {}×{} {}-bit frames but the dark stack ({}) has {}×{} {}-bit frames",
            s.role, s.files.front(), s.format.width, s.format.height, s.format.bits,
            ref.files.front(), ref.format.width, ref.format.height, ref.format.bits));
      }
    }
  }
  const auto mb = match_darks(darks, bases), ms = match_darks(darks, samples);
  for (std::size_t i = 0; i < mb.size(); ++i)
    rep.dark_match.push_back(fmt::format("baseline[{}] -> dark[{}]", i, mb[i]));
  for (std::size_t i = 0; i < ms.size(); ++i)
    rep.dark_match.push_back(fmt::format("sample[{}] -> dark[{}]", i, ms[i]));

  const std::size_t n = ref.sum.size();
  const unsigned W = ref.width, H = ref.height;
  std::size_t nd = 0, nb = 0, ns = 0;
  for (const auto& d : darks)
    nd += d.frames;
  for (const auto& b : bases)
    nb += b.frames;
  for (const auto& s : samples)
    ns += s.frames;
  rep.dark_frames = nd, rep.baseline_frames = nb, rep.sample_frames = ns;

  // Pooled dark mean and within-block temporal variance per pixel.
  std::vector<double> dark_mean(n, 0.0), dark_var(n, 0.0);
  std::size_t dof = 0;
  for (const auto& d : darks)
    dof += d.frames - 1;
  for (std::size_t i = 0; i < n; ++i) {
    double m = 0.0, v = 0.0;
    for (const auto& d : darks) {
      m += d.sum[i];
      v += d.variance(i) * static_cast<double>(d.variance_frames > 0 ? d.variance_frames - 1 : 0);
    }
    dark_mean[i] = m / static_cast<double>(nd);
    dark_var[i] = dof ? v / static_cast<double>(dof) : 0.0;
  }
  // Dark-corrected mean signals (each block with its matched dark).
  auto corrected = [&](const std::vector<StackSums>& blocks, const std::vector<std::size_t>& match,
                       std::size_t frames) {
    std::vector<double> out(n, 0.0);
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const auto& d = darks[match[b]];
      const double nbk = static_cast<double>(blocks[b].frames), ndk = static_cast<double>(d.frames);
      for (std::size_t i = 0; i < n; ++i)
        out[i] += blocks[b].sum[i] - nbk * d.sum[i] / ndk;
    }
    for (double& v : out)
      v /= static_cast<double>(frames);
    return out;
  };
  const auto bsig = corrected(bases, mb, nb), ssig = corrected(samples, ms, ns);

  // Masks, in order of precedence; every pixel is counted under its first reason.
  std::vector<std::uint8_t> reason(n, 0);  // 0 = good
  const char* names[] = {"",
                         "saturated",
                         "hot_dark",
                         "noisy_dark",
                         "dead",
                         "baseline_le_dark",
                         "transmission_out_of_range",
                         "beyond_depth_table"};
  for (std::size_t i = 0; i < n; ++i) {
    bool sat = false;
    for (const auto* g : {&darks, &bases, &samples})
      for (const auto& s : *g)
        sat = sat || s.saturated[i];
    if (sat) reason[i] = 1;
  }
  std::vector<std::uint8_t> good(n);
  auto refresh = [&] {
    for (std::size_t i = 0; i < n; ++i)
      good[i] = reason[i] == 0;
  };
  refresh();
  {
    const auto [med, mad] = robust(dark_mean, good);
    for (std::size_t i = 0; i < n; ++i) {
      if (!reason[i] && mad > 0 && dark_mean[i] > med + c.masks.hot_dark_mad * mad) reason[i] = 2;
    }
    if (dof > 0) {
      const auto [vmed, vmad] = robust(dark_var, good);
      for (std::size_t i = 0; i < n; ++i) {
        if (!reason[i] && vmad > 0 && dark_var[i] > vmed + c.masks.noisy_dark_mad * vmad)
          reason[i] = 3;
      }
    }
    refresh();
    const double bmed = robust(bsig, good).first;
    for (std::size_t i = 0; i < n; ++i) {
      if (reason[i]) continue;
      if (!(bsig[i] > 0.0))
        reason[i] = 5;
      else if (bsig[i] < c.masks.dead_flat_fraction * bmed)
        reason[i] = 4;
    }
    refresh();
  }

  // Noise model.
  const double binsq = static_cast<double>(c.frames.binning) * c.frames.binning;
  double read_var = 0.0;
  if (c.noise.read_noise_dn > 0) {
    read_var = binsq * c.noise.read_noise_dn * c.noise.read_noise_dn;
  } else {
    if (dof == 0) {
      throw ConfigError(
          "cannot estimate the read noise from a single dark frame; give ≥ 2 dark frames "
          "or set noise.read_noise_dn");
    }
    double acc = 0.0;
    std::size_t k = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (good[i]) acc += dark_var[i], ++k;
    read_var = k ? acc / static_cast<double>(k) : 0.0;
  }
  rep.read_noise_dn = std::sqrt(read_var);
  if (c.noise.gain_dn_per_quantum > 0) {
    rep.gain_dn_per_quantum = c.noise.gain_dn_per_quantum;
    rep.gain_source = "config";
  } else {
    const StackSums* blk = nullptr;
    std::size_t bi = 0;
    for (std::size_t b = 0; b < bases.size(); ++b) {
      if (bases[b].variance_frames >= 2) {
        blk = &bases[b];
        bi = b;
        break;
      }
    }
    if (!blk) {
      throw ConfigError(
          "cannot estimate the detector gain: every baseline block has one frame; set "
          "noise.gain_dn_per_quantum (e.g. from `layerscope xray gain`)");
    }
    rep.gain_dn_per_quantum = gain_from_stacks(darks[mb[bi]], *blk, good);
    rep.gain_source = fmt::format("baseline stack {} (photon transfer, {} frames)",
                                  blk->files.front(), blk->variance_frames);
  }
  const double K = rep.gain_dn_per_quantum;
  const double Ns = static_cast<double>(ns), Nb = static_cast<double>(nb);
  double cs = 0.0, cb = 0.0, csb = 0.0;  // dark-correction variance coefficients (× σ_D²)
  for (std::size_t b = 0; b < samples.size(); ++b) {
    const double w = static_cast<double>(samples[b].frames) / Ns;
    cs += w * w / static_cast<double>(darks[ms[b]].frames);
    for (std::size_t q = 0; q < bases.size(); ++q) {
      if (mb[q] == ms[b]) {
        csb += w * (static_cast<double>(bases[q].frames) / Nb) /
               static_cast<double>(darks[ms[b]].frames);
      }
    }
  }
  for (std::size_t q = 0; q < bases.size(); ++q) {
    const double w = static_cast<double>(bases[q].frames) / Nb;
    cb += w * w / static_cast<double>(darks[mb[q]].frames);
  }

  LayerMap m;
  m.name = "layer";
  m.depth_um = DepthGrid::Constant(H, W, std::numeric_limits<float>::quiet_NaN());
  m.uncertainty_um = DepthGrid::Constant(H, W, std::numeric_limits<float>::quiet_NaN());
  m.valid = MaskGrid::Zero(H, W);
  m.pixel_size_um = c.frames.pixel_size_um * c.frames.binning;
  const double tmax = c.inversion.transmission_max;
  float* depth = m.depth_um.data();
  float* sigma = m.uncertainty_um->data();
  std::uint8_t* valid = m.valid.data();
  const auto nn = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t ii = 0; ii < nn; ++ii) {
    const auto i = static_cast<std::size_t>(ii);
    if (reason[i]) continue;
    const double s = ssig[i], b = bsig[i];
    const double T = s / b;
    if (!(T > 0.0) || T > tmax) {
      reason[i] = 6;
      continue;
    }
    bool beyond = false;
    const double t = lut.depth_um(T, &beyond);
    if (beyond) {
      reason[i] = 7;
      continue;
    }
    const double vs = (K * s + read_var) / Ns + read_var * cs;
    const double vb = (K * b + read_var) / Nb + read_var * cb;
    const double vl = vs / (s * s) + vb / (b * b) - 2.0 * read_var * csb / (s * b);
    depth[i] = static_cast<float>(t);
    sigma[i] = static_cast<float>(std::sqrt(std::max(vl, 0.0)) / lut.slope_per_um(t));
    valid[i] = 1;
  }
  rep.total_pixels = n;
  rep.valid_pixels = static_cast<std::size_t>((m.valid != 0).count());
  for (std::size_t r = 1; r < 8; ++r)
    rep.masked[names[r]] = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (reason[i]) ++rep.masked[names[reason[i]]];
  if (rep.valid_pixels == 0) {
    throw AnalysisError(
        "no valid pixel after masking: check the stacks (all saturated, dark ≥ baseline?)");
  }
  std::vector<double> sig;
  for (std::size_t i = 0; i < n; ++i)
    if (valid[i]) sig.push_back(sigma[i]);
  rep.median_uncertainty_um = median_of(sig);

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
  p["frames"] = fmt::format("dark {}, baseline {}, sample {}", nd, nb, ns);
  std::string masked;
  for (const auto& [k, v] : rep.masked)
    masked += fmt::format("{}{}={}", masked.empty() ? "" : ", ", k, v);
  p["masked_pixels"] = masked;
  p["gain_dn_per_quantum"] = fmt::format("{} ({})", K, rep.gain_source);
  p["read_noise_dn"] = fmt::format("{}", rep.read_noise_dn);
  p["median_uncertainty_um"] = fmt::format("{}", rep.median_uncertainty_um);
  p["mean_energy_kev"] = fmt::format("{}", rep.mean_energy_kev);
  std::string match;
  for (const auto& s : rep.dark_match)
    match += s + "; ";
  p["dark_matching"] = match;
  p["input_checksums"] = checksums.get();
  return m;
}

}  // namespace layerscope::xray
