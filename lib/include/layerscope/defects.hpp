#pragma once
/// Defects of a layer map: bare patches, streaks and clumps as connected regions (docs/defects.md).
///
/// Conventions shared by the three kinds:
///  - components are 8-connected (OpenCV connectedComponentsWithStats); only valid pixels join a
///    component, so an invalid pixel never links two regions;
///  - a component "touches the edge" when one of its pixels is in the first or last row or column
///    of the map (its extent may continue beyond the map: its size is then a lower bound);
///  - sizes are in mm and mm² (pixel p: area p² per pixel), depths in µm; densities per cm² are
///    over the valid area of the map;
///  - orientation: the angle (degrees, in (−90, 90]) of the component's major axis from +x
///    (spreading) towards +y, from its central second moments μ20, μ02, μ11 (image moments with
///    x = column, y = row): θ = ½ atan2(2 μ11, μ20 − μ02);
///  - length: the extent of the pixel centres projected on the major axis, plus one pixel; mean
///    width = area / length.
#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/stats.hpp"

namespace layerscope {

enum class DefectKind { bare_patch, streak, clump };
const char* to_string(DefectKind k);  ///< "bare_patch", "streak", "clump"

struct DefectOptions {
  /// Bare patches: pixels with t ≤ τ, τ as for the coverage (explicit, k·median σ, or 0).
  CoverageOptions bare;
  double large_patch_mm2 = 0.05;  ///< the area fraction in patches larger than this is reported
  /// Streaks: the depth smoothed by a running median of this length along x (the spreading
  /// direction, over valid pixels only), so particle-scale noise is removed while a streak's
  /// width across y and its ends along x are kept; pixels whose smoothed depth is below
  /// streak_depth_fraction × the map's median depth are candidates, and a candidate component is
  /// a streak when its major axis is within 45° of x, its length at least streak_min_length_mm
  /// and its length / mean width at least streak_min_aspect.
  double streak_smooth_mm = 0.25;
  double streak_depth_fraction = 0.5;
  double streak_min_length_mm = 1.0;  ///< along the major axis
  double streak_min_aspect = 4.0;     ///< length / mean width
  /// Clumps: pixels deeper than mean + clump_k_sd · sd (population sd of the valid pixels).
  double clump_k_sd = 3.0;
  /// Smaller components are not clumps: a clump is an agglomerate of several particles, and
  /// single-pixel excursions of a rough layer beyond 3 sd are not (0.01 mm²: a disc of 113 µm).
  double clump_min_area_mm2 = 0.01;

  /// ConfigError naming the option (`--streak-depth-fraction` ...) for a value out of range.
  void validate() const;
};

/// One connected region. Fields that a kind does not use are 0.
struct DefectComponent {
  DefectKind kind = DefectKind::bare_patch;
  std::size_t pixels = 0;
  double area_mm2 = 0;
  double centroid_x_mm = 0, centroid_y_mm = 0;
  double x0_mm = 0, x1_mm = 0, y0_mm = 0, y1_mm = 0;  ///< bounding box (pixel edges)
  double length_mm = 0, mean_width_mm = 0, orientation_deg = 0;
  double mean_depth_um = 0;
  /// Streaks: the missing volume per unit length (µm·mm), Σ (median − t_i) p² / length, with
  /// t_i the unsmoothed depths of its pixels. Clumps: the excess volume over the mean (µm·mm²).
  double deficit_um_mm = 0;
  double excess_um_mm2 = 0;
  double peak_depth_um = 0;  ///< clumps: the deepest pixel
  bool touches_edge = false;
  /// The outer contour (pixel corners, mm), closed, for overlays.
  std::vector<double> outline_x_mm, outline_y_mm;
};

struct BarePatchStats {
  double threshold_um = 0;
  std::string threshold_rule;
  std::size_t count = 0;
  double area_fraction = 0;  ///< patch area / valid area
  double median_area_mm2 = 0, p90_area_mm2 = 0, largest_area_mm2 = 0;
  double large_patch_mm2 = 0;
  double fraction_in_large = 0;  ///< area in patches > large_patch_mm2, over the valid area
};

struct StreakStats {
  double median_depth_um = 0;  ///< the reference depth
  double threshold_um = 0;     ///< streak_depth_fraction × median
  std::size_t count = 0;
  double count_per_cm2 = 0;
  double total_length_mm = 0;
  double length_mm_per_cm2 = 0;
  /// Σ over streaks of the missing volume, over median × valid area (the volume the layer would
  /// hold at its median depth).
  double missing_volume_fraction = 0;
};

struct ClumpStats {
  double threshold_um = 0;  ///< mean + k·sd
  std::size_t count = 0;
  double count_per_cm2 = 0;
  double median_area_mm2 = 0, p90_area_mm2 = 0, largest_area_mm2 = 0;
  double area_fraction = 0;
};

struct DefectReport {
  DefectOptions options;
  std::size_t valid_pixels = 0;
  double valid_area_mm2 = 0;
  BarePatchStats bare;
  StreakStats streaks;
  ClumpStats clumps;
  std::vector<DefectComponent> components;  ///< bare patches, then streaks, then clumps
};

/// Finds the three kinds of defect. Throws AnalysisError when the map has no valid pixel and
/// ConfigError for invalid options.
DefectReport find_defects(const LayerMap& map, const DefectOptions& options = {});

}  // namespace layerscope
