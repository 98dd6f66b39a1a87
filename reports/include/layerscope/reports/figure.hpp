#pragma once
// Figures, drawn headless with PLplot's cairo drivers: PNG (raster), SVG and PDF (vector). Every
// figure has a CSV beside it that holds exactly what is plotted (docs/formats.md), with its units
// in the header. All writes are atomic (temporary file, then rename) and refuse an existing file
// unless `force` is set.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"

namespace layerscope::reports {

namespace fs = std::filesystem;

enum class Format { png, svg, pdf };
const char* to_string(Format f);                  ///< "png", "svg", "pdf" (the file extension)
Format format_from_string(const std::string& s);  ///< throws ConfigError naming the value
Format format_from_path(const fs::path& p);       ///< by extension; throws OutputError

/// One curve of a line figure; with `lower` and `upper` (same length as x) a shaded band is drawn
/// under the curve (e.g. a CDF's ±3σ band over repeated layers).
struct Series {
  std::string label;
  std::vector<double> x, y;
  std::vector<double> lower, upper;
  bool dashed = false;
  bool markers = false;       ///< points marked as well (sweep plots)
  std::vector<double> error;  ///< optional ± error bar per point (same length as y)
  bool muted = false;         ///< thin grey line, left out of the legend (many similar curves)
  bool points_only = false;   ///< markers without the connecting line (scatter plots)
  /// Colour from the viridis map at this fraction in [0, 1] (curves coloured by a parameter),
  /// instead of the next colour of the palette; quantised to 16 levels.
  std::optional<double> colour_fraction;
};

/// An x–y plot. Labels carry their units, e.g. "depth t (µm)". Log axes skip points ≤ 0 (the CSV
/// keeps them: it holds the data, the plot what a log axis can show).
struct LineFigure {
  std::string title;
  std::string x_label, y_label;
  bool log_x = false, log_y = false;
  std::optional<double> y_min, y_max;  ///< fixed range (e.g. 0–1 for a CDF); data range otherwise
  std::vector<Series> series;
  std::vector<std::string> notes;  ///< extra lines of the CSV header (provenance)
};

/// A closed or open polyline drawn over a map (mm), e.g. a defect's contour.
struct Outline {
  std::vector<double> x_mm, y_mm;  ///< one point: a square of `mark_mm` around it
  int colour = 0;                  ///< index into kOutlineColours
  double mark_mm = 0;
};
/// Outline colours that stand out on viridis: red, orange, black, white.
inline constexpr int kOutlineColours[4][3] = {
    {228, 26, 28}, {255, 127, 0}, {0, 0, 0}, {255, 255, 255}};

struct MapFigureOptions {
  std::string title;
  std::string subtitle;  ///< a second line under the title (e.g. what the outlines mean)
  std::string colour_label = "effective depth (µm)";
  std::optional<double> z_min,
      z_max;  ///< colour range; default: the valid pixels' 1st–99th percentile
  std::vector<std::string> notes;
  std::vector<Outline> outlines;
};

/// The resolved colour range of a map figure: explicit limits, or the 1st and 99th percentile of
/// the valid pixels (so a few outliers do not wash out the map).
std::pair<double, double> map_colour_range(const LayerMap& map, const MapFigureOptions& options);

/// Page size in pixels (PNG) or points (SVG, PDF) that the figure functions use.
struct PageSize {
  int width = 1000, height = 600;
};
/// Where a map figure puts the map: its page, and the plot box in page units from the page's
/// left and bottom edges. The box has the map's aspect ratio, 900 units along its longer side
/// (at least 4 units along the shorter one).
struct MapLayout {
  PageSize page;
  double box_left = 90, box_bottom = 80, box_width = 900, box_height = 900;
};
MapLayout map_layout(const LayerMap& map);
/// The same layout for any box of width_mm × height_mm.
MapLayout mm_layout(double width_mm, double height_mm);

/// The length of the map figure's scale bar (mm): 1, 2 or 5 × 10^k, the largest not above a
/// fifth of the map's width.
double scale_bar_mm(double width_mm);

/// Long-form CSV of a line figure: series, x, y, and lower/upper/error where any series has them.
std::string line_figure_csv(const LineFigure& fig);
/// CSV of a map figure: the first row holds the pixel centres' x (mm), the first column the
/// centres' y (mm); the cells are the plotted depth (µm), empty where a pixel is invalid.
std::string map_figure_csv(const LayerMap& map, const MapFigureOptions& options);

/// Draws the figure into `out` (format from its extension). Throws OutputError if the file exists
/// and `force` is not set, or if PLplot's driver for the format is missing.
void render_line_figure(const LineFigure& fig, const fs::path& out, bool force);
/// A depth map in true aspect ratio, x (spreading) to the right, y up, axes in mm, with a colour
/// bar in µm and a scale bar; invalid pixels are left blank.
void render_map_figure(const LayerMap& map, const MapFigureOptions& options, const fs::path& out,
                       bool force);

/// Particles drawn as discs in a plane (mm): a top view (x, y) or a side view (x, z), each disc
/// filled with the viridis colour of its value on [value_min, value_max], drawn in the given
/// order (later discs on top), clipped to the window.
struct DiscFigure {
  std::string title, subtitle;
  std::string x_label = "x, spreading direction (mm)", y_label = "y (mm)";
  std::string colour_label;
  double u0_mm = 0, u1_mm = 1, v0_mm = 0, v1_mm = 1;  ///< the window
  std::vector<double> u_mm, v_mm, r_mm, value;
  double value_min = 0, value_max = 1;
  /// Optional circle outline (the roller's section at that time), and a line at v = 0 (the
  /// substrate of a side view).
  std::optional<std::array<double, 3>> circle_mm;  ///< centre u, centre v, radius
  bool substrate_line = false;
  std::vector<std::string> notes;
};
/// CSV of a disc figure: one row per disc (u, v, radius in mm, value), the labels in the header.
std::string disc_figure_csv(const DiscFigure& fig);
/// Draws it with the map figures' frame: axes in mm at true aspect, scale bar, colour bar.
void render_disc_figure(const DiscFigure& fig, const fs::path& out, bool force);

}  // namespace layerscope::reports
