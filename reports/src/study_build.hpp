#pragma once
// The report's shared state (internal to reports/src): the loaded layers and what the section
// writers of study.cpp and study_sections.cpp share.
#include <fmt/format.h>

#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "layerscope/config_reader.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/store.hpp"

namespace layerscope::reports::detail {

// Up to this many layers a CDF figure names each in its legend (with the mean, six distinct
// colours); more are drawn in grey.
constexpr std::size_t kMaxLegendLayers = 5;

struct Entry {
  LayerMap map;
  std::string label, stem, group;
  std::map<std::string, double> params;
  Summary summary;
};

/// What the writers share: the manifest and the directory, the loaded layers with their
/// statistics, the CSV preamble, the rows of the tables built across layers, the files written so
/// far (for the index, in order) and the progress count.
struct Study {
  Study(const StudyManifest& study_manifest, OutputDirectory& out,
        const ordered_json& version_block, const std::string& command_line,
        const RenderFigureFn& render_fn)
      : manifest(study_manifest),
        dir(out),
        version(version_block.is_object() ? version_block : ordered_json::object()),
        command(command_line),
        render(render_fn) {}

  const StudyManifest& manifest;
  OutputDirectory& dir;
  const ordered_json version;
  const std::string& command;
  const RenderFigureFn& render;
  std::vector<Entry> entries;
  std::vector<std::string> groups;  ///< in order of first appearance
  std::string preamble;             ///< the header of every CSV
  std::string spectra_rows;         ///< spectra.csv after its header
  std::string washboard_rows;       ///< washboard.csv after its header
  std::string band_rows;            ///< psd_bands.csv after its header
  std::size_t washboard_count = 0;
  StudyOutputs result;
  std::vector<std::string> readouts;  ///< map figures with a <stem>.data.js for the index
  std::size_t steps = 0, done = 0;

  /// Writes a table (the preamble, then `body`) and lists it for the index.
  void table(const std::string& name, const std::string& body) {
    write_text_atomically(dir.path() / name, false, preamble + body);
    result.tables.push_back(name);
  }
  /// Draws `stem` in every format of the manifest and lists the files for the index.
  template <class Draw>
  void figure(const std::string& stem, Draw&& draw) {
    for (Format f : manifest.formats) {
      const std::string name = stem + "." + to_string(f);
      draw(dir.path() / name);
      result.figures.push_back(name);
    }
  }
  /// Counts a step of the progress line (on stderr).
  void progress(const std::string& what) {
    ++done;
    std::cerr << fmt::format("\rreport: {:>3}/{} {:<40}", done, steps, what.substr(0, 40))
              << std::flush;
  }
};

/// Writes <stem>.csv and the figures <stem>.<format> of one map (and its cursor readout).
void write_map_figure(Study& st, const std::string& stem, const LayerMap& map, MapFigureOptions o);
/// Writes <stem>.csv (what the figure plots) and the figures <stem>.<format> of a line figure.
void write_line_figure(Study& st, const std::string& stem, const LineFigure& fig);

// The [defects] section and the [[renders]] entries of a manifest (study_sections.cpp).
/// Reads [defects] (every key optional; the CLI's option names with underscores).
DefectsSpec read_defects_spec(ConfigReader& r);
/// Reads every [[renders]] entry (file relative to `base`); none when absent.
std::vector<RenderSpec> read_render_specs(ConfigReader& r, const fs::path& base);
ordered_json render_spec_json(const RenderSpec& s);
/// Per layer: defects_<label>.* overlays and components; defects.csv; sweep_defects_* figures.
void write_defects_section(Study& st);
/// Per [[renders]] entry: render_<label>.* and its CSV of discs.
void write_renders_section(Study& st);

}  // namespace layerscope::reports::detail
