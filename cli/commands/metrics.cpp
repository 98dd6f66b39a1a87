// `layerscope metrics MAP...`: summary statistics of effective-depth maps (and of a layer set).
#include <fmt/format.h>

#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/tables.hpp"

namespace layerscope::cli {
namespace {

struct MetricsOptions {
  std::vector<std::string> maps;
  MapInputOptions input;
  bool json = false, csv = false, set = false, force = false;
  std::string output, cdf_output;
  double nominal_um = 0.0, coverage_k = 3.0, coverage_threshold_um = -1.0;
  std::vector<double> percentiles = {1, 5, 10, 25, 50, 75, 90, 95, 99};
  double cdf_step_um = 0.0;
  double band_sigma = 3.0;
};

void run_metrics(const MetricsOptions& o) {
  if (o.json && o.csv) throw ConfigError("--json and --csv exclude each other");
  if (!o.cdf_output.empty() && !o.set) throw ConfigError("--cdf needs --set");
  preflight({o.output, o.cdf_output}, o.force);
  auto maps = load_all(o.maps, o.input);
  LayerSetOptions so;
  so.summary.percentiles = o.percentiles;
  so.summary.coverage.k_sigma = o.coverage_k;
  if (o.coverage_threshold_um >= 0.0) so.summary.coverage.threshold_um = o.coverage_threshold_um;
  if (o.nominal_um > 0.0) so.summary.nominal_thickness_um = o.nominal_um;
  so.band_sigma = o.band_sigma;
  std::vector<std::string> names;
  for (const auto& m : maps)
    names.push_back(display_name(m));
  std::vector<Summary> sums;
  std::unique_ptr<LayerSetStats> set;
  if (o.set) {
    if (o.cdf_step_um > 0.0) {
      // Grid over the common range of all layers at the requested step.
      double lo = 1e300, hi = -1e300;
      for (const auto& m : maps) {
        auto s = summarize(m, so.summary);
        lo = std::min(lo, s.min_um), hi = std::max(hi, s.max_um);
      }
      if (so.summary.nominal_thickness_um || maps[0].info.nominal_thickness_um)
        lo = std::min(lo, 0.0);
      const double count = std::ceil((hi - lo) / o.cdf_step_um) + 1.0;
      if (!(count <= static_cast<double>(kMaxCdfPoints))) {
        throw ConfigError(
            fmt::format("--cdf-step-um {} gives more than {} CDF points over {}..{} um",
                        o.cdf_step_um, kMaxCdfPoints, lo, hi));
      }
      so.grid = CdfGrid{lo, o.cdf_step_um, static_cast<std::size_t>(count)};
    }
    set = std::make_unique<LayerSetStats>(summarize_set(maps, names, so));
    sums = set->layers;
  } else {
    for (const auto& m : maps)
      sums.push_back(summarize(m, so.summary));
  }
  const ordered_json config = {
      {"command", "metrics"},
      {"input", o.input.to_json()},
      {"nominal_thickness_um",
       o.nominal_um > 0 ? ordered_json(o.nominal_um) : ordered_json(nullptr)},
      {"coverage_k_sigma", o.coverage_k},
      {"coverage_threshold_um", o.coverage_threshold_um >= 0 ? ordered_json(o.coverage_threshold_um)
                                                             : ordered_json(nullptr)},
      {"percentiles", o.percentiles},
      {"set", o.set},
      {"band_sigma", o.band_sigma}};
  std::string text;
  if (o.json) {
    ordered_json j = {
        {"layerscope", version_json()}, {"command_line", command_line()}, {"config", config}};
    j["inputs"] = ordered_json::array();
    for (const auto& m : maps) {
      j["inputs"].push_back({{"map", display_name(m)},
                             {"file", m.info.provenance.at("input_file")},
                             {"sha256", m.info.provenance.at("input_sha256")}});
    }
    j["layers"] = ordered_json::array();
    for (std::size_t i = 0; i < sums.size(); ++i)
      j["layers"].push_back(summary_json(names[i], sums[i]));
    if (set) j["set"] = set_json(*set);
    text = j.dump(2, ' ', false, ordered_json::error_handler_t::replace) + "\n";
  } else if (o.csv) {
    text = csv_preamble(config, maps) + summary_csv(names, sums, set.get());
  } else {
    text = summary_table(names, sums, set.get());
  }
  // Both outputs are composed first and written together, so a failure leaves neither behind.
  std::string cdf_text;
  if (set && !o.cdf_output.empty())
    cdf_text = csv_preamble(config, maps) + cdf_csv(*set, maps, names);
  if (o.cdf_output.empty() || o.output.empty() || o.output == "-") {
    if (!o.cdf_output.empty()) emit(o.cdf_output, o.force, cdf_text);
    emit(o.output, o.force, text);
    return;
  }
  auto text_writer = [](const std::string& t) {
    return [t](const fs::path& tmp) { write_text_atomically(tmp, true, t); };
  };
  write_files_together({{o.cdf_output, text_writer(cdf_text)}, {o.output, text_writer(text)}},
                       o.force);
}

}  // namespace

void add_metrics(CLI::App& app) {
  auto o = std::make_shared<MetricsOptions>();
  auto* sub = app.add_subcommand("metrics",
                                 "Summary statistics of effective-depth maps: mean, "
                                 "variance, skewness, percentiles, coverage, packing "
                                 "fraction; layer-set CDF band with --set");
  sub->add_option("maps", o->maps, "Maps: file.h5 (all layers), file.h5:layer, or float32 TIFF")
      ->required();
  o->input.add(*sub);
  sub->add_flag("--json", o->json, "Print JSON instead of a table");
  sub->add_flag("--csv", o->csv, "Print CSV (one row per map) instead of a table");
  sub->add_flag("--set", o->set, "Treat the maps as repeated layers of one condition");
  sub->add_option("--cdf", o->cdf_output, "With --set: write the mean CDF and its band as CSV");
  sub->add_option("--cdf-step-um", o->cdf_step_um,
                  "CDF grid step (µm); default 0.5 µm over 0..2 h0, or 400 points over the data")
      ->check(CLI::PositiveNumber);
  sub->add_option("--band-sigma", o->band_sigma, "Half-width of the CDF band in sd")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("-o,--output", o->output, "Write the table/JSON/CSV to a file (atomic)");
  sub->add_flag("--force", o->force, "Overwrite existing output files");
  sub->add_option("--nominal-um", o->nominal_um,
                  "Nominal layer thickness h0 (µm) for the packing fraction; overrides the map's")
      ->check(CLI::PositiveNumber);
  sub->add_option("--coverage-k", o->coverage_k,
                  "Coverage threshold k·median(σ) for maps with an uncertainty grid")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_option("--coverage-threshold-um", o->coverage_threshold_um,
                  "Explicit coverage threshold (µm); default 0 for maps without uncertainty")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--percentiles", o->percentiles, "Percentiles to report (numpy 'linear')")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  sub->callback([o] { run_metrics(*o); });
}

}  // namespace layerscope::cli
