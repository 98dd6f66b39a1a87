// `layerscope psd MAP`: radial and ±θ wedge spectra of effective-depth maps.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/tables.hpp"

namespace layerscope::cli {
namespace {

struct PsdCliOptions {
  std::string map;
  MapInputOptions input;
  std::string output;
  bool store = false, force = false;
  std::string bins = "log";
  int per_decade = 8;
  double bin_width = 0.0;
  std::vector<double> edges;
  std::string window = "none", detrend = "mean", axis = "x";
  double half_angle = 15.0;
};

void run_psd(const PsdCliOptions& o) {
  preflight({o.output}, o.force);
  PsdOptions po;
  po.window = o.window == "hann" ? Window::hann : Window::none;
  po.detrend = o.detrend == "plane" ? Detrend::plane : Detrend::mean;
  po.spreading_axis = o.axis == "y" ? SpreadingAxis::y : SpreadingAxis::x;
  auto maps = load_all({o.map}, o.input);
  if (o.store && maps.front().info.provenance.at("input_format") != "hdf5") {
    throw ConfigError(fmt::format("{}: --store needs an HDF5 layer file, not a TIFF", o.map));
  }
  const ordered_json config = {
      {"command", "psd"},
      {"input", o.input.to_json()},
      {"normalisation", "P = |DFT|^2 / N^2 per cell; sum over all cells = population variance"},
      {"detrend", to_string(po.detrend)},
      {"window", to_string(po.window)},
      {"spreading_axis", to_string(po.spreading_axis)},
      {"bins", o.bins},
      {"bins_per_decade", o.per_decade},
      {"bin_width_per_mm", o.bin_width},
      {"edges_per_mm", o.edges},
      {"wedge_half_angle_deg", o.half_angle}};
  std::string text = csv_preamble(config, maps) + spectra_csv_header();
  std::vector<std::pair<std::string, PsdSpectra>> results;
  for (const auto& m : maps) {
    const Psd2D psd = psd_2d(m, po);
    SpectrumBins bins;
    if (!o.edges.empty() || o.bins == "explicit")
      bins = explicit_bins(o.edges, o.bins != "linear");
    else if (o.bins == "linear") {
      bins = linear_bins(psd, o.bin_width > 0 ? o.bin_width : psd.df_x_per_mm);
    } else {
      bins = log_bins(psd, o.per_decade);
    }
    auto sp = psd_spectra(psd, bins, o.half_angle);
    spdlog::info(
        "{}: {}×{} px analysed (crop at row {}, col {}), variance {:.6g} um^2, "
        "sum over radial bins + remainders {:.6g} um^2, corner remainder {:.3g} um^2",
        display_name(m), psd.ny, psd.nx, psd.crop_row, psd.crop_col, psd.variance_um2,
        sp.radial.total_variance_um2, sp.radial.beyond_variance_um2);
    text += spectra_csv_rows(m.name, sp);
    results.emplace_back(m.name, std::move(sp));
  }
  if (o.store) {
    std::map<std::string, std::string> attrs;
    for (auto& [k, v] : config.items())
      attrs["config_" + k] = v.is_string()
                                 ? v.get<std::string>()
                                 : v.dump(-1, ' ', false, ordered_json::error_handler_t::replace);
    attrs["layerscope_version"] = version_json().dump();
    store_spectra_h5(maps.front().info.provenance.at("input_file"), results, attrs, o.force);
  }
  emit(o.output, o.force, text);
}

}  // namespace

void add_psd(CLI::App& app) {
  auto o = std::make_shared<PsdCliOptions>();
  auto* sub = app.add_subcommand(
      "psd",
      "2-D PSD (sums to the variance) integrated radially and in wedges about the "
      "spreading and transverse directions; CSV out");
  sub->add_option("map", o->map, "Map: file.h5 (all layers), file.h5:layer, or float32 TIFF")
      ->required();
  o->input.add(*sub);
  sub->add_option("-o,--output", o->output, "CSV file (default: standard output)");
  sub->add_flag("--store", o->store,
                "Also store the spectra in the HDF5 file under /layers/<name>/psd");
  sub->add_flag("--force", o->force, "Overwrite an existing output file or stored spectra");
  sub->add_option("--bins", o->bins, "Bin scheme")
      ->check(CLI::IsMember({"log", "linear", "explicit"}))
      ->capture_default_str();
  sub->add_option("--bins-per-decade", o->per_decade, "Log bins per decade")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  sub->add_option("--bin-width-per-mm", o->bin_width, "Linear bin width (mm^-1); default 1/L_x")
      ->check(CLI::PositiveNumber);
  sub->add_option("--edges", o->edges, "Explicit bin edges in mm^-1, comma-separated")
      ->delimiter(',');
  sub->add_option("--window", o->window, "Window before the FFT (hann: mean(w^2) = 1)")
      ->check(CLI::IsMember({"none", "hann"}))
      ->capture_default_str();
  sub->add_option("--detrend", o->detrend, "Removed before the FFT")
      ->check(CLI::IsMember({"mean", "plane"}))
      ->capture_default_str();
  sub->add_option("--wedge-half-angle-deg", o->half_angle, "Wedge half-angle (degrees)")
      ->check(CLI::Range(0.001, 90.0))
      ->capture_default_str();
  sub->add_option("--spreading-axis", o->axis, "Map axis along the spreading direction")
      ->check(CLI::IsMember({"x", "y"}))
      ->capture_default_str();
  sub->callback([o] { run_psd(*o); });
}

}  // namespace layerscope::cli
