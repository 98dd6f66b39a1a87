// `layerscope defects MAP...`: bare patches, streaks and clumps of each map (OpenCV connected
// components), as CSV or JSON, with overlay figures on request.
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/defects.hpp"
#include "layerscope/reports/study.hpp"

namespace layerscope::cli {
namespace {

struct DefectsCliOptions {
  std::vector<std::string> maps;
  MapInputOptions input;
  DefectOptions defects;
  bool json = false, force = false;
  std::string output, overlay;
  std::vector<std::string> formats = {"png", "svg", "pdf"};
};

/// Overlay figures and component tables of every map into `dir` (built aside, moved into place).
void write_overlays(const std::vector<LayerMap>& maps, const std::vector<DefectReport>& reps,
                    const std::vector<std::string>& formats, reports::OutputDirectory& dir,
                    const std::string& preamble) {
  for (std::size_t i = 0; i < maps.size(); ++i) {
    const std::string name = display_name(maps[i]);
    const std::string stem = reports::file_stem(fs::path(name).filename().string()) + "_defects";
    const auto fig = reports::defect_overlay_options(maps[i], reps[i], "defects: " + name);
    for (const auto& f : formats)
      reports::render_map_figure(maps[i], fig, dir.path() / (stem + "." + f), false);
    write_text_atomically(dir.path() / (stem + "_components.csv"), false,
                          preamble + reports::defect_components_csv(reps[i]));
  }
}

void run_defects(DefectsCliOptions& o) {
  o.defects.validate();
  preflight({o.output}, o.force);
  if (!o.overlay.empty() && fs::exists(o.overlay) && !o.force) {
    throw OutputError(fmt::format("{}: exists (use --force to replace it)", o.overlay));
  }
  const auto maps = load_all(o.maps, o.input);
  std::vector<DefectReport> reps;
  for (const auto& m : maps) {
    try {
      reps.push_back(find_defects(m, o.defects));
    } catch (const AnalysisError& e) {
      throw AnalysisError(fmt::format("{}: {}", display_name(m), e.what()));
    }
  }
  const ordered_json config = {{"command", "defects"},
                               {"input", o.input.to_json()},
                               {"defects", reports::defect_options_json(o.defects)}};
  std::string text;
  if (o.json) {
    ordered_json j = {
        {"layerscope", version_json()}, {"command_line", command_line()}, {"config", config}};
    j["layers"] = ordered_json::array();
    for (std::size_t i = 0; i < maps.size(); ++i) {
      auto l = reports::defects_json(display_name(maps[i]), reps[i], true);
      l["file"] = maps[i].info.provenance.at("input_file");
      l["sha256"] = maps[i].info.provenance.at("input_sha256");
      j["layers"].push_back(std::move(l));
    }
    text = j.dump(2, ' ', false, ordered_json::error_handler_t::replace) + "\n";
  } else {
    text = csv_preamble(config, maps) + join_csv(reports::defects_csv_header());
    for (std::size_t i = 0; i < maps.size(); ++i)
      text += join_csv(reports::defects_csv_row(display_name(maps[i]), reps[i]));
  }
  // The overlay directory is drawn aside first; the table is written next and the directory
  // moved into place last, so a failure leaves neither behind.
  if (o.overlay.empty()) {
    emit(o.output, o.force, text);
    return;
  }
  reports::OutputDirectory dir(o.overlay, o.force);
  write_overlays(maps, reps, o.formats, dir, csv_preamble(config, maps));
  emit(o.output, o.force, text);
  try {
    dir.commit();
  } catch (...) {
    std::error_code ec;
    if (!o.output.empty() && o.output != "-") fs::remove(o.output, ec);
    throw;
  }
  std::cerr << fmt::format("overlays of {} map(s) in {}/\n", maps.size(), o.overlay);
}

}  // namespace

void add_defects(CLI::App& app) {
  auto o = std::make_shared<DefectsCliOptions>();
  auto* sub = app.add_subcommand(
      "defects",
      "Bare patches, streaks and clumps of effective-depth maps (8-connected components): "
      "counts, areas, lengths, widths, missing volumes; CSV (default) or JSON, overlays on "
      "request");
  sub->add_option("maps", o->maps, "Maps: file.h5 (all layers), file.h5:layer, or float32 TIFF")
      ->required();
  o->input.add(*sub);
  auto& d = o->defects;
  sub->add_flag("--json", o->json, "Print JSON (per map, with every component) instead of CSV");
  sub->add_option("-o,--output", o->output, "Write the CSV/JSON to a file (atomic)");
  sub->add_option("--overlay", o->overlay,
                  "Directory for each map's figure with the defects outlined (bare patches red, "
                  "streaks orange, clumps black) and a CSV of its components");
  sub->add_option("--formats", o->formats, "Overlay figure formats: png svg pdf")
      ->delimiter(',')
      ->check(CLI::IsMember({"png", "svg", "pdf"}))
      ->capture_default_str();
  sub->add_flag("--force", o->force, "Overwrite existing outputs");
  sub->add_option("--bare-threshold-um", d.bare.threshold_um,
                  "Bare patches: pixels with depth ≤ this (µm); default as for coverage: "
                  "k·median(σ) for X-ray maps, 0 for DEM maps");
  sub->add_option("--k-sigma", d.bare.k_sigma,
                  "Bare patches: k of the k·median(σ) threshold on maps with an uncertainty grid")
      ->capture_default_str();
  sub->add_option("--large-patch-mm2", d.large_patch_mm2,
                  "Report the area fraction in bare patches larger than this (mm²)")
      ->capture_default_str();
  sub->add_option("--streak-smooth-mm", d.streak_smooth_mm,
                  "Streaks: running median along x (spreading direction) over this length (mm)")
      ->capture_default_str();
  sub->add_option("--streak-depth-fraction", d.streak_depth_fraction,
                  "Streaks: smoothed depth below this fraction of the map's median, in (0, 1)")
      ->capture_default_str();
  sub->add_option("--streak-min-length-mm", d.streak_min_length_mm,
                  "Streaks: minimum length along the major axis (mm)")
      ->capture_default_str();
  sub->add_option("--streak-min-aspect", d.streak_min_aspect,
                  "Streaks: minimum length / mean width")
      ->capture_default_str();
  sub->add_option("--clump-k-sd", d.clump_k_sd, "Clumps: deeper than mean + k·sd")
      ->capture_default_str();
  sub->add_option("--clump-min-area-mm2", d.clump_min_area_mm2,
                  "Clumps: minimum area (mm²); smaller excursions are roughness")
      ->capture_default_str();
  sub->callback([o] { run_defects(*o); });
}

}  // namespace layerscope::cli
