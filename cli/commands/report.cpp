// `layerscope report MANIFEST`: a study's tables, figures and index from its TOML manifest.
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/studies/render.hpp"

namespace layerscope::cli {
namespace {

struct ReportOptions {
  std::vector<std::string> inputs;
  double pixel_size_um = 0;
  std::string output;
  std::vector<std::string> formats;
  bool no_maps = false, force = false;
};

void run_report(const ReportOptions& o) {
  const bool manifest = o.inputs.size() == 1 && fs::path(o.inputs[0]).extension() == ".toml";
  if (manifest && o.pixel_size_um > 0) {
    throw ConfigError(
        fmt::format("{}: --pixel-size-um is for maps named on the command line; in a manifest give "
                    "pixel_size_um to the TIFF layer's [[layers]] entry",
                    o.inputs[0]));
  }
  for (const auto& in : o.inputs) {
    if (!manifest && fs::path(in).extension() == ".toml") {
      throw ConfigError(fmt::format(
          "{}: a study manifest is reported alone (one manifest, or maps, per report)", in));
    }
  }
  auto m = manifest ? reports::load_study_manifest(o.inputs[0])
                    : reports::study_of_maps(o.inputs, o.pixel_size_um);
  if (!o.formats.empty()) {
    m.formats.clear();
    for (const auto& f : o.formats)
      m.formats.push_back(reports::format_from_string(f));
  }
  if (o.no_maps) m.maps = false;
  // "study.toml" → study-report; "layer.h5:layer_2" → layer-report.
  const std::string first = manifest ? o.inputs[0] : o.inputs[0].substr(0, o.inputs[0].rfind(':'));
  fs::path out =
      o.output.empty() ? fs::path(fs::path(first).stem().string() + "-report") : fs::path(o.output);
  if (!out.has_filename()) out = out.parent_path();
  const auto r =
      reports::run_study(m, out, o.force, version_json(), command_line(), studies::particle_figure);
  std::cout << fmt::format(
      "layerscope report: {} ({} layers): {} tables, {} figures in {}/ "
      "(index.html)\n",
      m.title, r.layers, r.tables.size(), r.figures.size(), out.string());
}

}  // namespace

void add_report(CLI::App& app) {
  auto o = std::make_shared<ReportOptions>();
  auto* sub = app.add_subcommand(
      "report",
      "Tables (CSV), figures (maps with colour and scale bars, CDF bands, PSD spectra, sweeps; "
      "PNG/SVG/PDF, each with the CSV it plots) and an index.html from a study manifest (TOML) "
      "or from maps named on the command line");
  sub->add_option("inputs", o->inputs,
                  "A study manifest (TOML), e.g. fixtures/studies/ti64_set.toml, or maps "
                  "(file.h5, file.h5:layer, map.tif) reported as one group with the defaults")
      ->required();
  sub->add_option("--pixel-size-um", o->pixel_size_um,
                  "Pixel size (µm) of TIFF maps named on the command line; overrides their tags")
      ->check(CLI::PositiveNumber);
  sub->add_option("-o,--output-dir", o->output,
                  "Output directory (default: <name of the manifest or first map>-report in the "
                  "current directory)");
  sub->add_option("--formats", o->formats, "Figure formats, overriding study.formats: png svg pdf")
      ->delimiter(',')
      ->check(CLI::IsMember({"png", "svg", "pdf"}));
  sub->add_flag("--no-maps", o->no_maps, "Leave out the per-layer map figures");
  sub->add_flag("--force", o->force, "Replace an existing output directory");
  sub->callback([o] { run_report(*o); });
}

}  // namespace layerscope::cli
