// `layerscope xray ...`: detector stacks → effective-depth maps (invert), synthetic stacks
// (simulate), the model's spectrum and T(d) curve, photon-transfer gain.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/progress.hpp"
#include "commands/xray_commands.hpp"
#include "layerscope/error.hpp"
#include "layerscope/xray/budget.hpp"
#include "layerscope/xray/config.hpp"
#include "layerscope/xray/forward_model.hpp"
#include "layerscope/xray/inversion.hpp"
#include "layerscope/xray/noise.hpp"
#include "layerscope/xray/synthesize.hpp"

namespace layerscope::cli {

std::string xray_csv_preamble(const xray::XrayConfig& c) {
  std::string s =
      fmt::format("# layerscope {}\n# command: {}\n", version_json().dump(), command_line());
  std::string toml = c.to_toml();
  std::string line;
  for (char ch : toml) {
    if (ch == '\n') {
      s += "# config: " + line + "\n";
      line.clear();
    } else {
      line += ch;
    }
  }
  return s;
}

namespace {

using namespace layerscope::xray;

std::string preamble(const XrayConfig& c) {
  return xray_csv_preamble(c);
}

struct InvertOptions {
  std::string config;
  std::vector<std::string> dark, baseline, sample;
  std::string output, tiff_output, name = "layer";
  bool force = false, no_checksums = false, systematics = false;
};

void run_invert(const InvertOptions& o) {
  preflight({o.output, o.tiff_output}, o.force);
  const auto c = load_xray_config(o.config);
  InversionReport rep;
  Progress bar("reading frames", "frames");
  InversionInputs inputs{o.dark, o.baseline, o.sample, !o.no_checksums};
  auto map = invert_stacks(c, inputs, rep, std::ref(bar));
  spdlog::info("{}", bar.summary());
  if (o.systematics) {
    const Budget b = add_systematic_grid(c, map);
    map.info.provenance["systematics"] = fmt::format(
        "per-pixel bound: the one-at-a-time RSS of {} inputs of `xray budget` at the pixel's depth",
        b.lines.size());
  }
  map.name = o.name;
  map.info.provenance["config_file"] = o.config;
  map.info.provenance["command_line"] = command_line();
  const auto t_write = std::chrono::steady_clock::now();
  if (!o.tiff_output.empty()) write_map_tiff(o.tiff_output, map, o.force);
  write_layers_h5(o.output, {map}, o.force);
  rep.phase_s.emplace_back(
      "write", std::chrono::duration<double>(std::chrono::steady_clock::now() - t_write).count());
  std::string phases;
  for (const auto& [name, s] : rep.phase_s)
    phases += fmt::format("{}{} {:.3f} s", phases.empty() ? "" : ", ", name, s);
  spdlog::info("time: {}", phases);
  std::string masked;
  for (const auto& [k, v] : rep.masked)
    if (v) masked += fmt::format(" {}={}", k, v);
  fmt::print("inverted {} dark, {} baseline, {} sample frames -> {} ({}×{} px at {} um)\n",
             rep.dark_frames, rep.baseline_frames, rep.sample_frames, o.output, map.cols(),
             map.rows(), map.pixel_size_um);
  fmt::print("  valid pixels        {}/{}{}\n", rep.valid_pixels, rep.total_pixels,
             masked.empty() ? "" : " (masked:" + masked + ")");
  fmt::print("  gain                {:.4g} DN/quantum ({})\n", rep.gain_dn_per_quantum,
             rep.gain_source);
  fmt::print("  read noise          {:.3g} DN\n", rep.read_noise_dn);
  fmt::print("  beam mean energy    {:.2f} keV (detector-weighted, after platform)\n",
             rep.mean_energy_kev);
  fmt::print("  mu_eff(0)           {:.4g} 1/mm\n", rep.mu_eff_at_0_per_um * 1e3);
  fmt::print("  median uncertainty  {:.3g} um\n", rep.median_uncertainty_um);
  if (map.systematic_um) {
    const Summary s = summarize(map);
    fmt::print(
        "  systematic bound    {:.3g} um on the mean (statistical sd of the mean {:.3g} um)\n",
        s.mean_systematic_um.value_or(0), s.mean_statistical_um.value_or(0));
  }
}

struct SimulateOptions {
  std::string config, truth, out_dir;
  SimulationSettings sim;
  bool force = false;
  MapInputOptions input;
};

void run_simulate(const SimulateOptions& o) {
  const auto c = load_xray_config(o.config);
  auto maps = load_all({o.truth}, o.input);
  if (maps.size() != 1) {
    throw InputError(
        fmt::format("{}: holds {} layers; name one as file.h5:layer", o.truth, maps.size()));
  }
  Progress bar("writing frames", "frames");
  const auto out = simulate_stacks(c, maps[0], o.sim, o.out_dir, o.force, std::ref(bar));
  spdlog::info("{}", bar.summary());
  fmt::print("wrote {} ({} frames), {} ({}), {} ({}); seed {}\n", out.dark, o.sim.dark_frames,
             out.baseline, o.sim.baseline_frames, out.sample, o.sim.sample_frames, o.sim.seed);
}

struct CurveOptions {
  std::string config, output;
  bool force = false;
  double step_um = 1.0, max_um = 300.0;
};

void run_spectrum(const CurveOptions& o) {
  preflight({o.output}, o.force);
  const auto c = load_xray_config(o.config);
  const auto tube = tube_spectrum(c.tube, c.energy, c.edges_kev());
  const auto beam = filtered(tube, c.beam_layers());
  std::string s = preamble(c);
  s += "energy_kev,kind,tube_photons,after_filters_photons,detector_weight_kev,detected_weight\n";
  for (std::size_t k = 0; k < tube.energy_kev.size(); ++k) {
    const double e = tube.energy_kev[k];
    const double d = c.detector.response(e);
    s += fmt::format("{},{},{},{},{},{}\n", e, tube.is_line[k] ? "line" : "continuum",
                     tube.weight[k], beam.weight[k], d, beam.weight[k] * d);
  }
  emit(o.output, o.force, s);
}

void run_curve(const CurveOptions& o) {
  preflight({o.output}, o.force);
  const auto c = load_xray_config(o.config);
  const ForwardModel model(beam_spectrum(c), c.detector, c.powder);
  std::string s = preamble(c);
  s += "depth_um,transmission,dT_dd_per_um,mu_eff_per_mm,mu_local_per_mm\n";
  for (double t = 0.0; t <= o.max_um + 1e-9; t += o.step_um) {
    s += fmt::format("{},{},{},{},{}\n", t, model.transmission(t), model.dtransmission_dt(t),
                     1e3 * model.effective_attenuation_per_um(t),
                     1e3 * model.local_attenuation_per_um(t));
  }
  emit(o.output, o.force, s);
}

struct GainOptions {
  std::string dark;
  std::vector<std::string> flats;
  std::vector<int> roi;
  bool json = false;
};

void run_gain(const GainOptions& o) {
  AccumulateOptions ao;
  if (!o.roi.empty()) {
    if (o.roi.size() != 4) throw ConfigError("--roi expects x0,y0,width,height");
    ao.crop = std::array<int, 4>{o.roi[0], o.roi[1], o.roi[2], o.roi[3]};
  }
  const auto fit = photon_transfer(o.dark, o.flats, ao);
  if (o.json) {
    ordered_json j = {
        {"layerscope", version_json()},       {"gain_dn_per_quantum", fit.gain_dn_per_quantum},
        {"gain_stderr", fit.slope_stderr},    {"read_noise_dn", fit.read_noise_dn},
        {"intercept_dn2", fit.intercept_dn2}, {"r2", fit.r2}};
    j["points"] = ordered_json::array();
    for (const auto& p : fit.points)
      j["points"].push_back(
          {{"stack", p.stack}, {"mean_dn", p.mean_dn}, {"variance_dn2", p.variance_dn2}});
    fmt::print("{}\n", j.dump(2, ' ', false, ordered_json::error_handler_t::replace));
    return;
  }
  fmt::print("photon transfer: Var = K * mean + sigma_read^2 over {} exposure levels\n",
             fit.points.size());
  for (const auto& p : fit.points)
    fmt::print("  {:<40} mean {:10.2f} DN  variance {:10.2f} DN^2\n", p.stack, p.mean_dn,
               p.variance_dn2);
  fmt::print("  gain K       {:.4g} +/- {:.2g} DN per effective quantum\n", fit.gain_dn_per_quantum,
             fit.slope_stderr);
  fmt::print("  read noise   {:.3g} DN (intercept {:.3g} DN^2), R^2 = {:.5f}\n", fit.read_noise_dn,
             fit.intercept_dn2, fit.r2);
  fmt::print("  use: [noise] gain_dn_per_quantum = {:.6g}\n", fit.gain_dn_per_quantum);
}

}  // namespace

void add_xray(CLI::App& app) {
  auto* xr = app.add_subcommand("xray",
                                "Transmission X-ray: stacks -> effective-depth maps, synthetic "
                                "stacks, spectrum, T(d) curve, detector gain");
  xr->require_subcommand(1);

  auto inv = std::make_shared<InvertOptions>();
  auto* s = xr->add_subcommand("invert",
                               "Sum and correct dark/baseline/sample stacks and invert the "
                               "transmission to effective depth (um) with uncertainty");
  s->add_option("-c,--config", inv->config, "X-ray configuration (TOML; see fixtures/xray/)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--dark", inv->dark,
                "Dark stack: multi-page TIFF, folder or glob (repeat for periodic darks)")
      ->required();
  s->add_option("--baseline", inv->baseline, "Baseline (platform only) stack (repeatable: blocks)")
      ->required();
  s->add_option("--sample", inv->sample, "Sample (platform + powder) stack (repeatable: blocks)")
      ->required();
  s->add_option("-o,--output", inv->output, "Output HDF5 layer file")->required();
  s->add_option("--tiff", inv->tiff_output,
                "Also write the depth map as float32 TIFF (ImageJ-calibrated)");
  s->add_option("--name", inv->name, "Layer name in the HDF5 file")->capture_default_str();
  s->add_flag("--force", inv->force, "Overwrite existing outputs");
  s->add_flag("--no-checksums", inv->no_checksums,
              "Skip the XXH3-128 digests of the input files in the provenance");
  s->add_flag(
      "--systematics", inv->systematics,
      "Also store the per-pixel systematic bound from `xray budget` (dataset 'systematic')");
  s->callback([inv] { run_invert(*inv); });

  auto sim = std::make_shared<SimulateOptions>();
  s = xr->add_subcommand("simulate",
                         "Synthetic dark/baseline/sample 16-bit stacks from a truth map "
                         "(same forward model, Poisson photon noise, read noise)");
  s->add_option("-c,--config", sim->config, "X-ray configuration (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--truth", sim->truth, "Truth map (file.h5[:layer] or float TIFF), um")->required();
  s->add_option("-o,--out-dir", sim->out_dir, "Directory for dark.tif, baseline.tif, sample.tif")
      ->required();
  // Counts are range-checked as text before they are converted, so "-5" cannot wrap.
  s->add_option("--dark-frames", sim->sim.dark_frames, "Dark frames")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  s->add_option("--baseline-frames", sim->sim.baseline_frames, "Baseline frames")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  s->add_option("--sample-frames", sim->sim.sample_frames, "Sample frames")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  s->add_option("--gain-dn-per-quantum", sim->sim.gain_dn_per_quantum, "Detector gain K")
      ->capture_default_str();
  s->add_option("--flat-level-dn", sim->sim.flat_level_dn,
                "Mean baseline signal above the offset (DN)")
      ->capture_default_str();
  s->add_option("--dark-offset-dn", sim->sim.dark_offset_dn, "Dark offset (DN)")
      ->capture_default_str();
  s->add_option("--read-noise-dn", sim->sim.read_noise_dn, "Read noise per frame (DN rms)")
      ->capture_default_str();
  s->add_option("--seed", sim->sim.seed, "Random seed")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  s->add_flag("--force", sim->force, "Overwrite existing stacks");
  sim->input.add(*s);
  s->callback([sim] { run_simulate(*sim); });

  auto sp = std::make_shared<CurveOptions>();
  s = xr->add_subcommand("spectrum",
                         "Write the tube spectrum, after filters, and the detector weight as CSV");
  s->add_option("-c,--config", sp->config, "X-ray configuration (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("-o,--output", sp->output, "CSV file (default: standard output)");
  s->add_flag("--force", sp->force, "Overwrite an existing output");
  s->callback([sp] { run_spectrum(*sp); });

  auto cu = std::make_shared<CurveOptions>();
  s = xr->add_subcommand("curve", "Write T(d), dT/dd and the effective attenuation as CSV");
  s->add_option("-c,--config", cu->config, "X-ray configuration (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("-o,--output", cu->output, "CSV file (default: standard output)");
  s->add_option("--step-um", cu->step_um, "Depth step (um)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  s->add_option("--max-um", cu->max_um, "Largest depth (um)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  s->add_flag("--force", cu->force, "Overwrite an existing output");
  s->callback([cu] { run_curve(*cu); });

  auto g = std::make_shared<GainOptions>();
  s = xr->add_subcommand("gain",
                         "Photon-transfer gain and read noise from a flat series (one stack "
                         "per exposure level, >= 2 frames each)");
  s->add_option("--dark", g->dark, "Dark stack")->required();
  s->add_option("--flats", g->flats, "Flat stacks, one per exposure level")->required();
  s->add_option("--roi", g->roi, "Region x0,y0,width,height (default: whole frame)")
      ->delimiter(',');
  s->add_flag("--json", g->json, "Print JSON");
  s->callback([g] { run_gain(*g); });

  add_xray_budget(*xr);
  add_xray_calibrate(*xr);
}

}  // namespace layerscope::cli
