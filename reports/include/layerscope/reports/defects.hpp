#pragma once
// The tables and overlay figures of a defect analysis (layerscope/defects.hpp), shared by
// `layerscope defects` and the [defects] section of a study manifest (docs/defects.md).
#include <filesystem>
#include <string>
#include <vector>

#include "layerscope/defects.hpp"
#include "layerscope/reports/figure.hpp"
#include "layerscope/reports/format.hpp"

namespace layerscope::reports {

namespace fs = std::filesystem;

/// Every threshold of the analysis, by its option name without dashes (e.g.
/// "streak_depth_fraction"), for the JSON's config and the provenance.
ordered_json defect_options_json(const DefectOptions& o);

/// The per-map numbers: bare patches, streaks and clumps, as in defects_csv_row.
ordered_json defects_json(const std::string& name, const DefectReport& r, bool components);

/// One row per map: map, valid area, then bare_*, streak_* and clump_* columns (units in names).
std::vector<std::string> defects_csv_header();
std::vector<std::string> defects_csv_row(const std::string& name, const DefectReport& r);

/// One row per component: kind, pixels, area, centroid, box, length, width, orientation, mean
/// depth, deficit, excess, peak, edge flag.
std::string defect_components_csv(const DefectReport& r);

/// The map figure with bare patches (red), streaks (orange) and clumps (black) outlined.
MapFigureOptions defect_overlay_options(const LayerMap& map, const DefectReport& r,
                                        const std::string& title);

}  // namespace layerscope::reports
