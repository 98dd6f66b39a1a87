// `layerscope demo`: the main job on the shipped fixtures. Until the X-ray and DEM pipelines
// exist it analyses the shipped fixture layer set (three synthetic 12.4 × 2 mm maps) and writes
// its tables; it does not pretend to invert X-ray stacks or run DEM.
#include <fmt/format.h>

#include <cstdlib>
#include <iostream>
#include <memory>
#include <random>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/tables.hpp"
#include "layerscope/error.hpp"
#include "layerscope/version.hpp"

namespace layerscope::cli {
namespace {

struct DemoOptions {
  std::string fixtures;
  std::string output = "layerscope-demo";
  bool force = false;
};

fs::path fixtures_dir(const DemoOptions& o) {
  if (!o.fixtures.empty()) return o.fixtures;
  if (const char* env = std::getenv("LAYERSCOPE_FIXTURES")) return env;
  return fs::path(kSourceDir) / "fixtures";
}

void write_text(const fs::path& p, const std::string& text) {
  emit(p.string(), false, text);
}

void run_demo(const DemoOptions& o) {
  const fs::path target = o.output;
  std::error_code ec;
  if (fs::exists(target, ec) && !o.force) {
    throw OutputError(
        fmt::format("{}: exists; refusing to overwrite it (use --force)", target.string()));
  }
  const fs::path set_file = fixtures_dir(o) / "maps" / "ti64_set.h5";
  auto maps = load_all({set_file.string()}, {});
  std::vector<std::string> names;
  for (const auto& m : maps)
    names.push_back(m.name);

  LayerSetOptions so;
  const auto set = summarize_set(maps, names, so);
  const ordered_json config = {{"command", "demo"},
                               {"fixture", set_file.string()},
                               {"summary",
                                {{"coverage_k_sigma", so.summary.coverage.k_sigma},
                                 {"percentiles", so.summary.percentiles}}},
                               {"psd",
                                {{"detrend", "mean"},
                                 {"window", "none"},
                                 {"bins", "log"},
                                 {"bins_per_decade", 8},
                                 {"wedge_half_angle_deg", 15.0}}},
                               {"band_sigma", so.band_sigma}};
  std::string psd_text = csv_preamble(config, maps) + spectra_csv_header();
  ordered_json wb = ordered_json::array();
  std::string wb_text;
  for (std::size_t i = 0; i < maps.size(); ++i) {
    const auto psd = psd_2d(maps[i]);
    psd_text += spectra_csv_rows(names[i], psd_spectra(psd, log_bins(psd, 8), 15.0));
    const auto& info = maps[i].info;
    if (info.traverse_mm_s && info.roller_rpm && info.runout_um && set.layers[i].packing_fraction) {
      WashboardInput in{*info.traverse_mm_s, *info.roller_rpm, *info.runout_um,
                        *set.layers[i].packing_fraction, 3};
      const auto pred = predict_washboard(in);
      const auto det = detect_washboard(psd, in);
      wb.push_back({{"layer", names[i]},
                    {"prediction", washboard_json(in, pred)},
                    {"detection", detection_json(det)}});
      wb_text += fmt::format(
          "  {:<10} predicted f0 {:.4g} mm^-1, variance {:.3g} um^2; found {:.3g} um^2 in the "
          "spreading wedge (ratio {:.2f}, implied runout {:.3g} um TIR)\n",
          names[i], pred.frequency_per_mm, pred.variance_um2, det.band_variance_um2,
          det.ratio_measured_to_predicted, det.implied_runout_um);
    }
  }
  const std::string table = summary_table(names, set.layers, &set);

  // Build everything in a temporary directory beside the target, then swap it into place.
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  if (!fs::is_directory(parent, ec)) {
    throw OutputError(
        fmt::format("{}: directory {} does not exist", target.string(), parent.string()));
  }
  std::random_device rd;
  const fs::path tmp = parent / fmt::format(".{}.tmp-{:08x}", target.filename().string(), rd());
  if (!fs::create_directory(tmp, ec)) {
    throw OutputError(
        fmt::format("{}: cannot create a directory beside it: {}", target.string(), ec.message()));
  }
  try {
    write_text(tmp / "summary.txt", table);
    write_text(tmp / "summary.csv",
               csv_preamble(config, maps) + summary_csv(names, set.layers, &set));
    write_text(tmp / "cdf_band.csv", csv_preamble(config, maps) + cdf_csv(set, maps, names));
    write_text(tmp / "psd.csv", psd_text);
    ordered_json prov = {{"layerscope", version_json()},
                         {"command_line", command_line()},
                         {"config", config},
                         {"washboard", wb}};
    prov["inputs"] = ordered_json::array();
    for (const auto& m : maps) {
      prov["inputs"].push_back({{"layer", m.name},
                                {"file", m.info.provenance.at("input_file")},
                                {"sha256", m.info.provenance.at("input_sha256")}});
    }
    write_text(tmp / "provenance.json",
               prov.dump(2, ' ', false, ordered_json::error_handler_t::replace) + "\n");
    // Swap into place; on failure the previous directory is restored.
    if (fs::exists(target, ec)) {
      const fs::path old = parent / fmt::format(".{}.old-{:08x}", target.filename().string(), rd());
      fs::rename(target, old, ec);
      if (ec)
        throw OutputError(fmt::format("{}: cannot move aside: {}", target.string(), ec.message()));
      fs::rename(tmp, target, ec);
      if (ec) {
        std::error_code ec2;
        fs::rename(old, target, ec2);
        throw OutputError(
            fmt::format("{}: cannot move into place: {}", target.string(), ec.message()));
      }
      fs::remove_all(old, ec);
    } else {
      fs::rename(tmp, target, ec);
      if (ec)
        throw OutputError(
            fmt::format("{}: cannot move into place: {}", target.string(), ec.message()));
    }
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  std::cout << fmt::format("layerscope demo: fixture layer set {} ({} layers)\n\n",
                           set_file.string(), maps.size())
            << table << "\nwashboard (50 mm/s, 250 rpm, 15 um TIR):\n"
            << wb_text
            << fmt::format(
                   "\nwrote {}/{{summary.txt, summary.csv, cdf_band.csv, psd.csv, "
                   "provenance.json}}\n",
                   target.string());
}

}  // namespace

void add_demo(CLI::App& app) {
  auto o = std::make_shared<DemoOptions>();
  auto* sub = app.add_subcommand(
      "demo",
      "Main job on the shipped fixtures: metrics, CDF band, spectra and washboard of the "
      "fixture layer set, written to ./layerscope-demo/");
  sub->add_option(
      "--fixtures", o->fixtures,
      "Fixture directory (default: $LAYERSCOPE_FIXTURES or the source tree's fixtures/)");
  sub->add_option("-o,--output-dir", o->output, "Output directory")->capture_default_str();
  sub->add_flag("--force", o->force, "Replace an existing output directory");
  sub->callback([o] { run_demo(*o); });
}

}  // namespace layerscope::cli
