#pragma once
// Study manifests (TOML) and the report they produce: a directory of tables (CSV), figures
// (PNG/SVG/PDF, each with the CSV of what it plots), an index (index.html) and the provenance
// (provenance.json). Manifest keys: docs/reports.md.
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "layerscope/compare.hpp"
#include "layerscope/defects.hpp"
#include "layerscope/layer_map.hpp"
#include "layerscope/psd.hpp"
#include "layerscope/reports/figure.hpp"
#include "layerscope/reports/format.hpp"

namespace layerscope::reports {

namespace fs = std::filesystem;

/// A directory built beside its target under a temporary name and moved into place by commit():
/// a failed or interrupted run leaves the target as it was. An existing target is refused unless
/// `force` is set, and then replaced whole (the old one is moved aside first and restored if the
/// swap fails).
class OutputDirectory {
 public:
  OutputDirectory(fs::path target, bool force);
  ~OutputDirectory();
  OutputDirectory(const OutputDirectory&) = delete;
  OutputDirectory& operator=(const OutputDirectory&) = delete;
  const fs::path& path() const { return tmp_; }  ///< where to write until commit()
  const fs::path& target() const { return target_; }
  void commit();

 private:
  fs::path target_, tmp_;
  bool force_ = false;
  bool committed_ = false;
};

struct StudyLayer {
  std::string file;                      ///< as written in the manifest
  fs::path resolved;                     ///< relative to the manifest's directory
  fs::path shown;                        ///< the path written into the report (default: resolved)
  std::optional<std::string> layer;      ///< HDF5 layer name; all layers of the file when absent
  std::optional<std::string> label;      ///< default: the layer's name
  std::string group = "all";             ///< CDF bands and set statistics are per group
  std::map<std::string, double> params;  ///< sweep parameters of this layer
  double pixel_size_um = 0;              ///< > 0: pixel size of a TIFF map (overrides its tags)
  int line = 0;                          ///< manifest line, for messages
};

struct SweepSpec {
  std::string parameter;
  std::string axis_label;  ///< default: the parameter's name
  std::vector<std::string> metrics = {"mean_um", "variance_um2"};
  std::vector<std::string> groups;  ///< the groups plotted (each a series); empty: every group
  bool includes(const std::string& group) const;
};

/// The [compare] section: experimental groups against simulated groups (reports/compare.hpp).
struct CompareSpec {
  std::vector<std::string> experiment, simulation;  ///< group names
  std::string parameter;  ///< a params key of the simulated layers; default: the sweep's
  CompareOptions options;
};

/// A drawing of DEM particles as discs (`layerscope dem render`, a manifest's [[renders]]).
struct RenderSpec {
  std::string file;                   ///< as given: a spread output (.h5), heap, or dump
  fs::path resolved;                  ///< manifest entries: relative to the manifest's directory
  std::string view = "top";           ///< top (x, y) | side (x, z)
  std::vector<double> window_mm;      ///< empty, or x0, x1, y0, y1 (top) / x0, x1, z0, z1 (side)
  std::string colour = "height";      ///< height | speed | radius
  std::optional<double> time_ms;      ///< a snapshot of a spread output, by its time
  std::optional<long long> timestep;  ///< a dump's snapshot
  std::optional<std::string> units;   ///< a dump without ITEM: UNITS
  std::string label;                  ///< figure file stem in a report
  int line = 0;                       ///< manifest line, for messages
  void validate(const std::string& where) const;  ///< ConfigError naming the option
};
/// Loads the particles a RenderSpec names and lays them out (layerscope::studies provides it, as
/// reports cannot read DEM files).
using RenderFigureFn = std::function<DiscFigure(const RenderSpec&)>;

/// The [defects] section: the detector's thresholds, applied to every layer.
struct DefectsSpec {
  DefectOptions options;
};

struct StudyManifest {
  fs::path file;
  fs::path shown_file;  ///< the manifest's path written into the report (default: file)
  std::string title;
  std::vector<Format> formats = {Format::png, Format::svg, Format::pdf};
  double band_sigma = 3.0;
  int psd_bins_per_decade = 8;
  double wedge_half_angle_deg = 15.0;
  Window window = Window::none;
  bool maps = true;  ///< one map figure per layer
  /// Colour range of every depth map (µm), so that maps compare at a glance; default: each map's
  /// own 1st–99th percentile.
  std::optional<std::pair<double, double>> map_range_um;
  std::vector<StudyLayer> layers;
  std::optional<SweepSpec> sweep;
  std::optional<CompareSpec> compare;
  std::optional<DefectsSpec> defects;
  std::vector<RenderSpec> renders;

  ordered_json to_json() const;  ///< the resolved manifest, every key, for the provenance
};

/// A study of maps named on the command line ("file", "file:layer" or a TIFF), one group, the
/// defaults for everything else: what `layerscope report MAP...` runs.
StudyManifest study_of_maps(const std::vector<std::string>& refs, double pixel_size_um = 0);

/// Reads and checks a manifest: unknown keys, wrong types, a missing file, a repeated format or a
/// sweep parameter a layer lacks are ConfigErrors naming the file, the key and its line.
StudyManifest load_study_manifest(const fs::path& file);

struct StudyOutputs {
  std::vector<std::string> tables;   ///< file names inside the directory
  std::vector<std::string> figures;  ///< file names inside the directory (all formats)
  std::size_t layers = 0;
};

/// Builds the whole report in `out` (see OutputDirectory); `version` and `command` go into every
/// CSV header and the provenance. Before anything is drawn, a layer the file lacks, labels or
/// groups that give the same file names, a group mixing map shapes or pixel sizes, and a
/// packing-fraction sweep over a layer without a nominal thickness are ConfigErrors naming the
/// manifest and the layer's entry.
/// [[renders]] entries need `render` (ConfigError without it).
StudyOutputs run_study(const StudyManifest& manifest, const fs::path& out, bool force,
                       const ordered_json& version, const std::string& command,
                       const RenderFigureFn& render = {});

}  // namespace layerscope::reports
