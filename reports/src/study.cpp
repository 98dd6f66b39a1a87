#include "layerscope/reports/study.hpp"

#include <fcntl.h>
#include <stdio.h>

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>
#include <set>
#include <tuple>

#include "index_page.hpp"
#include "layerscope/config_reader.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/compare.hpp"
#include "layerscope/reports/defects.hpp"
#include "layerscope/reports/tables.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/washboard.hpp"
#include "study_build.hpp"

namespace layerscope::reports {

using detail::Entry;
using detail::kMaxLegendLayers;
using detail::Study;
using detail::write_line_figure;
using detail::write_map_figure;

// ---------------------------------------------------------------------------------------------
// OutputDirectory

OutputDirectory::OutputDirectory(fs::path target, bool force)
    : target_(std::move(target)), force_(force) {
  if (!target_.has_filename()) target_ = target_.parent_path();  // "out/" names "out"
  std::error_code ec;
  if (fs::exists(target_, ec) && !force) {
    throw OutputError(
        fmt::format("{}: exists; refusing to overwrite it (use --force)", target_.string()));
  }
  const fs::path parent = target_.has_parent_path() ? target_.parent_path() : fs::path(".");
  if (!fs::is_directory(parent, ec)) {
    throw OutputError(
        fmt::format("{}: directory {} does not exist", target_.string(), parent.string()));
  }
  std::random_device rd;
  tmp_ = parent / fmt::format(".{}.tmp-{:08x}", target_.filename().string(), rd());
  if (!fs::create_directory(tmp_, ec)) {
    throw OutputError(
        fmt::format("{}: cannot create a directory beside it: {}", target_.string(), ec.message()));
  }
}

OutputDirectory::~OutputDirectory() {
  if (committed_) return;
  std::error_code ec;
  fs::remove_all(tmp_, ec);
}

void OutputDirectory::commit() {
  std::error_code ec;
  const fs::path parent = target_.has_parent_path() ? target_.parent_path() : fs::path(".");
  const bool present = fs::exists(fs::symlink_status(target_, ec));  // a dangling link too
  if (present && !force_) {
    // Made by someone else while the report was built.
    throw OutputError(
        fmt::format("{}: exists; refusing to overwrite it (use --force)", target_.string()));
  }
  if (present) {
    std::random_device rd;
    const fs::path old = parent / fmt::format(".{}.old-{:08x}", target_.filename().string(), rd());
    fs::rename(target_, old, ec);
    if (ec) {
      throw OutputError(fmt::format("{}: cannot move aside: {}", target_.string(), ec.message()));
    }
    fs::rename(tmp_, target_, ec);
    if (ec) {
      std::error_code ec2;
      fs::rename(old, target_, ec2);
      throw OutputError(fmt::format(
          "{}: cannot move into place: {}{}", target_.string(), ec.message(),
          ec2 ? fmt::format("; the previous directory is kept as {}", old.string()) : ""));
    }
    fs::remove_all(old, ec);
    if (ec) {
      std::cerr << fmt::format(
          "layerscope: warning: {}: the previous directory could not be "
          "removed: {} ({})\n",
          target_.string(), old.string(), ec.message());
    }
  } else if (::renameat2(AT_FDCWD, tmp_.c_str(), AT_FDCWD, target_.c_str(), RENAME_NOREPLACE) !=
             0) {
    // The no-replace rename refuses a target that appeared since the check (an empty directory
    // would otherwise be replaced silently).
    const int err = errno;
    if (err == EEXIST) {
      throw OutputError(
          fmt::format("{}: exists; refusing to overwrite it (use --force)", target_.string()));
    }
    throw OutputError(
        fmt::format("{}: cannot move into place: {}", target_.string(), std::strerror(err)));
  }
  committed_ = true;
}

// ---------------------------------------------------------------------------------------------
// Manifest

namespace {

struct Metric {
  const char* name;
  const char* unit;
  const char* title;
  double (*get)(const Summary&);
};

const Metric kMetrics[] = {
    {"mean_um", "µm", "mean depth", [](const Summary& s) { return s.mean_um; }},
    {"variance_um2", "µm²", "variance", [](const Summary& s) { return s.variance_um2; }},
    {"std_um", "µm", "standard deviation", [](const Summary& s) { return s.std_um; }},
    {"skewness_g1", "–", "skewness g1", [](const Summary& s) { return s.skewness_g1; }},
    {"coverage", "–", "coverage", [](const Summary& s) { return s.coverage; }},
    {"packing_fraction", "–", "packing fraction",
     [](const Summary& s) { return s.packing_fraction ? *s.packing_fraction : std::nan(""); }},
};

const Metric& metric(const std::string& name) {
  for (const auto& m : kMetrics)
    if (name == m.name) return m;
  throw std::logic_error("unknown metric " + name);
}

std::vector<std::string> string_array(ConfigReader& r, const std::string& path) {
  std::vector<std::string> out;
  const toml::node* n = r.node(path);
  if (!n) return out;
  const auto* arr = n->as_array();
  if (!arr) {
    throw ConfigError(
        fmt::format("{}: key '{}' (line {}) has the wrong type; expected an array "
                    "of strings",
                    r.file(), path, n->source().begin.line));
  }
  for (const auto& e : *arr) {
    auto v = e.value<std::string>();
    if (!v) {
      throw ConfigError(fmt::format("{}: key '{}' (line {}) holds a value that is not a string",
                                    r.file(), path, e.source().begin.line));
    }
    out.push_back(*v);
  }
  return out;
}

/// The [compare] section: groups that exist, disjoint sides, a parameter every simulated layer
/// has, and the comparison's options in range.
CompareSpec read_compare_spec(ConfigReader& r, const StudyManifest& m) {
  auto bad = [&](const std::string& key, const std::string& what) {
    const toml::node* n = r.node(key);
    return ConfigError(fmt::format("{}: key '{}' (line {}) {}", r.file(), key,
                                   n ? n->source().begin.line : 0, what));
  };
  CompareSpec c;
  for (const char* side : {"experiment", "simulation"}) {
    const std::string key = std::string("compare.") + side;
    if (!r.node(key))
      throw ConfigError(fmt::format("{}: [compare] needs '{}' (a list of groups)", r.file(), side));
    auto& groups = side[0] == 'e' ? c.experiment : c.simulation;
    groups = string_array(r, key);
    if (groups.empty()) throw bad(key, "is empty; expected at least one group");
    for (const auto& g : groups) {
      bool found = false;
      for (const auto& l : m.layers)
        found = found || l.group == g;
      if (!found) throw bad(key, fmt::format("names '{}', a group no layer is in", g));
    }
  }
  for (const auto& g : c.experiment)
    if (std::find(c.simulation.begin(), c.simulation.end(), g) != c.simulation.end())
      throw bad("compare.simulation",
                fmt::format("names '{}', which is also an experiment group", g));
  c.parameter = r.get_or<std::string>("compare.parameter", m.sweep ? m.sweep->parameter : "");
  if (!c.parameter.empty()) {
    for (std::size_t i = 0; i < m.layers.size(); ++i) {
      const auto& l = m.layers[i];
      if (std::find(c.simulation.begin(), c.simulation.end(), l.group) == c.simulation.end())
        continue;
      if (!l.params.count(c.parameter))
        throw ConfigError(
            fmt::format("{}: layers[{}] (line {}) has no params.{}, the parameter of [compare]",
                        r.file(), i, l.line, c.parameter));
    }
  }
  CompareOptions& o = c.options;
  o.noise = noise_model_from_string(r.get_or<std::string>("compare.noise", to_string(o.noise)));
  o.band_sigma = r.get_or<double>("compare.band_sigma", m.band_sigma);
  if (!(o.band_sigma > 0) || !std::isfinite(o.band_sigma))
    throw bad("compare.band_sigma", "must be > 0");
  // An integer key within [lo, hi] (checked as a double first, so that no value wraps).
  auto integer = [&](const std::string& key, double def, double lo, double hi) {
    const double v = r.get_or<double>(key, def);
    if (!(v >= lo && v <= hi) || v != std::floor(v))
      throw bad(key, fmt::format("must be an integer in {}..{}", lo, hi));
    return static_cast<std::int64_t>(v);
  };
  o.bootstrap_resamples = static_cast<std::size_t>(integer("compare.bootstrap", 200, 0, 100000));
  o.bootstrap_block_px = integer("compare.block_px", 16, 1, 100000);
  o.seed = static_cast<std::uint64_t>(integer("compare.seed", 1, 0, 9007199254740992.0));
  o.grid_bins = static_cast<std::size_t>(integer("compare.grid_bins", 4096, 64, 65536));
  o.psd_bins_per_decade = m.psd_bins_per_decade;
  o.psd_window = m.window;
  return c;
}

}  // namespace

bool SweepSpec::includes(const std::string& group) const {
  return groups.empty() || std::find(groups.begin(), groups.end(), group) != groups.end();
}

ordered_json StudyManifest::to_json() const {
  ordered_json j;
  j["file"] = shown_file.string();
  j["title"] = title;
  j["formats"] = ordered_json::array();
  for (auto f : formats)
    j["formats"].push_back(to_string(f));
  j["band_sigma"] = band_sigma;
  j["psd_bins_per_decade"] = psd_bins_per_decade;
  j["wedge_half_angle_deg"] = wedge_half_angle_deg;
  j["window"] = to_string(window);
  j["maps"] = maps;
  j["map_range_um"] = map_range_um
                          ? ordered_json::array({map_range_um->first, map_range_um->second})
                          : ordered_json(nullptr);
  j["layers"] = ordered_json::array();
  for (const auto& l : layers) {
    ordered_json e = {{"file", l.file}, {"resolved", l.shown.string()}};
    e["layer"] = l.layer ? ordered_json(*l.layer) : ordered_json(nullptr);
    e["label"] = l.label ? ordered_json(*l.label) : ordered_json(nullptr);
    e["group"] = l.group;
    e["pixel_size_um"] =
        l.pixel_size_um > 0 ? ordered_json(l.pixel_size_um) : ordered_json(nullptr);
    e["params"] = ordered_json::object();
    for (const auto& [k, v] : l.params)
      e["params"][k] = v;
    j["layers"].push_back(e);
  }
  if (sweep) {
    j["sweep"] = {{"parameter", sweep->parameter},
                  {"axis_label", sweep->axis_label},
                  {"metrics", sweep->metrics},
                  {"groups", sweep->groups}};
  } else {
    j["sweep"] = nullptr;
  }
  if (compare) {
    const CompareOptions& o = compare->options;
    j["compare"] = {{"experiment", compare->experiment}, {"simulation", compare->simulation},
                    {"parameter", compare->parameter},   {"noise", to_string(o.noise)},
                    {"band_sigma", o.band_sigma},        {"bootstrap", o.bootstrap_resamples},
                    {"block_px", o.bootstrap_block_px},  {"seed", o.seed},
                    {"grid_bins", o.grid_bins}};
  } else {
    j["compare"] = nullptr;
  }
  j["defects"] = defects ? defect_options_json(defects->options) : ordered_json(nullptr);
  j["renders"] = ordered_json::array();
  for (const auto& rs : renders)
    j["renders"].push_back(detail::render_spec_json(rs));
  return j;
}

StudyManifest study_of_maps(const std::vector<std::string>& refs, double pixel_size_um) {
  StudyManifest m;
  m.file = m.shown_file = "(command line)";
  m.title = refs.size() == 1 ? refs.front() : fmt::format("{} maps", refs.size());
  for (const auto& ref : refs) {
    StudyLayer l;
    l.file = ref;
    l.resolved = l.shown = ref;  // "file:layer" is split by load_maps
    l.pixel_size_um = pixel_size_um;
    m.layers.push_back(std::move(l));
  }
  return m;
}

StudyManifest load_study_manifest(const fs::path& file) {
  const std::string name = file.string();
  const toml::table root = parse_toml(read_config_file(name), name);
  ConfigReader r(root, name);
  StudyManifest m;
  m.file = file;
  m.shown_file = file;
  m.title = r.get_or<std::string>("study.title", file.stem().string());
  if (r.node("study.formats")) {
    m.formats.clear();
    for (const auto& s : string_array(r, "study.formats")) {
      try {
        const Format f = format_from_string(s);
        if (std::find(m.formats.begin(), m.formats.end(), f) != m.formats.end()) {
          throw ConfigError(fmt::format("'{}' is listed twice", s));
        }
        m.formats.push_back(f);
      } catch (const ConfigError& e) {
        throw ConfigError(fmt::format("{}: key 'study.formats' (line {}): {}", name,
                                      r.node("study.formats")->source().begin.line, e.what()));
      }
    }
  }
  m.band_sigma = r.get_or<double>("study.band_sigma", m.band_sigma);
  m.psd_bins_per_decade = r.get_or<int>("study.psd_bins_per_decade", m.psd_bins_per_decade);
  m.wedge_half_angle_deg = r.get_or<double>("study.wedge_half_angle_deg", m.wedge_half_angle_deg);
  m.maps = r.get_or<bool>("study.maps", m.maps);
  const std::string window = r.get_or<std::string>("study.window", "none");
  auto bad = [&](const std::string& key, const std::string& why) {
    const toml::node* n = r.node(key);
    return ConfigError(
        fmt::format("{}: key '{}' (line {}) {}", name, key, n ? n->source().begin.line : 0, why));
  };
  if (const toml::node* n = r.node("study.map_range_um")) {
    const auto* a = n->as_array();
    std::optional<double> lo, hi;
    if (a && a->size() == 2) {
      lo = a->get(0)->value<double>();
      hi = a->get(1)->value<double>();
    }
    if (!lo || !hi || !std::isfinite(*lo) || !std::isfinite(*hi) || !(*hi > *lo)) {
      throw bad("study.map_range_um", "must be two numbers [low, high] in µm with low < high");
    }
    m.map_range_um = std::make_pair(*lo, *hi);
  }
  if (window == "hann") {
    m.window = Window::hann;
  } else if (window != "none") {
    throw bad("study.window", "must be \"none\" or \"hann\"");
  }
  if (!(m.band_sigma > 0)) throw bad("study.band_sigma", "must be positive");
  if (m.psd_bins_per_decade < 1 || m.psd_bins_per_decade > 100) {
    throw bad("study.psd_bins_per_decade", "must be 1 to 100");
  }
  if (!(m.wedge_half_angle_deg > 0 && m.wedge_half_angle_deg <= 45)) {
    throw bad("study.wedge_half_angle_deg", "must be in (0, 45] degrees");
  }

  const toml::node* layers = r.node("layers");
  const toml::array* arr = layers ? layers->as_array() : nullptr;
  if (!arr || arr->empty()) {
    throw ConfigError(
        fmt::format("{}: no [[layers]] table: a study needs at least one layer", name));
  }
  const fs::path base = file.has_parent_path() ? file.parent_path() : fs::path(".");
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const std::string p = fmt::format("layers[{}]", i);
    if (!arr->get(i)->is_table()) throw bad(p, "must be a table ([[layers]])");
    StudyLayer l;
    l.line = static_cast<int>(arr->get(i)->source().begin.line);
    l.file = r.require<std::string>(p + ".file");
    l.resolved = fs::path(l.file).is_absolute() ? fs::path(l.file) : base / l.file;
    l.shown = l.resolved;
    l.layer = r.get<std::string>(p + ".layer");
    l.label = r.get<std::string>(p + ".label");
    l.group = r.get_or<std::string>(p + ".group", l.group);
    l.pixel_size_um = r.get_or<double>(p + ".pixel_size_um", 0.0);
    if (r.node(p + ".pixel_size_um") && !(l.pixel_size_um > 0 && std::isfinite(l.pixel_size_um))) {
      throw bad(p + ".pixel_size_um", "must be positive (µm)");
    }
    if (const toml::node* pn = r.node(p + ".params")) {
      r.mark_subtree(p + ".params");
      const auto* t = pn->as_table();
      if (!t) throw bad(p + ".params", "must be a table of numbers");
      for (const auto& [k, v] : *t) {
        auto d = v.value<double>();
        if (!d || !std::isfinite(*d)) {
          throw ConfigError(fmt::format("{}: key '{}.params.{}' (line {}) must be a finite number",
                                        name, p, k.str(), v.source().begin.line));
        }
        l.params[std::string(k.str())] = *d;
      }
    }
    std::error_code ec;
    if (!fs::is_regular_file(l.resolved, ec)) {
      throw ConfigError(fmt::format("{}: key '{}.file' (line {}): {}: no such file", name, p,
                                    r.node(p + ".file")->source().begin.line, l.resolved.string()));
    }
    m.layers.push_back(std::move(l));
  }

