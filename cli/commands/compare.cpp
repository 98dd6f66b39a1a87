// `layerscope compare`: measured layers against simulated ones (distances, best-matching
// parameter with a bootstrap interval, figures).
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "layerscope/reports/compare.hpp"

namespace layerscope::cli {
namespace {

struct CompareCliOptions {
  reports::CompareRun run;
  std::string noise = "sigma-distribution";
  std::string output = "compare";
  std::vector<std::string> formats;
  bool force = false;
};

void print_summary(const CompareResult& r, const std::string& out) {
  std::cout << fmt::format(
      "layerscope compare: {} experimental against {} simulated layers at {} µm "
      "pixels; noise model {}\n",
      r.experiment_names.size(), r.layers.size(), format_significant(r.pixel_size_um, 4),
      to_string(r.noise));
  for (const auto& c : r.layers) {
    std::cout << fmt::format("  {:<32} {:>10}  W1 {:>8} µm  KS {:>6}", c.name,
                             c.parameter ? format_significant(*c.parameter, 4) : "",
                             format_significant(c.raw.w1_um, 4), format_significant(c.raw.ks, 3));
    if (c.noise_aware)
      std::cout << fmt::format("  noise-aware W1 {:>8} µm  KS {:>6}",
                               format_significant(c.noise_aware->w1_um, 4),
                               format_significant(c.noise_aware->ks, 3));
    std::cout << "\n";
  }
  for (const auto& b : r.best) {
    std::string where =
        b.at_edge ? fmt::format("{} (at the edge of the sweep)", format_significant(b.parameter, 4))
                  : fmt::format("{}, interpolated {}", format_significant(b.parameter, 4),
                                format_significant(b.interpolated, 4));
    if (b.lower_16)
      where +=
          fmt::format(", 16-84 % [{}, {}], member [{}, {}], over {} resamples ({} at an edge)",
                      format_significant(*b.lower_16, 4), format_significant(*b.upper_84, 4),
                      format_significant(*b.member_lower_16, 4),
                      format_significant(*b.member_upper_84, 4), b.resamples, b.resamples_at_edge);
    std::cout << fmt::format("  best by {:<24} {} = {}\n", b.distance, r.parameter_name, where);
  }
  std::cout << fmt::format("compare.csv, best_match.json and figures in {}/\n", out);
}

void run_compare(CompareCliOptions& o) {
  o.run.options.noise = noise_model_from_string(o.noise);
  if (!o.formats.empty()) {
    o.run.formats.clear();
    for (const auto& f : o.formats)
      o.run.formats.push_back(reports::format_from_string(f));
  }
  const auto r = reports::run_compare(o.run, o.output, o.force, version_json(), command_line());
  print_summary(r, o.output);
}

}  // namespace

void add_compare(CLI::App& app) {
  auto o = std::make_shared<CompareCliOptions>();
  auto* sub = app.add_subcommand(
      "compare",
      "Measured layers against simulated ones: CDF distances (W1, KS, band exit), moment and PSD "
      "differences, the best-matching parameter with a bootstrap interval, and figures");
  sub->add_option("-e,--experiment", o->run.experiment,
                  "Experimental maps (file.h5, file.h5:layer, map.tif): one set of J layers")
      ->required();
  sub->add_option("-s,--simulation", o->run.simulation,
                  "Simulated maps, e.g. a `sweep collect` output's layers.h5")
      ->required();
  sub->add_option("-p,--parameter", o->run.parameter,
                  "The simulation parameter to match (a sweep key or its last part, e.g. "
                  "surface_energy_mj_m2); default: the one that varies across the layers");
  sub->add_option("-o,--output-dir", o->output, "Output directory")->capture_default_str();
  sub->add_option("--pixel-size-um", o->run.pixel_size_um,
                  "Pixel size (µm) of TIFF maps; overrides their tags")
      ->check(CLI::PositiveNumber);
  sub->add_option("--noise", o->noise,
                  "Blur the simulation by the experiment's noise before the noise-aware distances: "
                  "sigma-distribution, median-sigma or off")
      ->check(CLI::IsMember({"off", "median-sigma", "sigma-distribution"}))
      ->capture_default_str();
  sub->add_option("--band-sigma", o->run.options.band_sigma,
                  "Half-width of the experiment's CDF band, in sample sds across its layers")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--bootstrap", o->run.options.bootstrap_resamples,
                  "Bootstrap resamples of the experiment (layers, then pixel blocks); 0: none")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  sub->add_option("--block-px", o->run.options.bootstrap_block_px,
                  "Side (pixels) of the blocks the bootstrap resamples")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  sub->add_option("--seed", o->run.options.seed, "Seed of the bootstrap")->capture_default_str();
  sub->add_option("--grid-bins", o->run.options.grid_bins,
                  "Bins of the common depth grid the CDFs are evaluated on")
      ->check(CLI::Range(64, 65536))
      ->capture_default_str();
  sub->add_option("--formats", o->formats, "Figure formats: png svg pdf")
      ->delimiter(',')
      ->check(CLI::IsMember({"png", "svg", "pdf"}));
  sub->add_flag("--force", o->force, "Replace an existing output directory");
  sub->callback([o] { run_compare(*o); });
}

}  // namespace layerscope::cli
