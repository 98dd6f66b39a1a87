// `layerscope washboard`: roller-runout washboard prediction, and detection in a map.
#include <fmt/format.h>

#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/tables.hpp"

namespace layerscope::cli {
namespace {

struct WashboardOptions {
  double traverse = 0, rpm = 0, runout = -1, phi = 0;
  double diameter = 0, sim_diameter = 0;
  int harmonics = 3;
  std::string map;
  MapInputOptions input;
  double half_angle = 15.0, band_hw = 0.0;
  bool json = false, force = false;
  std::string output;
};

void run_washboard(const WashboardOptions& o) {
  preflight({o.output}, o.force);
  WashboardInput in;
  in.traverse_mm_s = o.traverse;
  in.rpm = o.rpm;
  in.runout_um = o.runout;
  in.packing_fraction = o.phi;
  in.harmonics = o.harmonics;
  std::vector<LayerMap> maps;
  std::optional<Summary> summary;
  if (!o.map.empty()) {
    maps = load_all({o.map}, o.input);
    if (maps.size() != 1) {
      throw InputError(
          fmt::format("{}: holds {} layers; name one as file.h5:layer", o.map, maps.size()));
    }
    const auto& info = maps[0].info;
    // Missing numbers come from the map's metadata.
    if (!(in.traverse_mm_s > 0) && info.traverse_mm_s) in.traverse_mm_s = *info.traverse_mm_s;
    if (in.rpm == 0 && info.roller_rpm) in.rpm = *info.roller_rpm;
    if (in.runout_um < 0 && info.runout_um) in.runout_um = *info.runout_um;
    summary = summarize(maps[0]);
    if (!(in.packing_fraction > 0) && summary->packing_fraction) {
      in.packing_fraction = *summary->packing_fraction;
      if (!(in.packing_fraction > 0.0 && in.packing_fraction <= 1.0)) {
        throw ConfigError(
            fmt::format("{}: packing fraction from the map (mean / nominal thickness) is {:.4g}, "
                        "outside (0, 1]; "
                        "give --packing-fraction",
                        o.map, in.packing_fraction));
      }
    }
  }
  auto need = [&](bool ok, const char* opt, const char* key) {
    if (!ok) {
      throw ConfigError(
          fmt::format("{} is required{}", opt,
                      o.map.empty() ? "" : fmt::format(" (the map has no '{}')", key)));
    }
  };
  need(in.traverse_mm_s > 0, "--traverse-mm-s", "traverse_mm_s");
  need(in.rpm != 0, "--rpm", "roller_rpm");
  need(in.runout_um >= 0, "--runout-um", "runout_um");
  need(in.packing_fraction > 0, "--packing-fraction", "nominal_thickness_um");
  const auto pred = predict_washboard(in);
  std::optional<double> sim_rpm;
  if (o.sim_diameter > 0) {
    if (!(o.diameter > 0)) throw ConfigError("--sim-diameter-mm needs --diameter-mm");
    sim_rpm = equivalent_rpm(in.rpm, o.diameter, o.sim_diameter);
  }
  std::optional<WashboardDetection> det;
  if (!maps.empty()) {
    PsdOptions po;
    const auto psd = psd_2d(maps[0], po);
    det = detect_washboard(psd, in, o.half_angle,
                           o.band_hw > 0 ? std::optional<double>(o.band_hw) : std::nullopt);
  }
  std::string text;
  if (o.json) {
    ordered_json j = {{"layerscope", version_json()}, {"command_line", command_line()}};
    j["prediction"] = washboard_json(in, pred);
    if (sim_rpm) {
      j["diameter_scaling"] = {{"diameter_mm", o.diameter},
                               {"sim_diameter_mm", o.sim_diameter},
                               {"equivalent_rpm", *sim_rpm},
                               {"rule", "equal surface speed: rpm * D = const"}};
    }
    if (det) {
      j["map"] = {{"map", display_name(maps[0])},
                  {"sha256", maps[0].info.provenance.at("input_sha256")}};
      j["detection"] = detection_json(*det);
    }
    text = j.dump(2, ' ', false, ordered_json::error_handler_t::replace) + "\n";
  } else {
    text = washboard_text(in, pred);
    if (sim_rpm) {
      text += fmt::format(
          "  equal surface speed: {:g} mm roller at {:g} rpm <-> {:g} mm roller at {:.4g} rpm\n",
          o.diameter, in.rpm, o.sim_diameter, *sim_rpm);
    }
    if (det) text += fmt::format("map {}\n", display_name(maps[0])) + detection_text(*det);
  }
  emit(o.output, o.force, text);
}

}  // namespace

void add_washboard(CLI::App& app) {
  auto o = std::make_shared<WashboardOptions>();
  auto* sub = app.add_subcommand(
      "washboard",
      "Predict the roller-runout washboard (period, frequency, amplitude, variance) "
      "and, with --map, find it in a map's spreading-direction spectrum");
  sub->add_option("--traverse-mm-s", o->traverse, "Traverse speed (mm/s)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--rpm", o->rpm, "Roller speed (rpm)");
  sub->add_option("--runout-um", o->runout, "Roller total indicated runout (µm)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--packing-fraction", o->phi, "Packing fraction of the layer (0..1]")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--harmonics", o->harmonics, "Number of harmonics to list")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  sub->add_option("--diameter-mm", o->diameter, "Roller diameter (mm), for --sim-diameter-mm")
      ->check(CLI::PositiveNumber);
  sub->add_option("--sim-diameter-mm", o->sim_diameter,
                  "Print the rpm of a roller of this diameter with the same surface speed")
      ->check(CLI::PositiveNumber);
  sub->add_option("--map", o->map, "Detect the washboard in this map (file.h5[:layer] or TIFF)");
  o->input.add(*sub);
  sub->add_option("--wedge-half-angle-deg", o->half_angle, "Spreading wedge half-angle (degrees)")
      ->check(CLI::Range(0.001, 90.0))
      ->capture_default_str();
  sub->add_option("--band-halfwidth-per-mm", o->band_hw, "Band half-width around f0; default 1.5/L")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--json", o->json, "Print JSON");
  sub->add_option("-o,--output", o->output, "Write to a file (atomic)");
  sub->add_flag("--force", o->force, "Overwrite an existing output file");
  sub->callback([o] { run_washboard(*o); });
}

}  // namespace layerscope::cli
