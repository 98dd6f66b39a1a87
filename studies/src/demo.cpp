// The demo study (demo.hpp): X-ray simulate and invert, two quick DEM runs, metrics, manifest
// and report of all layers.
#include "layerscope/studies/demo.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <sstream>

#include "layerscope/error.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/reports/format.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/reports/tables.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "layerscope/washboard.hpp"
#include "layerscope/xray/config.hpp"
#include "layerscope/xray/inversion.hpp"
#include "layerscope/xray/synthesize.hpp"

namespace layerscope::studies {
namespace {

namespace fs = std::filesystem;
using reports::cdf_csv;
using reports::csv_preamble;
using reports::detection_json;
using reports::format_number;
using reports::json_number;
using reports::ordered_json;
using reports::spectra_csv_header;
using reports::spectra_csv_rows;
using reports::summary_csv;
using reports::summary_table;
using reports::version_json;
using reports::washboard_json;

/// A file of the demo's directory (written before the swap: nothing there to replace).
void write_text(const fs::path& p, const std::string& text) {
  write_text_atomically(p, false, text);
}

constexpr double kDemLowGamma = 0.02, kDemHighGamma = 2.56;  // mJ/m², the seed's range

struct DemPart {
  double gamma_mj_m2 = 0;
  LayerMap map;
  dem::SpreadResult run;
};

/// Quick preset at one surface energy; the first call settles and saves the heap, the second
/// reuses it.
DemPart run_dem(const DemoSettings& s, double gamma, const std::string& name, const fs::path& dir) {
  dem::SpreadConfig c = dem::parse_spread_config("", "(demo)", std::string("quick"));
  c.surface_energy_mj_m2 = gamma;
  c.layer_name = name;
  c.resolve();
  dem::SpreadOptions so;
  so.output = (dir / (name + ".h5")).string();
  so.heap = (dir / "dem_heap.h5").string();
  so.provenance["command_line"] = s.command_line;
  spdlog::info("demo: quick spreading run at γ = {} mJ/m²", gamma);
  DemPart d;
  d.gamma_mj_m2 = gamma;
  d.run = s.run_spread ? s.run_spread(c, so) : dem::run_spread(c, so);
  d.map = d.run.layer;
  return d;
}

struct XrayPart {
  LayerMap map;
  xray::InversionReport report;
  double bias_um = 0, rms_error_um = 0;
};

/// Simulate + invert in `dir`; compares the result with the truth it came from.
XrayPart run_xray(const DemoSettings& s, const LayerMap& truth, const fs::path& dir) {
  const fs::path& fixtures = s.fixtures;
  const auto config = xray::load_xray_config((fixtures / "xray" / "ti64.toml").string());
  xray::SimulationSettings
      sim;  // 10 dark, 52 baseline, 52 sample frames, gain 2 DN/quantum, seed 1
  fs::create_directory(dir);
  const auto stacks = xray::simulate_stacks(config, truth, sim, dir.string(), false);
  XrayPart x;
  x.map = xray::invert_stacks(config, {{stacks.dark}, {stacks.baseline}, {stacks.sample}, true},
                              x.report);
  x.map.name = "xray_layer_1";
  x.map.info.provenance["command_line"] = s.command_line;
  x.map.info.provenance["simulation"] =
      fmt::format("truth {}:{}, {} dark / {} baseline / {} sample frames, seed {}",
                  truth.info.provenance.at("input_file"), truth.name, sim.dark_frames,
                  sim.baseline_frames, sim.sample_frames, sim.seed);
  double e = 0, e2 = 0;
  std::size_t n = 0;
  for (Eigen::Index i = 0; i < x.map.depth_um.size(); ++i) {
    if (!x.map.valid.data()[i]) continue;
    const double d = x.map.depth_um.data()[i] - truth.depth_um.data()[i];
    e += d, e2 += d * d, ++n;
  }
  x.bias_um = n ? e / static_cast<double>(n) : std::nan("");
  x.rms_error_um = n ? std::sqrt(e2 / static_cast<double>(n)) : std::nan("");
  return x;
}

/// The demo's study manifest: the fixture set, the X-ray layer and the DEM layers as groups, and
/// the DEM layers' metrics against their surface energy. Paths are relative to the manifest
/// except the fixture file's.
std::string study_manifest(const fs::path& set_file, const std::vector<LayerMap>& set,
                           const std::vector<DemPart>& dems) {
  auto q = [](const std::string& v) { return ordered_json(v).dump(); };  // a TOML basic string
  std::string t =
      "# Study manifest written by `layerscope demo`; `layerscope report study.toml` makes the\n"
      "# report in ./study-report/ from it (the demo writes it to report/).\n"
      "[study]\ntitle = \"layerscope demo: fixture set, X-ray and DEM layers\"\n"
      "formats = [\"png\", \"svg\", \"pdf\"]\n";
  for (const auto& m : set) {
    t += fmt::format("\n[[layers]]\nfile = {}\nlayer = {}\ngroup = \"fixture set\"\n",
                     q(fs::absolute(set_file).lexically_normal().string()), q(m.name));
  }
  t += "\n[[layers]]\nfile = \"xray_layer.h5\"\nlayer = \"xray_layer_1\"\ngroup = \"X-ray\"\n";
  for (const auto& d : dems) {
    t += fmt::format(
        "\n[[layers]]\nfile = {}\nlayer = {}\ngroup = \"DEM\"\nparams = {{ "
        "surface_energy_mJ_m2 = {} }}\n",
        q(d.map.name + ".h5"), q(d.map.name), format_number(d.gamma_mj_m2));
  }
  if (!dems.empty()) {
    t += "\n[sweep]\nparameter = \"surface_energy_mJ_m2\"\n"
         "axis_label = \"surface energy γ (mJ/m²)\"\ngroups = [\"DEM\"]\n"
         "metrics = [\"mean_um\", \"variance_um2\", \"coverage\", \"packing_fraction\"]\n";
  }
  return t;
}

}  // namespace

std::string run_demo(const DemoSettings& o) {
  const fs::path target = o.output;
  // Everything is built in a temporary directory beside the target, then swapped into place.
  reports::OutputDirectory out(target, o.force);
  const fs::path& tmp = out.path();
  const fs::path& fixtures = o.fixtures;
  const fs::path set_file = fixtures / "maps" / "ti64_set.h5";
  auto maps = load_maps(set_file.string(), {});

  {
    const XrayPart x = run_xray(o, maps[0], tmp / "xray");
    write_layers_h5(tmp / "xray_layer.h5", {x.map}, false);
    std::vector<DemPart> dems;
    if (!o.skip_dem) {
      dems.push_back(run_dem(o, kDemLowGamma, "dem_low_gamma", tmp));
      dems.push_back(run_dem(o, kDemHighGamma, "dem_high_gamma", tmp));
    }

    std::vector<std::string> names;
    for (const auto& m : maps)
      names.push_back(m.name);
    LayerSetOptions so;
    const auto set = summarize_set(maps, names, so);
    std::vector<Summary> all = set.layers;
    std::vector<std::string> all_names = names;
    all.push_back(summarize(x.map, so.summary));
    all_names.push_back(x.map.name);
    std::vector<const LayerMap*> all_maps;
    for (const auto& m : maps)
      all_maps.push_back(&m);
    all_maps.push_back(&x.map);
    for (const auto& d : dems) {
      all.push_back(summarize(d.map, so.summary));
      all_names.push_back(d.map.name);
      all_maps.push_back(&d.map);
    }

    const ordered_json config = {
        {"command", "demo"},
        {"fixture", set_file.string()},
        {"xray",
         {{"config", (fixtures / "xray" / "ti64.toml").string()},
          {"truth", "layer_1"},
          {"frames", {{"dark", 10}, {"baseline", 52}, {"sample", 52}}},
          {"seed", 1}}},
        {"summary",
         {{"coverage_k_sigma", so.summary.coverage.k_sigma},
          {"percentiles", so.summary.percentiles}}},
        {"psd",
         {{"detrend", "mean"},
          {"window", "none"},
          {"bins", "log"},
          {"bins_per_decade", 8},
          {"wedge_half_angle_deg", 15.0}}},
        {"band_sigma", so.band_sigma},
        {"dem", o.skip_dem
                    ? ordered_json("skipped (--skip-dem)")
                    : ordered_json{{"preset", "quick"},
                                   {"material", "Ti-6Al-4V"},
                                   {"traverse_mm_s", 50},
                                   {"rpm", 0},
                                   {"surface_energy_mj_m2", {kDemLowGamma, kDemHighGamma}}}}};
    std::vector<LayerMap> inputs = maps;
    std::string psd_text = csv_preamble(config, inputs, o.command_line) + spectra_csv_header();
    ordered_json wb = ordered_json::array();
    std::string wb_text;
    for (std::size_t i = 0; i < all_maps.size(); ++i) {
      const auto psd = psd_2d(*all_maps[i]);
      psd_text += spectra_csv_rows(all_names[i], psd_spectra(psd, log_bins(psd, 8), 15.0));
      const auto& info = all_maps[i]->info;
      if (info.traverse_mm_s && info.roller_rpm && *info.roller_rpm != 0.0 && info.runout_um &&
          all[i].packing_fraction) {
        WashboardInput in{*info.traverse_mm_s, *info.roller_rpm, *info.runout_um,
                          *all[i].packing_fraction, 3};
        const auto pred = predict_washboard(in);
        const auto det = detect_washboard(psd, in);
        wb.push_back({{"layer", all_names[i]},
                      {"prediction", washboard_json(in, pred)},
                      {"detection", detection_json(det)}});
        wb_text += fmt::format(
            "  {:<13} predicted f0 {:.4g} mm^-1, A^2/2 = {:.3g} um^2; found {:.3g} um^2 in the "
            "spreading wedge (ratio {:.2f}, implied runout {:.3g} um TIR)\n",
            all_names[i], pred.frequency_per_mm, pred.variance_um2, det.band_variance_um2,
            det.ratio_measured_to_predicted, det.implied_runout_um);
      } else if (info.source == LayerSource::dem) {
        wb_text += fmt::format("  {:<13} none predicted: {} rpm and no runout in the simulation\n",
                               all_names[i], info.roller_rpm.value_or(0.0));
      }
    }
    const std::string table = summary_table(all_names, all, &set);
    const std::string xray_text = fmt::format(
        "X-ray (simulated Ti-6Al-4V stacks from layer_1, inverted): {} dark / {} baseline / {} "
        "sample "
        "frames, gain {:.3g} DN/quantum (estimated), beam mean energy {:.1f} keV\n"
        "  recovered vs truth: bias {:+.3f} um, RMS error {:.3f} um; median stated uncertainty "
        "{:.3f} um\n",
        x.report.dark_frames, x.report.baseline_frames, x.report.sample_frames,
        x.report.gain_dn_per_quantum, x.report.mean_energy_kev, x.bias_um, x.rms_error_um,
        x.report.median_uncertainty_um);

    std::string dem_text;
    for (const auto& d : dems) {
      dem_text += fmt::format(
          "DEM {} (quick preset, Ti-6Al-4V, 50 mm/s, 0 rpm, γ = {} mJ/m²): {} particles, {} on "
          "the bed, {} left in the heap, {} lost; {} + {} steps, {:.1f} s\n",
          d.map.name, d.gamma_mj_m2, d.run.initial, d.run.in_bed, d.run.in_heap, d.run.lost,
          d.run.settle_steps, d.run.spread_steps, d.run.wall_s);
    }
    write_text(tmp / "summary.txt", xray_text + dem_text + "\n" + table);
    write_text(tmp / "summary.csv",
               csv_preamble(config, inputs, o.command_line) + summary_csv(all_names, all, nullptr));
    write_text(tmp / "set_summary.csv",
               csv_preamble(config, inputs, o.command_line) + summary_csv(names, set.layers, &set));
    write_text(tmp / "cdf_band.csv",
               csv_preamble(config, inputs, o.command_line) + cdf_csv(set, maps, names));
    write_text(tmp / "psd.csv", psd_text);
    ordered_json prov = {{"layerscope", version_json()},
                         {"command_line", o.command_line},
                         {"config", config},
                         {"washboard", wb},
                         {"xray",
                          {{"bias_um", json_number(x.bias_um)},
                           {"rms_error_um", json_number(x.rms_error_um)},
                           {"median_uncertainty_um", json_number(x.report.median_uncertainty_um)},
                           {"gain_dn_per_quantum", x.report.gain_dn_per_quantum}}}};
    prov["dem"] = ordered_json::array();
    for (const auto& d : dems) {
      prov["dem"].push_back({{"layer", d.map.name},
                             {"file", d.map.name + ".h5"},
                             {"particles_initial", d.run.initial},
                             {"particles_in_bed", d.run.in_bed},
                             {"particles_lost", d.run.lost},
                             {"steps", d.run.settle_steps + d.run.spread_steps},
                             {"heap_reused", d.run.heap_reused},
                             {"wall_time_s", d.run.wall_s}});
    }
    prov["inputs"] = ordered_json::array();
    for (const auto& m : maps) {
      prov["inputs"].push_back({{"layer", m.name},
                                {"file", m.info.provenance.at("input_file")},
                                {"sha256", m.info.provenance.at("input_sha256")}});
    }
    write_text(tmp / "provenance.json",
               prov.dump(2, ' ', false, ordered_json::error_handler_t::replace) + "\n");
    // The report of the demo's layers, from the manifest it wrote (`layerscope report
    // layerscope-demo/study.toml` makes it again), built with the rest before the swap; the
    // paths it writes are those after the swap.
    write_text(tmp / "study.toml", study_manifest(set_file, maps, dems));
    auto m = reports::load_study_manifest(tmp / "study.toml");
    m.shown_file = out.target() / "study.toml";
    for (auto& l : m.layers)
      if (!fs::path(l.file).is_absolute()) l.shown = out.target() / l.file;
    const auto rep = reports::run_study(m, tmp / "report", false, version_json(), o.command_line);
    out.commit();
    std::ostringstream text;
    text << fmt::format("layerscope demo: fixture layer set {} ({} layers), one X-ray layer{}\n\n",
                        set_file.string(), maps.size(),
                        dems.empty() ? "" : " and two simulated (DEM) layers")
         << xray_text << dem_text << "\n"
         << table << "\nwashboard (50 mm/s, 250 rpm, 20 mm roller, 15 um TIR):\n"
         << wb_text
         << fmt::format(
                "\nwrote {}/{{summary.txt, summary.csv, set_summary.csv, cdf_band.csv, "
                "psd.csv, provenance.json, study.toml, xray_layer.h5, xray/*.tif{}}}\n"
                "and the report of its {} layers: {}/report/index.html ({} tables, {} "
                "figures)\n",
                out.target().string(),
                dems.empty() ? "" : ", dem_low_gamma.h5, dem_high_gamma.h5, dem_heap.h5",
                rep.layers, out.target().string(), rep.tables.size(), rep.figures.size());
    return text.str();
  }
}

}  // namespace layerscope::studies
