// The [defects] section and the [[renders]] entries of a study manifest: reading them, and
// writing their tables and figures into the report.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "layerscope/error.hpp"
#include "layerscope/reports/defects.hpp"
#include "layerscope/reports/tables.hpp"
#include "study_build.hpp"

namespace layerscope::reports {

void RenderSpec::validate(const std::string& where) const {
  auto bad = [&](const char* option, const std::string& why) {
    return ConfigError(fmt::format("{}: {} {}", where, option, why));
  };
  if (view != "top" && view != "side")
    throw bad("--view", fmt::format("'{}': expected top or side", view));
  if (colour != "height" && colour != "speed" && colour != "radius") {
    throw bad("--colour", fmt::format("'{}': expected height, speed or radius", colour));
  }
  if (!window_mm.empty()) {
    const bool finite =
        std::all_of(window_mm.begin(), window_mm.end(), [](double v) { return std::isfinite(v); });
    if (window_mm.size() != 4 || !finite || !(window_mm[1] > window_mm[0]) ||
        !(window_mm[3] > window_mm[2])) {
      throw bad("--window-mm",
                "expects four numbers x0,x1,y0,y1 (mm; z0,z1 for a side view) with x1 > x0 and "
                "y1 > y0");
    }
  }
  if (time_ms && !(std::isfinite(*time_ms) && *time_ms >= 0)) {
    throw bad("--time-ms", fmt::format("{}: expected a time ≥ 0 (ms)", *time_ms));
  }
  if (timestep && *timestep < 0) throw bad("--timestep", "must be ≥ 0");
  if (time_ms && timestep) throw bad("--time-ms", "and --timestep exclude each other");
}

namespace detail {

DefectsSpec read_defects_spec(ConfigReader& r) {
  DefectsSpec d;
  DefectOptions& o = d.options;
  o.bare.threshold_um = r.get<double>("defects.bare_threshold_um");
  o.bare.k_sigma = r.get_or<double>("defects.bare_k_sigma", o.bare.k_sigma);
  o.large_patch_mm2 = r.get_or<double>("defects.large_patch_mm2", o.large_patch_mm2);
  o.streak_smooth_mm = r.get_or<double>("defects.streak_smooth_mm", o.streak_smooth_mm);
  o.streak_depth_fraction =
      r.get_or<double>("defects.streak_depth_fraction", o.streak_depth_fraction);
  o.streak_min_length_mm = r.get_or<double>("defects.streak_min_length_mm", o.streak_min_length_mm);
  o.streak_min_aspect = r.get_or<double>("defects.streak_min_aspect", o.streak_min_aspect);
  o.clump_k_sd = r.get_or<double>("defects.clump_k_sd", o.clump_k_sd);
  o.clump_min_area_mm2 = r.get_or<double>("defects.clump_min_area_mm2", o.clump_min_area_mm2);
  try {
    o.validate();
  } catch (const ConfigError& e) {
    // "--streak-depth-fraction" → "defects.streak_depth_fraction"
    std::string m = e.what();
    const auto at = m.find("--");
    const auto end = m.find(' ', at);
    if (at != std::string::npos) {
      std::string key = m.substr(at + 2, end - at - 2);
      std::replace(key.begin(), key.end(), '-', '_');
      if (key == "k_sigma") key = "bare_k_sigma";
      m.replace(at, end - at, "key 'defects." + key + "'");
    }
    throw ConfigError(fmt::format("{}: {}", r.file(), m));
  }
  return d;
}

std::vector<RenderSpec> read_render_specs(ConfigReader& r, const fs::path& base) {
  std::vector<RenderSpec> out;
  const toml::node* n = r.node("renders");
  if (!n) return out;
  const toml::array* arr = n->as_array();
  if (!arr) {
    throw ConfigError(
        fmt::format("{}: 'renders' must be an array of tables ([[renders]])", r.file()));
  }
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const std::string p = fmt::format("renders[{}]", i);
    if (!arr->get(i)->is_table()) {
      throw ConfigError(fmt::format("{}: {} must be a table ([[renders]])", r.file(), p));
    }
    RenderSpec s;
    s.line = static_cast<int>(arr->get(i)->source().begin.line);
    s.file = r.require<std::string>(p + ".file");
    s.resolved = fs::path(s.file).is_absolute() ? fs::path(s.file) : base / s.file;
    s.view = r.get_or<std::string>(p + ".view", s.view);
    s.colour = r.get_or<std::string>(p + ".colour", s.colour);
    s.time_ms = r.get<double>(p + ".time_ms");
    if (auto ts = r.get<double>(p + ".timestep")) {
      if (!(*ts >= 0 && *ts <= 9.0e15 && std::floor(*ts) == *ts)) {
        throw ConfigError(fmt::format("{}: key '{}.timestep' (line {}) must be a whole number ≥ 0",
                                      r.file(), p, s.line));
      }
      s.timestep = static_cast<long long>(*ts);
    }
    s.units = r.get<std::string>(p + ".units");
    if (const toml::node* w = r.node(p + ".window_mm")) {
      const auto* a = w->as_array();
      for (std::size_t k = 0; a && k < a->size(); ++k)
        s.window_mm.push_back(a->get(k)->value<double>().value_or(std::nan("")));
      if (!a) s.window_mm = {std::nan("")};
    }
    const std::string where = fmt::format("{}: {} (line {})", r.file(), p, s.line);
    s.validate(where);
    std::error_code ec;
    if (!fs::is_regular_file(s.resolved, ec)) {
      throw ConfigError(fmt::format("{}: {}: no such file", where, s.resolved.string()));
    }
    const std::string time = s.time_ms ? fmt::format("_t{:g}ms", *s.time_ms) : "";
    s.label =
        r.get_or<std::string>(p + ".label", fs::path(s.file).stem().string() + "_" + s.view + time);
    for (const auto& o : out)
      if (file_stem(o.label) == file_stem(s.label)) {
        throw ConfigError(
            fmt::format("{}: label '{}' is used twice; give each render its own", where, s.label));
      }
    out.push_back(std::move(s));
  }
  return out;
}

ordered_json render_spec_json(const RenderSpec& s) {
  return {{"file", s.file},
          {"view", s.view},
          {"colour", s.colour},
          {"window_mm", s.window_mm},
          {"time_ms", json_number(s.time_ms)},
          {"timestep", s.timestep ? ordered_json(*s.timestep) : ordered_json(nullptr)},
          {"units", s.units ? ordered_json(*s.units) : ordered_json(nullptr)},
          {"label", s.label}};
}

namespace {

struct DefectMetric {
  const char* name;
  const char* title;
  const char* unit;
  double (*get)(const DefectReport&);
};
const DefectMetric kDefectMetrics[] = {
    {"bare_area_fraction", "bare area fraction", "1",
     [](const DefectReport& r) { return r.bare.area_fraction; }},
    {"streaks_per_cm2", "streaks", "1/cm²",
     [](const DefectReport& r) { return r.streaks.count_per_cm2; }},
    {"streak_missing_volume_fraction", "missing volume in streaks", "fraction",
     [](const DefectReport& r) { return r.streaks.missing_volume_fraction; }},
    {"clumps_per_cm2", "clumps", "1/cm²",
     [](const DefectReport& r) { return r.clumps.count_per_cm2; }},
};

/// The sweep panel: each defect metric against the sweep parameter, one series per group (mean
/// and sample sd over a group's layers at one value).
void write_defect_sweep(Study& st, const std::vector<DefectReport>& reps) {
  const SweepSpec& sw = *st.manifest.sweep;
  for (const auto& mt : kDefectMetrics) {
    LineFigure fig;
    fig.title = fmt::format("{} against {}", mt.title, sw.axis_label);
    fig.x_label = sw.axis_label;
    fig.y_label = fmt::format("{} ({})", mt.title, mt.unit);
    for (const auto& g : st.groups) {
      if (!sw.includes(g)) continue;
      std::map<double, std::vector<double>> by;
      for (std::size_t i = 0; i < st.entries.size(); ++i)
        if (st.entries[i].group == g)
          by[st.entries[i].params.at(sw.parameter)].push_back(mt.get(reps[i]));
      Series s;
      s.label = g;
      s.markers = true;
      for (const auto& [x, ys] : by) {
        double mean = 0, ss = 0;
        for (double y : ys)
          mean += y;
        mean /= static_cast<double>(ys.size());
        for (double y : ys)
          ss += (y - mean) * (y - mean);
        s.x.push_back(x);
        s.y.push_back(mean);
        s.error.push_back(ys.size() > 1 ? std::sqrt(ss / static_cast<double>(ys.size() - 1)) : 0);
      }
      fig.series.push_back(std::move(s));
    }
    fig.notes.push_back("y: mean over the group's layers at each value; error: sample sd (J - 1)");
    write_line_figure(st, std::string("sweep_defects_") + mt.name, fig);
  }
}

}  // namespace

void write_defects_section(Study& st) {
  if (!st.manifest.defects) return;
  const DefectOptions& o = st.manifest.defects->options;
  std::vector<DefectReport> reps;
  std::vector<std::string> head = defects_csv_header();
  head.insert(head.begin() + 1, "group");
  std::string body = join_csv(head);
  for (const auto& e : st.entries) {
    DefectReport r;
    try {
      r = find_defects(e.map, o);
    } catch (const AnalysisError& err) {
      throw AnalysisError(fmt::format("layer {}: {}", e.label, err.what()));
    }
    auto row = defects_csv_row(e.label, r);
    row.insert(row.begin() + 1, e.group);
    body += join_csv(row);
    const std::string stem = "defects_" + e.stem;
    const MapFigureOptions fig = defect_overlay_options(e.map, r, e.label + ": defects");
    st.figure(stem, [&](const fs::path& p) { render_map_figure(e.map, fig, p, false); });
    st.table(stem + "_components.csv", defect_components_csv(r));
    reps.push_back(std::move(r));
    st.progress("defects " + e.label);
  }
  st.table("defects.csv", body);
  if (st.manifest.sweep) write_defect_sweep(st, reps);
}

void write_renders_section(Study& st) {
  for (const auto& spec : st.manifest.renders) {
    const DiscFigure fig = st.render(spec);
    const std::string stem = "render_" + file_stem(spec.label);
    st.table(stem + ".csv", disc_figure_csv(fig));
    st.figure(stem, [&](const fs::path& p) { render_disc_figure(fig, p, false); });
    st.progress("render " + spec.label);
  }
}

}  // namespace detail
}  // namespace layerscope::reports
