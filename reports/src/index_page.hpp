#pragma once
// The report's index.html (internal to reports): sections with a navigation bar, figures in a
// thumbnail grid that opens full size on click, each with its format and CSV links, a sortable
// layer table, and a cursor readout on map figures from <stem>.data.js. One offline page: no
// external script, font or stylesheet; it works from file://. Opened as index.html#selftest it
// checks itself (images loaded, the table sorts, the readout) and writes the result into
// <pre id="selftest">, for a headless browser's --dump-dom.
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/reports/figure.hpp"

namespace layerscope::reports {

struct IndexLayerRow {
  std::string label, group;
  long cols = 0, rows = 0;
  double mean_um = 0, variance_um2 = 0, skewness = 0, coverage = 0;
  std::optional<double> packing_fraction;
};

struct IndexPage {
  std::string title, version, git_revision, manifest;
  std::vector<IndexLayerRow> layers;
  std::vector<std::string> tables;   ///< file names, in order written
  std::vector<std::string> figures;  ///< file names, every format of a figure in a row
  std::size_t formats = 1;
  std::vector<std::string> readouts;  ///< stems of map figures with a <stem>.data.js
};

std::string index_html(const IndexPage& page);

/// The map's data for the readout: LS_MAPS["<stem>"] = {rows, cols, pixel_um, page, box, unit,
/// quantity, data (row-major from row 0 = smallest y, null where invalid)}.
std::string map_data_js(const std::string& stem, const LayerMap& map, const std::string& quantity);

/// Maps larger than this get no readout (the data file would be too large to load).
inline constexpr long kMaxReadoutPixels = 2'000'000;

}  // namespace layerscope::reports