  if (r.node("sweep")) {
    SweepSpec s;
    s.parameter = r.require<std::string>("sweep.parameter");
    s.axis_label = r.get_or<std::string>("sweep.axis_label", s.parameter);
    if (r.node("sweep.metrics")) s.metrics = string_array(r, "sweep.metrics");
    for (const auto& mname : s.metrics) {
      bool known = false;
      for (const auto& k : kMetrics)
        known = known || mname == k.name;
      if (!known) {
        std::string list;
        for (const auto& k : kMetrics)
          list += std::string(list.empty() ? "" : ", ") + k.name;
        throw bad("sweep.metrics", fmt::format("names '{}'; known: {}", mname, list));
      }
    }
    if (r.node("sweep.groups")) s.groups = string_array(r, "sweep.groups");
    for (const auto& g : s.groups) {
      bool found = false;
      for (const auto& l : m.layers)
        found = found || l.group == g;
      if (!found) throw bad("sweep.groups", fmt::format("names '{}', a group no layer is in", g));
    }
    for (std::size_t i = 0; i < m.layers.size(); ++i) {
      if (!s.includes(m.layers[i].group)) continue;
      if (!m.layers[i].params.count(s.parameter)) {
        throw ConfigError(
            fmt::format("{}: layers[{}] (line {}) has no params.{}, the parameter of the sweep",
                        name, i, m.layers[i].line, s.parameter));
      }
    }
    m.sweep = s;
  }
  if (r.node("compare")) m.compare = read_compare_spec(r, m);
  if (r.node("defects")) m.defects = detail::read_defects_spec(r);
  m.renders = detail::read_render_specs(r, base);
  r.check_unknown();
  return m;
}

