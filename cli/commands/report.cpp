// `layerscope report MANIFEST`: a study's tables, figures and index from its TOML manifest.
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/reports/study.hpp"

namespace layerscope::cli {
namespace {

struct ReportOptions {
  std::string manifest;
  std::string output;
  std::vector<std::string> formats;
  bool no_maps = false, force = false;
};

void run_report(const ReportOptions& o) {
  auto m = reports::load_study_manifest(o.manifest);
  if (!o.formats.empty()) {
    m.formats.clear();
    for (const auto& f : o.formats)
      m.formats.push_back(reports::format_from_string(f));
  }
  if (o.no_maps) m.maps = false;
  const fs::path out = o.output.empty() ? fs::path(fs::path(o.manifest).stem().string() + "-report")
                                        : fs::path(o.output);
  const auto r = reports::run_study(m, out, o.force, version_json(), command_line());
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
      "PNG/SVG/PDF, each with the CSV it plots) and an index.html from a study manifest (TOML)");
  sub->add_option("manifest", o->manifest,
                  "Study manifest (TOML), e.g. fixtures/studies/ti64_set.toml")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output-dir", o->output,
                  "Output directory (default: <manifest name>-report in the current directory)");
  sub->add_option("--formats", o->formats, "Figure formats, overriding study.formats: png svg pdf")
      ->delimiter(',')
      ->check(CLI::IsMember({"png", "svg", "pdf"}));
  sub->add_flag("--no-maps", o->no_maps, "Leave out the per-layer map figures");
  sub->add_flag("--force", o->force, "Replace an existing output directory");
  sub->callback([o] { run_report(*o); });
}

}  // namespace layerscope::cli
