#include "layerscope/reports/compare.hpp"

#include <fmt/format.h>

#include <cmath>
#include <map>
#include <numbers>

#include "layerscope/error.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/store.hpp"

namespace layerscope::reports {
namespace {

std::string num(const std::optional<double>& v) {
  return format_number(v);
}

/// Where a parameter value lies between the smallest and the largest (log when all > 0).
double colour_fraction(const CompareResult& r, double p) {
  if (r.parameters.size() < 2) return 0.5;
  const double lo = r.parameters.front(), hi = r.parameters.back();
  if (r.log_parameter) return std::log(p / lo) / std::log(hi / lo);
  return (p - lo) / (hi - lo);
}

std::string layer_label(const CompareResult& r, const LayerComparison& c) {
  return c.parameter ? parameter_value_label(r.parameter_name, *c.parameter) : c.name;
}

std::string compare_csv(const CompareResult& r) {
  std::string out = join_csv({"layer",
                              "parameter",
                              "block_factor",
                              "w1_um",
                              "ks",
                              "band_exit",
                              "w1_um_noise_aware",
                              "ks_noise_aware",
                              "band_exit_noise_aware",
                              "mean_um",
                              "d_mean_um",
                              "d_mean_sd",
                              "variance_um2",
                              "d_variance_um2",
                              "d_variance_sd",
                              "d_variance_noise_aware_um2",
                              "d_variance_noise_aware_sd",
                              "skewness_g1",
                              "d_skewness_g1",
                              "d_skewness_sd",
                              "coverage",
                              "d_coverage",
                              "d_coverage_sd",
                              "packing_fraction",
                              "d_packing_fraction",
                              "d_packing_sd",
                              "psd_log_rms",
                              "psd_log_rms_noise_aware",
                              "psd_bins"});
  for (const auto& c : r.layers) {
    const auto& na = c.noise_aware;
    auto dv = [](const std::optional<Difference>& d) {
      return d ? std::pair(num(d->value), num(d->in_sd)) : std::pair(std::string(), std::string());
    };
    const auto [vna, vnasd] = dv(c.variance_noise_aware_um2);
    const auto [dp, dpsd] = dv(c.packing_fraction);
    out += join_csv({c.name,
                     num(c.parameter),
                     std::to_string(c.block_factor),
                     format_number(c.raw.w1_um),
                     format_number(c.raw.ks),
                     format_number(c.raw.band_exit),
                     na ? format_number(na->w1_um) : "",
                     na ? format_number(na->ks) : "",
                     na ? format_number(na->band_exit) : "",
                     format_number(c.summary.mean_um),
                     format_number(c.mean_um.value),
                     num(c.mean_um.in_sd),
                     format_number(c.summary.variance_um2),
                     format_number(c.variance_um2.value),
                     num(c.variance_um2.in_sd),
                     vna,
                     vnasd,
                     format_number(c.summary.skewness_g1),
                     format_number(c.skewness_g1.value),
                     num(c.skewness_g1.in_sd),
                     format_number(c.summary.coverage),
                     format_number(c.coverage.value),
                     num(c.coverage.in_sd),
                     num(c.summary.packing_fraction),
                     dp,
                     dpsd,
                     format_number(c.psd_log_rms),
                     num(c.psd_log_rms_noise_aware),
                     std::to_string(c.psd_bins)});
  }
  return out;
}

ordered_json best_match_json(const CompareResult& r, const ordered_json& settings) {
  ordered_json j = {{"layerscope", version_json()}, {"settings", settings}};
  j["parameter"] =
      r.parameter_name.empty() ? ordered_json(nullptr) : ordered_json(r.parameter_name);
  j["parameter_values"] = r.parameters;
  j["interpolation"] = r.log_parameter
                           ? "parabola in log10(parameter) through the minimum and its neighbours"
                           : "parabola in the parameter through the minimum and its neighbours";
  j["pixel_size_um"] = r.pixel_size_um;
  j["experiment"] = {{"layers", r.experiment_names},
                     {"block_factors", r.experiment_block_factors},
                     {"mean_um", r.experiment.mean_of_means_um},
                     {"sd_of_means_um", r.experiment.sd_of_means_um},
                     {"variance_um2", r.experiment.mean_of_variances_um2},
                     {"sd_of_variances_um2", r.experiment.sd_of_variances_um2}};
  j["noise"] = {{"model", to_string(r.noise)},
                {"median_sigma_um", json_number(r.noise_median_sigma_um)},
                {"mean_variance_um2", json_number(r.noise_mean_variance_um2)}};
  j["grid"] = {{"start_um", r.grid_start_um}, {"step_um", r.grid_step_um}, {"bins", r.grid_bins}};
  j["psd_band_per_mm"] = {json_number(r.psd_f_lo_per_mm), json_number(r.psd_f_hi_per_mm)};
  j["best"] = ordered_json::array();
  for (const auto& b : r.best) {
    ordered_json e = {
        {"distance", b.distance},
        {"member", nullptr},
        {"parameter", b.parameter},
        {"distance_value", json_number(b.distance_value)},
        {"at_edge", b.at_edge},
        {"verdict", b.at_edge ? "at the edge of the sweep" : "inside the sweep"},
        {"interpolated", json_number(b.interpolated)},
        {"interval_16_84", {json_number(b.lower_16), json_number(b.upper_84)}},
        {"member_interval_16_84", {json_number(b.member_lower_16), json_number(b.member_upper_84)}},
        {"resamples", b.resamples},
        {"resamples_at_edge", b.resamples_at_edge}};
    ordered_json members = ordered_json::array();
    for (const auto& c : r.layers)
      if (c.parameter && *c.parameter == b.parameter) members.push_back(c.name);
    e["member"] = members.size() == 1 ? members[0] : members;
    j["best"].push_back(e);
  }
  return j;
}

/// The experiment's band with every simulated CDF over it, coloured by the parameter.
LineFigure cdf_figure(const CompareResult& r, bool noise_aware) {
  LineFigure f;
  f.title = noise_aware ? "experiment against simulation: CDFs, simulation blurred by the noise"
                        : "experiment against simulation: CDFs";
  f.x_label = "effective depth t (µm)";
  f.y_label = "cumulative fraction F(t)";
  f.y_min = 0;
  f.y_max = 1;
  Series band;
  band.label = fmt::format("experiment ({}) ±{}σ", r.experiment_names.size(),
                           format_number(r.experiment.band_sigma));
  band.x = r.display_t_um;
  band.y = r.display_mean;
  band.lower = r.display_lower;
  band.upper = r.display_upper;
  f.series.push_back(band);
  for (const auto& c : r.layers) {
    Series s;
    s.label = layer_label(r, c);
    s.x = r.display_t_um;
    s.y = noise_aware ? c.cdf_noise_aware : c.cdf_raw;
    if (c.parameter) s.colour_fraction = colour_fraction(r, *c.parameter);
    f.series.push_back(s);
  }
  f.notes.push_back(fmt::format("experiment: {}", fmt::join(r.experiment_names, ", ")));
  if (noise_aware)
    f.notes.push_back(fmt::format("noise model: {}, median sigma {} um", to_string(r.noise),
                                  num(r.noise_median_sigma_um)));
  return f;
}

struct DistanceKind {
  const char* key;
  const char* title;
  const char* unit;
};

/// One distance against the parameter (raw and noise-aware), the best match's optimum and its
/// 16–84 % bootstrap interval as a horizontal bar at the minimum.
LineFigure distance_figure(const CompareResult& r, const DistanceKind& k,
                           const std::string& axis_label) {
  LineFigure f;
  f.title = fmt::format("{} against {}", k.title, axis_label);
  f.x_label = axis_label;
  f.y_label = fmt::format("{} ({})", k.title, k.unit);
  f.log_x = r.log_parameter;
  for (const std::string suffix : {"", "_noise_aware"}) {
    const std::string key = k.key + suffix;
    const BestMatch* best = nullptr;
    for (const auto& b : r.best)
      if (b.distance == key) best = &b;
    if (!best) continue;
    Series s;
    s.label = suffix.empty() ? "raw" : "noise-aware";
    s.markers = true;
    s.dashed = !suffix.empty();
    s.x = r.parameters;
    s.y = best->curve;
    f.series.push_back(s);
    Series opt;
    opt.label = fmt::format("{} optimum{}", s.label, best->at_edge ? " (edge)" : "");
    opt.markers = true;
    const double x = best->interpolated.value_or(best->parameter);
    if (best->lower_16) {
      opt.x = {*best->lower_16, x, *best->upper_84};
      opt.y = {best->distance_value, best->distance_value, best->distance_value};
    } else {
      opt.x = {x};
      opt.y = {best->distance_value};
    }
    f.series.push_back(opt);
  }
  f.notes.push_back(
      "optimum: interpolated minimum (the member's value at an edge), drawn at the smallest "
      "distance, with the 16-84 % bootstrap interval as a bar");
  return f;
}

/// Variance against mean: every simulated layer (coloured by the parameter), every experimental
/// layer, and the experiment's 95 % ellipse (mean ± the sample covariance of (mean, variance)
/// across its layers, scaled by sqrt(χ²₂(0.95)) = 2.448; degenerate below 3 layers).
LineFigure variance_mean_figure(const CompareResult& r) {
  LineFigure f;
  f.title = "variance against mean depth";
  f.x_label = "mean effective depth (µm)";
  f.y_label = "variance (µm²)";
  Series e;
  e.label = "experiment";
  e.points_only = true;
  for (const auto& s : r.experiment.layers) {
    e.x.push_back(s.mean_um);
    e.y.push_back(s.variance_um2);
  }
  const double n = static_cast<double>(e.x.size());
  const double mx = r.experiment.mean_of_means_um, my = r.experiment.mean_of_variances_um2;
  double sxx = 0, syy = 0, sxy = 0;
  for (std::size_t i = 0; i < e.x.size(); ++i) {
    sxx += (e.x[i] - mx) * (e.x[i] - mx);
    syy += (e.y[i] - my) * (e.y[i] - my);
    sxy += (e.x[i] - mx) * (e.y[i] - my);
  }
  f.series.push_back(e);
  if (n >= 2) {
    sxx /= n - 1, syy /= n - 1, sxy /= n - 1;
    // Principal axes of the covariance: eigenvalues l1,2 and the angle of the first.
    const double tr = sxx + syy, det = sxx * syy - sxy * sxy;
    const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
    const double l1 = tr / 2 + disc, l2 = std::max(0.0, tr / 2 - disc);
    const double th = 0.5 * std::atan2(2 * sxy, sxx - syy);
    const double k = 2.448;
    Series ell;
    ell.label = "experiment 95 %";
    for (int i = 0; i <= 72; ++i) {
      const double a = 2 * std::numbers::pi * i / 72.0;
      const double u = k * std::sqrt(l1) * std::cos(a), v = k * std::sqrt(l2) * std::sin(a);
      ell.x.push_back(mx + u * std::cos(th) - v * std::sin(th));
      ell.y.push_back(my + u * std::sin(th) + v * std::cos(th));
    }
    f.series.push_back(ell);
  }
  for (const auto& c : r.layers) {
    Series s;
    s.label = layer_label(r, c);
    s.points_only = true;
    s.x = {c.summary.mean_um};
    s.y = {c.summary.variance_um2};
    if (c.parameter) s.colour_fraction = colour_fraction(r, *c.parameter);
    f.series.push_back(s);
  }
  f.notes.push_back(
      "population variances; the ellipse is the 95 % region of a bivariate normal "
      "with the experimental layers' sample mean and covariance");
  return f;
}

}  // namespace

namespace {

struct ParameterNames {
  const char* key;
  const char* axis;    ///< axis label with the unit
  const char* legend;  ///< fmt pattern of one value with the unit
};
constexpr ParameterNames kParameterNames[] = {
    {"surface_energy_mj_m2", "surface energy γ (mJ/m²)", "γ = {} mJ/m²"},
    {"rpm", "roller speed (rpm)", "{} rpm"},
    {"traverse_mm_s", "traverse speed (mm/s)", "{} mm/s"},
    {"gap_um", "gap (µm)", "gap {} µm"},
    {"seed", "seed", "seed {}"}};

const ParameterNames* names_of(const std::string& name) {
  std::string key = name.substr(name.rfind('.') + 1);
  for (char& ch : key)
    ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  for (const auto& n : kParameterNames)
    if (key == n.key) return &n;
  return nullptr;
}

}  // namespace

std::string parameter_axis_label(const std::string& name) {
  const ParameterNames* n = names_of(name);
  return n ? n->axis : name;
}

std::string parameter_value_label(const std::string& name, double value) {
  const ParameterNames* n = names_of(name);
  const std::string v = format_significant(value, 4);
  return n ? fmt::format(fmt::runtime(n->legend), v) : fmt::format("{} = {}", name, v);
}

void write_comparison(const CompareResult& r, const std::string& axis_label,
                      const ordered_json& settings, const ComparisonSink& sink) {
  sink.table("compare.csv", compare_csv(r));
  sink.text("best_match.json", best_match_json(r, settings).dump(2) + "\n");
  sink.figure("compare_cdf", cdf_figure(r, false));
  if (r.noise != NoiseModel::off) sink.figure("compare_cdf_noise_aware", cdf_figure(r, true));
  if (!r.best.empty()) {
    for (const DistanceKind& k :
         {DistanceKind{"w1_um", "W1, area between the CDFs", "µm"},
          DistanceKind{"ks", "Kolmogorov-Smirnov statistic", "1"},
          DistanceKind{"band_exit", "fraction of the depths outside the band", "1"},
          DistanceKind{"psd_log_rms", "RMS of log10 PSD ratio", "decades"}}) {
      bool any = false;
      for (const auto& b : r.best)
        any = any || b.distance == k.key;
      if (any) sink.figure(std::string("compare_") + k.key, distance_figure(r, k, axis_label));
    }
  }
  sink.figure("compare_variance_mean", variance_mean_figure(r));
}

std::vector<std::optional<double>> parameter_values(const std::vector<LayerMap>& sim,
                                                    std::string& name) {
  if (name.empty()) {
    if (auto p = varying_parameter(sim)) name = p->substr(p->rfind('.') + 1);
  }
  std::vector<std::optional<double>> out;
  for (const auto& m : sim) {
    out.push_back(name.empty() ? std::nullopt : layer_parameter(m, name));
    if (!name.empty() && !out.back())
      throw InputError(fmt::format(
          "simulated layer {} has no parameter '{}' (attributes sweep_*; `sweep collect` writes "
          "them)",
          m.name, name));
  }
  return out;
}

CompareResult run_compare(const CompareRun& run, const fs::path& out, bool force,
                          const ordered_json& version, const std::string& command) {
  LoadOptions lo;
  lo.fallback_pixel_size_um = run.pixel_size_um;
  std::vector<LayerMap> exp, sim;
  for (const auto& ref : run.experiment)
    for (auto& m : load_maps(ref, lo))
      exp.push_back(std::move(m));
  for (const auto& ref : run.simulation)
    for (auto& m : load_maps(ref, lo))
      sim.push_back(std::move(m));
  std::string name = run.parameter;
  const auto params = parameter_values(sim, name);
  const CompareResult r = compare_layers(exp, sim, params, name, run.options);

  ordered_json settings = {{"experiment", run.experiment},
                           {"simulation", run.simulation},
                           {"parameter", name},
                           {"band_sigma", run.options.band_sigma},
                           {"noise", to_string(run.options.noise)},
                           {"grid_bins", run.options.grid_bins},
                           {"bootstrap_resamples", run.options.bootstrap_resamples},
                           {"bootstrap_block_px", run.options.bootstrap_block_px},
                           {"seed", run.options.seed},
                           {"psd_bins_per_decade", run.options.psd_bins_per_decade},
                           {"psd_window", to_string(run.options.psd_window)}};
  std::vector<LayerMap> inputs = exp;
  inputs.insert(inputs.end(), sim.begin(), sim.end());
  const std::string preamble = csv_preamble(settings, inputs, command);
  OutputDirectory dir(out, force);
  ComparisonSink sink;
  sink.table = [&](const std::string& n, const std::string& body) {
    write_text_atomically(dir.path() / n, false, preamble + body);
  };
  sink.text = [&](const std::string& n, const std::string& text) {
    write_text_atomically(dir.path() / n, false, text);
  };
  sink.figure = [&](const std::string& stem, LineFigure fig) {
    write_text_atomically(dir.path() / (stem + ".csv"), false, preamble + line_figure_csv(fig));
    for (Format f : run.formats)
      render_line_figure(fig, dir.path() / (stem + "." + to_string(f)), false);
  };
  write_comparison(r, parameter_axis_label(name), settings, sink);
  ordered_json prov = {{"layerscope", version}, {"command_line", command}, {"settings", settings}};
  prov["inputs"] = ordered_json::array();
  for (const auto& m : inputs) {
    ordered_json in = {{"layer", m.name}};
    for (const char* k : {"input_file", "input_sha256"})
      if (m.info.provenance.count(k)) in[k] = m.info.provenance.at(k);
    prov["inputs"].push_back(in);
  }
  write_text_atomically(dir.path() / "provenance.json", false, prov.dump(2) + "\n");
  dir.commit();
  return r;
}

}  // namespace layerscope::reports