// ---------------------------------------------------------------------------------------------
// The report

namespace {}  // namespace

namespace detail {

/// Writes <stem>.csv and the figures <stem>.<format> of one map, with one colour range for both
/// (`o`'s own range if it sets one, otherwise the map's).
/// Also writes <stem>.data.js, the map's values for the index's cursor readout, unless the map
/// has more than kMaxReadoutPixels pixels.
void write_map_figure(Study& st, const std::string& stem, const LayerMap& map, MapFigureOptions o) {
  std::tie(o.z_min, o.z_max) = map_colour_range(map, o);
  st.table(stem + ".csv", map_figure_csv(map, o));
  st.figure(stem, [&](const fs::path& p) { render_map_figure(map, o, p, false); });
  if (map.rows() * map.cols() <= kMaxReadoutPixels) {
    const std::string quantity = o.colour_label.substr(0, o.colour_label.rfind(" ("));
    write_text_atomically(st.dir.path() / (stem + ".data.js"), false,
                          map_data_js(stem, map, quantity));
    st.readouts.push_back(stem);
  }
}

/// Writes <stem>.csv (what the figure plots) and the figures <stem>.<format> of a line figure.
void write_line_figure(Study& st, const std::string& stem, const LineFigure& fig) {
  st.table(stem + ".csv", line_figure_csv(fig));
  st.figure(stem, [&](const fs::path& p) { render_line_figure(fig, p, false); });
}

}  // namespace detail

