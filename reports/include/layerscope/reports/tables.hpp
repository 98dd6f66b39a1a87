#pragma once
// Tables shared by several subcommands (metrics, psd, washboard, demo).
#include <string>
#include <vector>

#include "layerscope/psd.hpp"
#include "layerscope/reports/format.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/washboard.hpp"

namespace layerscope::reports {

/// Quantities as rows (with units), maps as columns.
std::string summary_table(const std::vector<std::string>& names, const std::vector<Summary>& s,
                          const LayerSetStats* set = nullptr);
/// One row per map; with a set, two more rows: set_mean and set_sd (sample sd, J − 1).
std::string summary_csv(const std::vector<std::string>& names, const std::vector<Summary>& s,
                        const LayerSetStats* set = nullptr);
ordered_json set_json(const LayerSetStats& set);
/// t_um, cdf_mean, cdf_sd, cdf_lower, cdf_upper, then one column per layer.
std::string cdf_csv(const LayerSetStats& set, const std::vector<LayerMap>& maps,
                    const std::vector<std::string>& names);

/// Long format: layer, region, bin, half_angle_deg, f_lo/f_hi/f_centre (1/mm), cells,
/// variance_um2, density_um2_mm, noise_variance_um2. bin = band | below | beyond.
std::string spectra_csv_header();
std::string spectra_csv_rows(const std::string& layer, const PsdSpectra& s);

std::string washboard_text(const WashboardInput& in, const WashboardPrediction& p);
std::string detection_text(const WashboardDetection& d);
ordered_json washboard_json(const WashboardInput& in, const WashboardPrediction& p);
ordered_json detection_json(const WashboardDetection& d);

}  // namespace layerscope::reports
