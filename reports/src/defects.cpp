#include "layerscope/reports/defects.hpp"

#include <fmt/format.h>

namespace layerscope::reports {

ordered_json defect_options_json(const DefectOptions& o) {
  return {{"bare_threshold_um", json_number(o.bare.threshold_um)},
          {"bare_k_sigma", o.bare.k_sigma},
          {"large_patch_mm2", o.large_patch_mm2},
          {"streak_smooth_mm", o.streak_smooth_mm},
          {"streak_depth_fraction", o.streak_depth_fraction},
          {"streak_min_length_mm", o.streak_min_length_mm},
          {"streak_min_aspect", o.streak_min_aspect},
          {"clump_k_sd", o.clump_k_sd},
          {"clump_min_area_mm2", o.clump_min_area_mm2},
          {"connectivity", 8}};
}

namespace {

ordered_json component_json(const DefectComponent& c) {
  ordered_json j = {{"kind", to_string(c.kind)},
                    {"pixels", c.pixels},
                    {"area_mm2", c.area_mm2},
                    {"centroid_mm", {c.centroid_x_mm, c.centroid_y_mm}},
                    {"box_mm", {c.x0_mm, c.x1_mm, c.y0_mm, c.y1_mm}},
                    {"length_mm", c.length_mm},
                    {"mean_width_mm", c.mean_width_mm},
                    {"orientation_deg", c.orientation_deg},
                    {"mean_depth_um", c.mean_depth_um},
                    {"touches_edge", c.touches_edge}};
  if (c.kind == DefectKind::streak) j["deficit_um_mm"] = c.deficit_um_mm;
  if (c.kind == DefectKind::clump) {
    j["excess_um_mm2"] = c.excess_um_mm2;
    j["peak_depth_um"] = c.peak_depth_um;
  }
  return j;
}

}  // namespace

ordered_json defects_json(const std::string& name, const DefectReport& r, bool components) {
  ordered_json j = {{"map", name},
                    {"valid_pixels", r.valid_pixels},
                    {"valid_area_mm2", r.valid_area_mm2},
                    {"bare_patches",
                     {{"threshold_um", r.bare.threshold_um},
                      {"threshold_rule", r.bare.threshold_rule},
                      {"count", r.bare.count},
                      {"area_fraction", r.bare.area_fraction},
                      {"median_area_mm2", r.bare.median_area_mm2},
                      {"p90_area_mm2", r.bare.p90_area_mm2},
                      {"largest_area_mm2", r.bare.largest_area_mm2},
                      {"large_patch_mm2", r.bare.large_patch_mm2},
                      {"fraction_in_large_patches", r.bare.fraction_in_large}}},
                    {"streaks",
                     {{"median_depth_um", r.streaks.median_depth_um},
                      {"threshold_um", r.streaks.threshold_um},
                      {"count", r.streaks.count},
                      {"count_per_cm2", r.streaks.count_per_cm2},
                      {"total_length_mm", r.streaks.total_length_mm},
                      {"length_mm_per_cm2", r.streaks.length_mm_per_cm2},
                      {"missing_volume_fraction", r.streaks.missing_volume_fraction}}},
                    {"clumps",
                     {{"threshold_um", r.clumps.threshold_um},
                      {"count", r.clumps.count},
                      {"count_per_cm2", r.clumps.count_per_cm2},
                      {"area_fraction", r.clumps.area_fraction},
                      {"median_area_mm2", r.clumps.median_area_mm2},
                      {"p90_area_mm2", r.clumps.p90_area_mm2},
                      {"largest_area_mm2", r.clumps.largest_area_mm2}}}};
  if (components) {
    j["components"] = ordered_json::array();
    for (const auto& c : r.components)
      j["components"].push_back(component_json(c));
  }
  return j;
}

std::vector<std::string> defects_csv_header() {
  return {"map",
          "valid_area_mm2",
          "bare_threshold_um",
          "bare_count",
          "bare_area_fraction",
          "bare_median_area_mm2",
          "bare_p90_area_mm2",
          "bare_largest_area_mm2",
          "bare_fraction_in_large",
          "streak_threshold_um",
          "streak_count",
          "streak_count_per_cm2",
          "streak_length_mm_per_cm2",
          "streak_missing_volume_fraction",
          "clump_threshold_um",
          "clump_count",
          "clump_count_per_cm2",
          "clump_area_fraction",
          "clump_median_area_mm2",
          "clump_largest_area_mm2"};
}

std::vector<std::string> defects_csv_row(const std::string& name, const DefectReport& r) {
  auto n = [](double v) { return format_number(v); };
  auto z = [](std::size_t v) { return std::to_string(v); };
  return {name,
          n(r.valid_area_mm2),
          n(r.bare.threshold_um),
          z(r.bare.count),
          n(r.bare.area_fraction),
          n(r.bare.median_area_mm2),
          n(r.bare.p90_area_mm2),
          n(r.bare.largest_area_mm2),
          n(r.bare.fraction_in_large),
          n(r.streaks.threshold_um),
          z(r.streaks.count),
          n(r.streaks.count_per_cm2),
          n(r.streaks.length_mm_per_cm2),
          n(r.streaks.missing_volume_fraction),
          n(r.clumps.threshold_um),
          z(r.clumps.count),
          n(r.clumps.count_per_cm2),
          n(r.clumps.area_fraction),
          n(r.clumps.median_area_mm2),
          n(r.clumps.largest_area_mm2)};
}

std::string defect_components_csv(const DefectReport& r) {
  std::string out =
      join_csv({"kind", "pixels", "area_mm2", "centroid_x_mm", "centroid_y_mm", "x0_mm", "x1_mm",
                "y0_mm", "y1_mm", "length_mm", "mean_width_mm", "orientation_deg", "mean_depth_um",
                "deficit_um_mm", "excess_um_mm2", "peak_depth_um", "touches_edge"});
  for (const auto& c : r.components) {
    out += join_csv({to_string(c.kind), std::to_string(c.pixels), format_number(c.area_mm2),
                     format_number(c.centroid_x_mm), format_number(c.centroid_y_mm),
                     format_number(c.x0_mm), format_number(c.x1_mm), format_number(c.y0_mm),
                     format_number(c.y1_mm), format_number(c.length_mm),
                     format_number(c.mean_width_mm), format_number(c.orientation_deg),
                     format_number(c.mean_depth_um), format_number(c.deficit_um_mm),
                     format_number(c.excess_um_mm2), format_number(c.peak_depth_um),
                     c.touches_edge ? "1" : "0"});
  }
  return out;
}

MapFigureOptions defect_overlay_options(const LayerMap& map, const DefectReport& r,
                                        const std::string& title) {
  MapFigureOptions o;
  o.title = title;
  o.subtitle = fmt::format(
      "outlined: {} bare patches (red, t ≤ {:.3g} µm), {} streaks (orange), {} clumps (black)",
      r.bare.count, r.bare.threshold_um, r.streaks.count, r.clumps.count);
  const double p = map.pixel_size_um * 1e-3;
  for (const auto& c : r.components) {
    Outline l;
    l.colour = c.kind == DefectKind::bare_patch ? 0 : c.kind == DefectKind::streak ? 1 : 2;
    if (c.outline_x_mm.size() <= 2) {
      l.x_mm = {c.centroid_x_mm}, l.y_mm = {c.centroid_y_mm};
      l.mark_mm = std::max(p, c.length_mm);
    } else {
      l.x_mm = c.outline_x_mm, l.y_mm = c.outline_y_mm;
    }
    o.outlines.push_back(std::move(l));
  }
  return o;
}

}  // namespace layerscope::reports