namespace {
StudyOutputs build_study(const StudyManifest& manifest, OutputDirectory& dir,
                         const ordered_json& version_block, const std::string& command,
                         const RenderFigureFn& render);
}

StudyOutputs run_study(const StudyManifest& manifest, const fs::path& out, bool force,
                       const ordered_json& version_block, const std::string& command,
                       const RenderFigureFn& render) {
  OutputDirectory dir(out, force);
  // Messages name the files where they will be, not the temporary directory they are built in.
  auto shown = [&](const char* what) {
    std::string m = what;
    const std::string from = dir.path().string(), to = dir.target().string();
    for (std::size_t at = m.find(from); at != std::string::npos; at = m.find(from, at + to.size()))
      m.replace(at, from.size(), to);
    return m;
  };
  try {
    return build_study(manifest, dir, version_block, command, render);
  } catch (const ConfigError& e) {
    throw ConfigError(shown(e.what()));
  } catch (const AnalysisError& e) {
    throw AnalysisError(shown(e.what()));
  } catch (const OutputError& e) {
    throw OutputError(shown(e.what()));
  } catch (const InputError& e) {
    throw InputError(shown(e.what()));
  }
}

namespace {

/// Refuses a layer whose label or group gives the file names of an earlier one, a group mixing
/// map shapes or pixel sizes, and a packing-fraction sweep over a layer without nominal thickness.
void check_entry(const Study& st, const Entry& e, const std::string& where) {
  for (const auto& o : st.entries) {
    if (o.stem == e.stem) {
      throw ConfigError(fmt::format(
          "{}: label '{}' gives the same file names as '{}'; give each layer its own label", where,
          e.label, o.label));
    }
    // The same test as the layer-set statistics (summarize_set), made before any drawing.
    const bool same_pixel =
        std::abs(o.map.pixel_size_um - e.map.pixel_size_um) <= 1e-9 * std::abs(o.map.pixel_size_um);
    if (o.group == e.group &&
        (o.map.rows() != e.map.rows() || o.map.cols() != e.map.cols() || !same_pixel)) {
      throw ConfigError(fmt::format(
          "{}: '{}' ({} × {} px of {:.9g} µm) and '{}' ({} × {} px of {:.9g} µm) are both in "
          "group '{}'; a group's CDF band needs one map shape and pixel size: give them "
          "different groups (or TIFF maps their pixel size)",
          where, e.label, e.map.cols(), e.map.rows(), e.map.pixel_size_um, o.label, o.map.cols(),
          o.map.rows(), o.map.pixel_size_um, e.group));
    }
    if (o.group != e.group && file_stem(o.group) == file_stem(e.group)) {
      throw ConfigError(fmt::format("{}: groups '{}' and '{}' give the same file names", where,
                                    e.group, o.group));
    }
  }
  const auto& sweep = st.manifest.sweep;
  if (sweep && sweep->includes(e.group) &&
      std::find(sweep->metrics.begin(), sweep->metrics.end(), "packing_fraction") !=
          sweep->metrics.end() &&
      !e.map.info.nominal_thickness_um) {
    throw ConfigError(fmt::format(
        "{}: layer '{}' has no nominal thickness, so the sweep's packing_fraction has no "
        "value for it",
        where, e.label));
  }
}

/// Loads every layer of the manifest, labelled and checked (check_entry) before anything is
/// drawn, and lists the groups; writes nothing.
void load_layers(Study& st) {
  const StudyManifest& manifest = st.manifest;
  for (std::size_t i = 0; i < manifest.layers.size(); ++i) {
    const StudyLayer& l = manifest.layers[i];
    // Where the layer was named: its manifest entry, or its place on the command line.
    const std::string where =
        l.line > 0
            ? fmt::format("{}: layers[{}] (line {})", manifest.shown_file.string(), i, l.line)
            : fmt::format("map {} on the command line ({})", i + 1, l.file);
    std::vector<LayerMap> maps;
    try {
      const std::string ref = l.resolved.string() + (l.layer ? ":" + *l.layer : "");
      LoadOptions lo;
      lo.fallback_pixel_size_um = l.pixel_size_um;
      maps = load_maps(ref, lo);
    } catch (const Error& e) {
      throw ConfigError(fmt::format("{}: {}", where, e.what()));
    }
    for (auto& m : maps) {
      m.info.provenance["input_file"] = l.shown.string();
      Entry e;
      e.label = l.label ? (maps.size() > 1 ? *l.label + ":" + m.name : *l.label) : m.name;
      e.stem = file_stem(e.label);
      e.group = l.group;
      e.params = l.params;
      e.map = std::move(m);
      check_entry(st, e, where);
      st.entries.push_back(std::move(e));
    }
  }
  st.result.layers = st.entries.size();
  for (const auto& e : st.entries) {
    if (std::find(st.groups.begin(), st.groups.end(), e.group) == st.groups.end())
      st.groups.push_back(e.group);
  }
  st.steps = st.entries.size() * (manifest.maps ? 2 : 1) + 2 + (manifest.compare ? 1 : 0) +
             (manifest.defects ? st.entries.size() : 0) + manifest.renders.size();
}

/// The header of every CSV: version, command line, manifest and one line per input layer.
std::string csv_preamble(const Study& st) {
  std::string preamble = fmt::format("# layerscope {} ({})\n", st.version.value("version", ""),
                                     st.version.value("git_revision", ""));
  preamble +=
      fmt::format("# command: {}\n# manifest: {}\n", st.command, st.manifest.shown_file.string());
  for (const auto& e : st.entries) {
    const auto& prov = e.map.info.provenance;
    preamble +=
        fmt::format("# input: {} {} layer={} label={}\n",
                    prov.count("input_sha256") ? prov.at("input_sha256") : "",
                    prov.count("input_file") ? prov.at("input_file") : "", e.map.name, e.label);
  }
  return preamble;
}

/// Computes every layer's summary statistics (kept for the later writers) and writes
/// summary.csv.
void write_summary_table(Study& st) {
  std::vector<std::string> labels;
  std::vector<Summary> sums;
  for (auto& e : st.entries) {
    e.summary = summarize(e.map);
    labels.push_back(e.label);
    sums.push_back(e.summary);
  }
  st.table("summary.csv", summary_csv(labels, sums, nullptr));
}

/// Writes unc_<label>.csv and its figures: the per-pixel 1σ uncertainty of an X-ray inversion,
/// drawn like the depth map.
void write_uncertainty_figure(Study& st, const Entry& e) {
  LayerMap u = e.map;
  u.depth_um = *e.map.uncertainty_um;
  MapFigureOptions uo;
  uo.title = fmt::format("{}: 1σ uncertainty of the effective depth", e.label);
  uo.colour_label = "1σ uncertainty (µm)";
  write_map_figure(st, "unc_" + e.stem, u, uo);
}

/// Writes map_<label>.csv and its figures for every layer, each followed by unc_<label>.* when
/// the layer has an uncertainty grid; nothing when the manifest turns the maps off.
void write_map_figures(Study& st) {
  if (!st.manifest.maps) return;
  for (const auto& e : st.entries) {
    MapFigureOptions mo;
    mo.title = fmt::format("{}: effective depth, mean {} µm", e.label,
                           format_significant(e.summary.mean_um, 4));
    if (st.manifest.map_range_um) {
      mo.z_min = st.manifest.map_range_um->first;
      mo.z_max = st.manifest.map_range_um->second;
    }
    write_map_figure(st, "map_" + e.stem, e.map, mo);
    if (e.map.uncertainty_um) write_uncertainty_figure(st, e);
    st.progress("map " + e.label);
  }
}

/// The CDF figure of group `g`: every layer's empirical CDF and, for two or more layers, the mean
/// with its ±band_sigma band (sample sd across layers at fixed depth).
LineFigure cdf_figure(const std::string& g, const std::vector<LayerMap>& gm,
                      const std::vector<std::string>& gn, const LayerSetStats& set) {
  LineFigure fig;
  fig.title = fmt::format("CDF of effective depth, group {} ({} layer{})", g, gm.size(),
                          gm.size() == 1 ? "" : "s");
  fig.x_label = "effective depth t (µm)";
  fig.y_label = "F(t), fraction of pixels ≤ t";
  fig.y_min = 0.0;
  fig.y_max = 1.0;
  std::vector<double> t(set.grid.count);
  for (std::size_t i = 0; i < t.size(); ++i)
    t[i] = set.grid.at(i);
  if (gm.size() >= 2) {
    Series s;
    s.label = gm.size() > kMaxLegendLayers
                  ? fmt::format("mean ± {:g}σ, J = {}", set.band_sigma, gm.size())
                  : fmt::format("mean ± {:g}σ", set.band_sigma);
    s.x = t;
    s.y = set.cdf_mean;
    s.lower = set.cdf_lower;
    s.upper = set.cdf_upper;
    fig.series.push_back(std::move(s));
  }
  for (std::size_t k = 0; k < gm.size(); ++k) {
    Series s;
    s.label = gn[k];
    s.x = t;
    s.y = empirical_cdf(gm[k], set.grid);
    s.dashed = gm.size() >= 2;
    s.muted = gm.size() > kMaxLegendLayers;  // many layers: grey curves, the band in the legend
    fig.series.push_back(std::move(s));
  }
  fig.notes.push_back(
      fmt::format("grid: start {} um, step {} um, {} points; band: mean ± {} "
                  "sample sd (J - 1) across layers, clipped to [0, 1]",
                  format_number(set.grid.start_um), format_number(set.grid.step_um), set.grid.count,
                  format_number(set.band_sigma)));
  return fig;
}

/// Per group: writes set_<group>.csv (the layer-set statistics), then cdf_<group>.csv and its
/// figures.
void write_cdf_figures(Study& st) {
  for (const auto& g : st.groups) {
    std::vector<LayerMap> gm;
    std::vector<std::string> gn;
    for (const auto& e : st.entries) {
      if (e.group != g) continue;
      gm.push_back(e.map);
      gn.push_back(e.label);
    }
    LayerSetOptions so;
    so.band_sigma = st.manifest.band_sigma;
    const LayerSetStats set = summarize_set(gm, gn, so);
    st.table("set_" + file_stem(g) + ".csv", summary_csv(gn, set.layers, &set));
    write_line_figure(st, "cdf_" + file_stem(g), cdf_figure(g, gm, gn, set));
  }
  st.progress("CDF");
}

/// The layer's traverse and roller speeds as a washboard input (φ = 1, no runout), when both are
/// stated and finite, the traverse positive and the roller turning.
std::optional<WashboardInput> washboard_speeds(const LayerInfo& info) {
  if (info.traverse_mm_s && info.roller_rpm && std::isfinite(*info.traverse_mm_s) &&
      std::isfinite(*info.roller_rpm) && *info.roller_rpm != 0.0 && *info.traverse_mm_s > 0.0) {
    return WashboardInput{*info.traverse_mm_s, *info.roller_rpm, 0.0, 1.0, 3};
  }
  return std::nullopt;
}

/// Adds the washboard frequency f0 = (rpm / 60) / traverse speed (docs/physics.md D.5) to a PSD
/// figure: a vertical line spanning the spectra's positive densities, if there are any.
void add_washboard_line(LineFigure& fig, const WashboardInput& speeds) {
  const double f0_per_mm = predict_washboard(speeds).frequency_per_mm;
  double lo = std::numeric_limits<double>::infinity(), hi = 0;
  for (const auto& ser : fig.series)
    for (double y : ser.y)
      if (y > 0 && std::isfinite(y)) lo = std::min(lo, y), hi = std::max(hi, y);
  if (hi > 0) {
    Series f0;
    f0.label = "washboard f₀";
    fig.notes.push_back(fmt::format(
        "washboard f0 = (rpm / 60) / traverse = {} 1/mm ({} rpm, {} mm/s): the series "
        "'washboard f₀' is a vertical line there",
        format_number(f0_per_mm), format_number(speeds.rpm), format_number(speeds.traverse_mm_s)));
    f0.x = {f0_per_mm, f0_per_mm};
    f0.y = {lo, hi};
    fig.series.push_back(std::move(f0));
  }
}

/// Adds the layer's row to washboard.csv (predicted and detected washboard) when it also states
/// its runout (≥ 0) and has a packing fraction in (0, 1].
void add_washboard_row(Study& st, const Entry& e, const Psd2D& psd, const WashboardInput& speeds) {
  const LayerInfo& info = e.map.info;
  const auto pf = e.summary.packing_fraction;
  if (!(info.runout_um && std::isfinite(*info.runout_um) && *info.runout_um >= 0 && pf && *pf > 0 &&
        *pf <= 1)) {
    return;
  }
  const WashboardInput in{speeds.traverse_mm_s, speeds.rpm, *info.runout_um, *pf, 3};
  const auto pred = predict_washboard(in);
  const auto det = detect_washboard(psd, in, st.manifest.wedge_half_angle_deg);
  st.washboard_rows += join_csv(
      {e.label, format_number(in.traverse_mm_s), format_number(in.rpm), format_number(in.runout_um),
       format_number(*pf), format_number(pred.frequency_per_mm), format_number(pred.period_mm),
       format_number(pred.variance_um2), det.resolvable ? "true" : "false",
       format_number(det.band_lo_per_mm), format_number(det.band_hi_per_mm),
       format_number(det.band_variance_um2), format_number(det.band_noise_variance_um2),
       format_number(det.ratio_measured_to_predicted), format_number(det.implied_runout_um),
       det.note});
  ++st.washboard_count;
}

/// The PSD figure of one layer: the radial spectrum and both wedges.
LineFigure psd_figure(const StudyManifest& manifest, const Entry& e, const Psd2D& psd,
                      const PsdSpectra& sp) {
  LineFigure fig;
  fig.title =
      fmt::format("{}: PSD, variance {} µm²", e.label, format_significant(psd.variance_um2, 4));
  fig.x_label = "spatial frequency f (1/mm)";
  fig.y_label = "PSD density (µm²·mm)";
  fig.log_x = fig.log_y = true;
  const std::pair<const Spectrum1D*, std::string> parts[3] = {
      {&sp.radial, "radial"},
      {&sp.spreading, fmt::format("spreading ±{:g}°", manifest.wedge_half_angle_deg)},
      {&sp.transverse, fmt::format("transverse ±{:g}°", manifest.wedge_half_angle_deg)}};
  for (const auto& [spec, label] : parts) {
    Series s;
    s.label = label;
    for (const auto& b : spec->bins) {
      s.x.push_back(b.f_centre_per_mm);
      s.y.push_back(b.density_um2_mm);
    }
    s.dashed = spec != &sp.radial;
    fig.series.push_back(std::move(s));
  }
  return fig;
}

/// The frequency band a layer's periodogram resolves along each direction: from one cycle over
/// the analysed extent, f_lo = 1 / L, to the Nyquist frequency 1 / (2 Δ) of the pixel Δ.
struct PsdBand {
  double spreading_mm = 0, transverse_mm = 0;  ///< analysed extents L
  double spreading_lo_per_mm = 0, transverse_lo_per_mm = 0, nyquist_per_mm = 0;
};

PsdBand psd_band(const Psd2D& psd) {
  const bool sx = psd.spreading_axis == SpreadingAxis::x;
  PsdBand b;
  b.spreading_lo_per_mm = sx ? psd.df_x_per_mm : psd.df_y_per_mm;
  b.transverse_lo_per_mm = sx ? psd.df_y_per_mm : psd.df_x_per_mm;
  b.spreading_mm = 1.0 / b.spreading_lo_per_mm;
  b.transverse_mm = 1.0 / b.transverse_lo_per_mm;
  b.nyquist_per_mm = 1e3 / (2.0 * psd.pixel_size_um);
  return b;
}

/// Adds the layer's row to psd_bands.csv and the band to its PSD figure's notes.
void add_band(Study& st, const Entry& e, const Psd2D& psd, LineFigure& fig) {
  const PsdBand b = psd_band(psd);
  st.band_rows +=
      join_csv({e.label, std::to_string(psd.nx), std::to_string(psd.ny),
                format_number(psd.pixel_size_um), format_number(b.spreading_mm),
                format_number(b.transverse_mm), format_number(b.spreading_lo_per_mm),
                format_number(b.transverse_lo_per_mm), format_number(b.nyquist_per_mm)});
  fig.notes.push_back(fmt::format(
      "resolved band: spreading {}–{} 1/mm over {} mm, transverse {}–{} 1/mm over {} mm",
      format_number(b.spreading_lo_per_mm), format_number(b.nyquist_per_mm),
      format_number(b.spreading_mm), format_number(b.transverse_lo_per_mm),
      format_number(b.nyquist_per_mm), format_number(b.transverse_mm)));
}

/// Writes psd_<label>.csv and its figures for every layer (radial and both wedges, and the
/// washboard frequency predicted from the layer's speeds); keeps the rows of spectra.csv and
/// washboard.csv for write_spectra_table and write_washboard_table.
void write_psd_figures(Study& st) {
  const StudyManifest& manifest = st.manifest;
  PsdOptions po;
  po.window = manifest.window;
  for (const auto& e : st.entries) {
    const Psd2D psd = psd_2d(e.map, po);
    const PsdSpectra sp = psd_spectra(psd, log_bins(psd, manifest.psd_bins_per_decade),
                                      manifest.wedge_half_angle_deg);
    st.spectra_rows += spectra_csv_rows(e.label, sp);
    LineFigure fig = psd_figure(manifest, e, psd, sp);
    add_band(st, e, psd, fig);
    if (const auto speeds = washboard_speeds(e.map.info)) {
      add_washboard_line(fig, *speeds);
      add_washboard_row(st, e, psd, *speeds);
    }
    fig.notes.push_back(fmt::format(
        "density = binned variance / bin width; bins {} per decade; detrend {}, window {}",
        manifest.psd_bins_per_decade, to_string(psd.detrend), to_string(psd.window)));
    write_line_figure(st, "psd_" + e.stem, fig);
    st.progress("PSD " + e.label);
  }
}

/// Writes spectra.csv: the radial and wedge spectra of every layer in one table.
void write_spectra_table(Study& st) {
  st.table("spectra.csv", spectra_csv_header() + st.spectra_rows);
}

/// Writes psd_bands.csv: the frequency band each layer's spectrum resolves (psd_band).
void write_band_table(Study& st) {
  st.table("psd_bands.csv", join_csv({"layer", "nx_px", "ny_px", "pixel_um", "spreading_extent_mm",
                                      "transverse_extent_mm", "spreading_f_lo_per_mm",
                                      "transverse_f_lo_per_mm", "nyquist_per_mm"}) +
                                st.band_rows);
}

/// Writes washboard.csv, predicted against detected washboard, when a layer states its speeds,
/// runout and nominal thickness.
void write_washboard_table(Study& st) {
  if (st.washboard_count == 0) return;
  st.table("washboard.csv",
           join_csv({"layer", "traverse_mm_s", "rpm", "runout_um", "packing_fraction", "f0_per_mm",
                     "period_mm", "predicted_variance_um2", "resolvable", "band_lo_per_mm",
                     "band_hi_per_mm", "band_variance_um2", "band_noise_variance_um2",
                     "ratio_measured_to_predicted", "implied_runout_um", "note"}) +
               st.washboard_rows);
}

/// One series of a sweep figure: metric `mt` of group `g`'s layers against the parameter; layers
/// sharing a value give the mean and its sample sd (J − 1) as error bar.
Series sweep_series(const Study& st, const std::string& g, const Metric& mt) {
  const SweepSpec& sw = *st.manifest.sweep;
  std::map<double, std::vector<double>> by;
  for (const auto& e : st.entries)
    if (e.group == g) by[e.params.at(sw.parameter)].push_back(mt.get(e.summary));
  Series s;
  s.label = g;
  s.markers = true;
  for (const auto& [x, ys] : by) {
    double mean = 0;
    for (double y : ys)
      mean += y;
    mean /= static_cast<double>(ys.size());
    double ss = 0;
    for (double y : ys)
      ss += (y - mean) * (y - mean);
    s.x.push_back(x);
    s.y.push_back(mean);
    s.error.push_back(ys.size() > 1 ? std::sqrt(ss / static_cast<double>(ys.size() - 1)) : 0.0);
  }
  return s;
}

/// Writes sweep_<metric>.csv and its figures for every metric of the sweep (one series per
/// group), if the manifest has a sweep.
void write_sweep_figures(Study& st) {
  if (st.manifest.sweep) {
    const SweepSpec& sw = *st.manifest.sweep;
    for (const auto& mname : sw.metrics) {
      const Metric& mt = metric(mname);
      LineFigure fig;
      fig.title = fmt::format("{} against {}", mt.title, sw.axis_label);
      fig.x_label = sw.axis_label;
      fig.y_label = fmt::format("{} ({})", mt.title, mt.unit);
      for (const auto& g : st.groups)
        if (sw.includes(g)) fig.series.push_back(sweep_series(st, g, mt));
      fig.notes.push_back(
          "y: mean over the group's layers at each parameter value; error: their sample sd "
          "(J - 1), 0 for a single layer");
      write_line_figure(st, "sweep_" + file_stem(mname), fig);
    }
  }
  st.progress("sweep");
}

/// Writes compare.csv, best_match.json and the compare_* figures when the manifest has a
/// [compare] section: its experimental groups' layers against its simulated groups' layers.
void write_comparison_section(Study& st) {
  if (!st.manifest.compare) return;
  const CompareSpec& c = *st.manifest.compare;
  auto in = [](const std::vector<std::string>& groups, const std::string& g) {
    return std::find(groups.begin(), groups.end(), g) != groups.end();
  };
  std::vector<LayerMap> exp, sim;
  std::vector<std::optional<double>> params;
  for (const auto& e : st.entries) {
    if (in(c.experiment, e.group)) exp.push_back(e.map);
    if (in(c.simulation, e.group)) {
      sim.push_back(e.map);
      sim.back().name = e.label;
      params.push_back(c.parameter.empty() ? std::nullopt
                                           : std::optional(e.params.at(c.parameter)));
    }
  }
  const CompareResult r = compare_layers(exp, sim, params, c.parameter, c.options);
  ComparisonSink sink;
  sink.table = [&](const std::string& n, const std::string& body) { st.table(n, body); };
  sink.text = [&](const std::string& n, const std::string& text) {
    write_text_atomically(st.dir.path() / n, false, text);
    st.result.tables.push_back(n);
  };
  sink.figure = [&](const std::string& stem, const LineFigure& fig) {
    write_line_figure(st, stem, fig);
  };
  const std::string axis = st.manifest.sweep && st.manifest.sweep->parameter == c.parameter
                               ? st.manifest.sweep->axis_label
                               : parameter_axis_label(c.parameter);
  write_comparison(r, axis, st.manifest.to_json()["compare"], sink);
  st.progress("compare");
}

/// Writes provenance.json: version, command line, the resolved manifest and every input layer.
void write_provenance(const Study& st) {
  ordered_json prov = {{"layerscope", st.version},
                       {"command_line", st.command},
                       {"manifest", st.manifest.to_json()}};
  prov["inputs"] = ordered_json::array();
  for (const auto& e : st.entries) {
    ordered_json in = {{"label", e.label}, {"layer", e.map.name}, {"group", e.group}};
    for (const char* k : {"input_file", "input_sha256"})
      if (e.map.info.provenance.count(k)) in[k] = e.map.info.provenance.at(k);
    prov["inputs"].push_back(in);
  }
  write_text_atomically(st.dir.path() / "provenance.json", false,
                        prov.dump(2, ' ', false, ordered_json::error_handler_t::replace) + "\n");
}

/// Writes index.html (index_page.hpp): the layers, every figure by section, the tables.
void write_index_html(const Study& st) {
  IndexPage p;
  p.title = st.manifest.title;
  p.version = st.version.value("version", "");
  p.git_revision = st.version.value("git_revision", "");
  p.manifest = st.manifest.shown_file.string();
  for (const auto& e : st.entries)
    p.layers.push_back({e.label, e.group, static_cast<long>(e.map.cols()),
                        static_cast<long>(e.map.rows()), e.summary.mean_um, e.summary.variance_um2,
                        e.summary.skewness_g1, e.summary.coverage, e.summary.packing_fraction});
  p.tables = st.result.tables;
  p.figures = st.result.figures;
  p.formats = st.manifest.formats.size();
  p.readouts = st.readouts;
  write_text_atomically(st.dir.path() / "index.html", false, index_html(p));
}

/// Writes the whole report into `dir`, then moves it into place.
StudyOutputs build_study(const StudyManifest& manifest, OutputDirectory& dir,
                         const ordered_json& version_block, const std::string& command,
                         const RenderFigureFn& render) {
  if (!manifest.renders.empty() && !render) {
    throw ConfigError(
        fmt::format("{}: [[renders]] need the DEM reader (run it with `layerscope "
                    "report`)",
                    manifest.shown_file.string()));
  }
  Study st(manifest, dir, version_block, command, render);
  load_layers(st);
  st.preamble = csv_preamble(st);
  write_summary_table(st);
  write_map_figures(st);
  write_cdf_figures(st);
  write_psd_figures(st);
  write_spectra_table(st);
  write_band_table(st);
  write_washboard_table(st);
  write_sweep_figures(st);
  write_comparison_section(st);
  detail::write_defects_section(st);
  detail::write_renders_section(st);
  write_provenance(st);
  write_index_html(st);
  std::cerr << "\n";
  dir.commit();
  return std::move(st.result);
}

}  // namespace

}  // namespace layerscope::reports
