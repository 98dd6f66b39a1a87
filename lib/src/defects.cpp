#include "layerscope/defects.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "layerscope/error.hpp"

namespace layerscope {
namespace {

/// The map's valid pixels as an 8-bit mask (255 = valid).
cv::Mat valid_mask(const LayerMap& map) {
  const int rows = static_cast<int>(map.rows()), cols = static_cast<int>(map.cols());
  cv::Mat m(rows, cols, CV_8U, cv::Scalar(255));
  if (map.valid.size() == 0) return m;
  for (int r = 0; r < rows; ++r) {
    auto* row = m.ptr<std::uint8_t>(r);
    for (int c = 0; c < cols; ++c)
      row[c] = map.valid(r, c) ? 255 : 0;
  }
  return m;
}

/// Per-label sums of one pass over the label image.
struct LabelSums {
  double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0, st = 0, tmax = -1e300;
};

/// The components of `mask` (8-connected), measured on the depths `t` (unsmoothed).
struct Labelled {
  cv::Mat labels;
  cv::Mat stats;
  std::vector<LabelSums> sums;
  int count = 0;  ///< labels 1..count-1 are components
};

Labelled label(const cv::Mat& mask, const LayerMap& map) {
  Labelled l;
  cv::Mat centroids;
  l.count = cv::connectedComponentsWithStats(mask, l.labels, l.stats, centroids, 8, CV_32S);
  l.sums.assign(static_cast<std::size_t>(l.count), {});
  for (int r = 0; r < l.labels.rows; ++r) {
    const int* row = l.labels.ptr<int>(r);
    for (int c = 0; c < l.labels.cols; ++c) {
      if (row[c] == 0) continue;
      auto& s = l.sums[static_cast<std::size_t>(row[c])];
      const double x = c, y = r, t = map.depth_um(r, c);
      s.n += 1, s.sx += x, s.sy += y, s.sxx += x * x, s.syy += y * y, s.sxy += x * y;
      s.st += t, s.tmax = std::max(s.tmax, t);
    }
  }
  return l;
}

/// The measured component of label k: area, box, centroid, orientation, extent on the major axis.
DefectComponent measure(const Labelled& l, int k, DefectKind kind, double p_mm) {
  const auto& s = l.sums[static_cast<std::size_t>(k)];
  DefectComponent d;
  d.kind = kind;
  d.pixels = static_cast<std::size_t>(s.n);
  d.area_mm2 = s.n * p_mm * p_mm;
  const double cx = s.sx / s.n, cy = s.sy / s.n;
  d.centroid_x_mm = (cx + 0.5) * p_mm;
  d.centroid_y_mm = (cy + 0.5) * p_mm;
  const int left = l.stats.at<int>(k, cv::CC_STAT_LEFT), top = l.stats.at<int>(k, cv::CC_STAT_TOP);
  const int w = l.stats.at<int>(k, cv::CC_STAT_WIDTH), h = l.stats.at<int>(k, cv::CC_STAT_HEIGHT);
  d.x0_mm = left * p_mm, d.x1_mm = (left + w) * p_mm;
  d.y0_mm = top * p_mm, d.y1_mm = (top + h) * p_mm;
  d.touches_edge = left == 0 || top == 0 || left + w == l.labels.cols || top + h == l.labels.rows;
  const double mu20 = s.sxx / s.n - cx * cx, mu02 = s.syy / s.n - cy * cy,
               mu11 = s.sxy / s.n - cx * cy;
  const double theta = 0.5 * std::atan2(2 * mu11, mu20 - mu02);
  d.orientation_deg = theta * 180.0 / std::numbers::pi;
  if (d.orientation_deg <= -90.0) d.orientation_deg += 180.0;
  // Extent along the major axis: the projections of the pixel centres in the box.
  const double ct = std::cos(theta), sn = std::sin(theta);
  double lo = 1e300, hi = -1e300;
  for (int r = top; r < top + h; ++r) {
    const int* row = l.labels.ptr<int>(r);
    for (int c = left; c < left + w; ++c) {
      if (row[c] != k) continue;
      const double u = (c - cx) * ct + (r - cy) * sn;
      lo = std::min(lo, u), hi = std::max(hi, u);
    }
  }
  d.length_mm = (hi - lo + 1.0) * p_mm;
  d.mean_width_mm = d.area_mm2 / d.length_mm;
  d.mean_depth_um = s.st / s.n;
  d.peak_depth_um = s.tmax;
  return d;
}

/// The outer contours of the kept components (pixel centres, mm), each given to the component
/// whose label its first point carries.
void attach_outlines(const Labelled& l, const std::vector<int>& kept_label,
                     std::vector<DefectComponent>& out, std::size_t first, double p_mm) {
  cv::Mat keep(l.labels.size(), CV_8U, cv::Scalar(0));
  std::vector<int> slot(static_cast<std::size_t>(l.count), -1);
  for (std::size_t i = 0; i < kept_label.size(); ++i)
    slot[static_cast<std::size_t>(kept_label[i])] = static_cast<int>(first + i);
  for (int r = 0; r < l.labels.rows; ++r) {
    const int* row = l.labels.ptr<int>(r);
    auto* k = keep.ptr<std::uint8_t>(r);
    for (int c = 0; c < l.labels.cols; ++c)
      if (row[c] > 0 && slot[static_cast<std::size_t>(row[c])] >= 0) k[c] = 255;
  }
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(keep, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  for (const auto& contour : contours) {
    const int lab = l.labels.at<int>(contour.front());
    if (lab <= 0 || slot[static_cast<std::size_t>(lab)] < 0) continue;
    auto& d = out[static_cast<std::size_t>(slot[static_cast<std::size_t>(lab)])];
    if (d.outline_x_mm.size() >= contour.size()) continue;  // keep the longest
    d.outline_x_mm.clear(), d.outline_y_mm.clear();
    for (const auto& pt : contour) {
      d.outline_x_mm.push_back((pt.x + 0.5) * p_mm);
      d.outline_y_mm.push_back((pt.y + 0.5) * p_mm);
    }
    d.outline_x_mm.push_back(d.outline_x_mm.front());
    d.outline_y_mm.push_back(d.outline_y_mm.front());
  }
}

/// Depth smoothed along x by a running median of `width` pixels (odd) over the valid pixels of
/// the window (the lower middle value when their number is even; windows cut at the map's ends),
/// kept in a sorted window that slides along each row. A running median moves a step edge by no
/// pixel, so a streak's length is kept whatever its depth (a running mean would shorten a
/// shallow streak); it is 0 where the window holds no valid pixel.
cv::Mat smoothed_along_x(const LayerMap& map, const cv::Mat& valid, int width) {
  const int rows = valid.rows, cols = valid.cols, half = width / 2;
  cv::Mat out(rows, cols, CV_64F, cv::Scalar(0));
  std::vector<float> window;
  window.reserve(static_cast<std::size_t>(width));
  for (int r = 0; r < rows; ++r) {
    const auto* ok = valid.ptr<std::uint8_t>(r);
    auto* o = out.ptr<double>(r);
    const float* t = &map.depth_um(r, 0);
    window.clear();
    auto add = [&](int c) {
      if (c >= 0 && c < cols && ok[c])
        window.insert(std::lower_bound(window.begin(), window.end(), t[c]), t[c]);
    };
    auto drop = [&](int c) {
      if (c >= 0 && c < cols && ok[c])
        window.erase(std::lower_bound(window.begin(), window.end(), t[c]));
    };
    for (int c = -half; c < half; ++c)
      add(c);
    for (int c = 0; c < cols; ++c) {
      add(c + half);
      if (!window.empty()) o[c] = window[(window.size() - 1) / 2];
      drop(c - half);
    }
  }
  return out;
}

struct MapMoments {
  double mean = 0, sd = 0, median = 0;
};
MapMoments map_moments(const LayerMap& map) {
  SummaryOptions o;
  o.percentiles = {50.0};
  const Summary s = summarize(map, o);
  return {s.mean_um, s.std_um, s.percentiles.at(0).value_um};
}

/// (median, p90, largest) of the areas; zeros when there are none.
void area_distribution(const std::vector<double>& a, double& median, double& p90, double& largest) {
  if (a.empty()) return;
  median = percentile_of_values(a, 50.0);
  p90 = percentile_of_values(a, 90.0);
  largest = *std::max_element(a.begin(), a.end());
}

void find_bare_patches(const LayerMap& map, const cv::Mat& valid, DefectReport& rep) {
  const auto tau = coverage_threshold(map, rep.options.bare);
  rep.bare.threshold_um = tau.tau_um;
  rep.bare.threshold_rule = tau.rule;
  rep.bare.large_patch_mm2 = rep.options.large_patch_mm2;
  cv::Mat mask(valid.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < valid.rows; ++r)
    for (int c = 0; c < valid.cols; ++c)
      if (valid.at<std::uint8_t>(r, c) && map.depth_um(r, c) <= tau.tau_um)
        mask.at<std::uint8_t>(r, c) = 255;
  const double p = map.pixel_size_um * 1e-3;
  const Labelled l = label(mask, map);
  std::vector<int> kept;
  std::vector<double> areas;
  const std::size_t first = rep.components.size();
  double area = 0, large = 0;
  for (int k = 1; k < l.count; ++k) {
    rep.components.push_back(measure(l, k, DefectKind::bare_patch, p));
    kept.push_back(k);
    const double a = rep.components.back().area_mm2;
    areas.push_back(a);
    area += a;
    if (a > rep.options.large_patch_mm2) large += a;
  }
  attach_outlines(l, kept, rep.components, first, p);
  rep.bare.count = kept.size();
  rep.bare.area_fraction = area / rep.valid_area_mm2;
  rep.bare.fraction_in_large = large / rep.valid_area_mm2;
  area_distribution(areas, rep.bare.median_area_mm2, rep.bare.p90_area_mm2,
                    rep.bare.largest_area_mm2);
}

void find_streaks(const LayerMap& map, const cv::Mat& valid, const MapMoments& mm,
                  DefectReport& rep) {
  const auto& o = rep.options;
  const double p = map.pixel_size_um * 1e-3;
  int width = std::max(1, static_cast<int>(std::lround(o.streak_smooth_mm / p)));
  if (width % 2 == 0) ++width;  // centred window
  width = std::min(width, 2 * valid.cols + 1);
  const cv::Mat smooth = smoothed_along_x(map, valid, width);
  rep.streaks.median_depth_um = mm.median;
  rep.streaks.threshold_um = o.streak_depth_fraction * mm.median;
  cv::Mat mask(valid.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < valid.rows; ++r)
    for (int c = 0; c < valid.cols; ++c)
      if (valid.at<std::uint8_t>(r, c) && smooth.at<double>(r, c) < rep.streaks.threshold_um)
        mask.at<std::uint8_t>(r, c) = 255;
  const Labelled l = label(mask, map);
  std::vector<int> kept;
  const std::size_t first = rep.components.size();
  double missing = 0;
  for (int k = 1; k < l.count; ++k) {
    DefectComponent d = measure(l, k, DefectKind::streak, p);
    const bool along_x = std::abs(d.orientation_deg) < 45.0;
    if (!along_x || d.length_mm < o.streak_min_length_mm ||
        d.length_mm / d.mean_width_mm < o.streak_min_aspect)
      continue;
    const double volume = (mm.median - d.mean_depth_um) * d.area_mm2;  // µm·mm²
    d.deficit_um_mm = volume / d.length_mm;
    missing += volume;
    rep.streaks.total_length_mm += d.length_mm;
    rep.components.push_back(std::move(d));
    kept.push_back(k);
  }
  attach_outlines(l, kept, rep.components, first, p);
  const double cm2 = rep.valid_area_mm2 / 100.0;
  rep.streaks.count = kept.size();
  rep.streaks.count_per_cm2 = static_cast<double>(kept.size()) / cm2;
  rep.streaks.length_mm_per_cm2 = rep.streaks.total_length_mm / cm2;
  rep.streaks.missing_volume_fraction =
      mm.median > 0 ? missing / (mm.median * rep.valid_area_mm2) : 0.0;
}

void find_clumps(const LayerMap& map, const cv::Mat& valid, const MapMoments& mm,
                 DefectReport& rep) {
  const auto& o = rep.options;
  const double p = map.pixel_size_um * 1e-3;
  rep.clumps.threshold_um = mm.mean + o.clump_k_sd * mm.sd;
  cv::Mat mask(valid.size(), CV_8U, cv::Scalar(0));
  for (int r = 0; r < valid.rows; ++r)
    for (int c = 0; c < valid.cols; ++c)
      if (valid.at<std::uint8_t>(r, c) && map.depth_um(r, c) > rep.clumps.threshold_um)
        mask.at<std::uint8_t>(r, c) = 255;
  const Labelled l = label(mask, map);
  std::vector<int> kept;
  std::vector<double> areas;
  const std::size_t first = rep.components.size();
  double area = 0;
  for (int k = 1; k < l.count; ++k) {
    DefectComponent d = measure(l, k, DefectKind::clump, p);
    if (d.area_mm2 < o.clump_min_area_mm2) continue;
    d.excess_um_mm2 = (d.mean_depth_um - mm.mean) * d.area_mm2;
    areas.push_back(d.area_mm2);
    area += d.area_mm2;
    rep.components.push_back(std::move(d));
    kept.push_back(k);
  }
  attach_outlines(l, kept, rep.components, first, p);
  rep.clumps.count = kept.size();
  rep.clumps.count_per_cm2 = static_cast<double>(kept.size()) / (rep.valid_area_mm2 / 100.0);
  rep.clumps.area_fraction = area / rep.valid_area_mm2;
  area_distribution(areas, rep.clumps.median_area_mm2, rep.clumps.p90_area_mm2,
                    rep.clumps.largest_area_mm2);
}

void check_range(double v, double lo, double hi, const char* option, const char* meaning) {
  if (!(v >= lo && v <= hi)) {
    throw ConfigError(fmt::format("{} = {}: expected {} in [{}, {}]", option, v, meaning, lo, hi));
  }
}

}  // namespace

const char* to_string(DefectKind k) {
  switch (k) {
    case DefectKind::bare_patch:
      return "bare_patch";
    case DefectKind::streak:
      return "streak";
    case DefectKind::clump:
      return "clump";
  }
  return "bare_patch";
}

void DefectOptions::validate() const {
  if (bare.threshold_um)
    check_range(*bare.threshold_um, 0, 1e4, "--bare-threshold-um", "a depth (µm)");
  check_range(bare.k_sigma, 0, 100, "--k-sigma", "a multiple of the median σ");
  check_range(large_patch_mm2, 0, 1e6, "--large-patch-mm2", "an area (mm²)");
  check_range(streak_smooth_mm, 0, 1e3, "--streak-smooth-mm", "a length (mm)");
  if (!(streak_depth_fraction > 0 && streak_depth_fraction < 1)) {
    throw ConfigError(fmt::format(
        "--streak-depth-fraction = {}: expected a fraction of the median depth in (0, 1)",
        streak_depth_fraction));
  }
  check_range(streak_min_length_mm, 0, 1e4, "--streak-min-length-mm", "a length (mm)");
  check_range(streak_min_aspect, 1, 1e6, "--streak-min-aspect", "a length/width ratio");
  check_range(clump_k_sd, 0, 100, "--clump-k-sd", "a multiple of the layer's sd");
  check_range(clump_min_area_mm2, 0, 1e6, "--clump-min-area-mm2", "an area (mm²)");
}

DefectReport find_defects(const LayerMap& map, const DefectOptions& options) {
  options.validate();
  DefectReport rep;
  rep.options = options;
  rep.valid_pixels = valid_count(map);
  if (rep.valid_pixels == 0) {
    throw AnalysisError(fmt::format("map {}: no valid pixel to look for defects in", map.name));
  }
  const double p = map.pixel_size_um * 1e-3;
  rep.valid_area_mm2 = static_cast<double>(rep.valid_pixels) * p * p;
  const cv::Mat valid = valid_mask(map);
  const MapMoments mm = map_moments(map);
  find_bare_patches(map, valid, rep);
  find_streaks(map, valid, mm, rep);
  find_clumps(map, valid, mm, rep);
  return rep;
}

}  // namespace layerscope
