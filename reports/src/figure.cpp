#include "layerscope/reports/figure.hpp"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>
#include <unistd.h>
#include <fmt/format.h>
#include <plplot/plstream.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <numbers>
#include <set>
#include <stdexcept>

#include "layerscope/error.hpp"
#include "layerscope/reports/format.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"

namespace layerscope::reports {

namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// PLplot keeps global state across its streams; one figure is drawn at a time.
std::mutex g_plplot;

// PLplot's cairo driver of each format: pngcairo, svgcairo, pdfcairo.
std::string device_of(Format f) {
  return std::string(to_string(f)) + "cairo";
}

/// PLplot lists its drivers, at its first call, through a temporary file in TMPDIR (else /tmp)
/// and ends the process ("No device drivers found") when it cannot write one: checked first, so
/// a full or unwritable temporary directory is an OutputError naming the figure. The exit
/// handler is the last resort (exit 6, the output-error code, instead of PLplot's 1).
void check_plplot_temp(const fs::path& figure) {
  plsexit([](PLCHAR_VECTOR) { return 6; });
  const char* env = std::getenv("TMPDIR");
  const std::string dir = env && *env ? env : "/tmp";
  std::string name = dir + "/layerscope-plplot-XXXXXX";
  const int fd = ::mkstemp(name.data());
  bool ok = fd >= 0;
  int err = errno;
  if (ok) {
    const std::string probe(16384, ' ');  // more than PLplot's list of drivers
    ok = ::write(fd, probe.data(), probe.size()) == static_cast<ssize_t>(probe.size());
    err = errno;
    ::close(fd);
    ::unlink(name.c_str());
  }
  if (!ok) {
    throw OutputError(
        fmt::format("{}: PLplot needs a temporary file in {} (TMPDIR) and cannot write one: {}",
                    figure.string(), dir, std::strerror(err)));
  }
}

// PLplot ends the process (plexit) on an unknown device, so the device is looked up first.
void require_device(const std::string& name, Format f, const fs::path& figure) {
  static std::mutex m;
  static std::set<std::string> devices;
  static bool listed = false;
  {
    const std::lock_guard<std::mutex> lock(m);
    if (!listed) {
      check_plplot_temp(figure);
      int n = 64;
      std::vector<const char*> mv(static_cast<std::size_t>(n)), dv(static_cast<std::size_t>(n));
      const char** menu = mv.data();
      const char** names = dv.data();
      plgDevs(&menu, &names, &n);
      for (int i = 0; i < n; ++i)
        devices.insert(names[i]);
      listed = true;
    }
  }
  if (!devices.count(name)) {
    throw OutputError(fmt::format(
        "PLplot has no '{}' driver for {} figures: install the Debian package plplot-driver-cairo",
        name, to_string(f)));
  }
}

// Text as PLplot shows it: '#' starts its escape sequences, so it is doubled; the cairo driver
// drops strings of 500 bytes or more, so text is cut (at a UTF-8 character boundary) well before.
std::string pl_text(const std::string& s) {
  std::string t = s;
  if (t.size() > 200) {
    std::size_t n = 200;
    while (n > 0 && (static_cast<unsigned char>(t[n]) & 0xC0) == 0x80)
      --n;
    t = t.substr(0, n) + "…";
  }
  std::string o;
  for (char c : t)
    o += c == '#' ? std::string("##") : std::string(1, c);
  return o;
}

// Colours of cmap0: 0 background, 1 axes and text, 2.. the series (colour-blind-safe Okabe–Ito,
// cycled with dashes beyond six), then the grey of muted curves.
constexpr int kSeriesColours = 6;
constexpr int kMutedColour = 2 + kSeriesColours;
const int kPalette[3 + kSeriesColours][3] = {{255, 255, 255}, {0, 0, 0},      {0, 114, 178},
                                             {213, 94, 0},    {0, 158, 115},  {204, 121, 167},
                                             {230, 159, 0},   {86, 180, 233}, {150, 150, 150}};

// cmap0 slots 16..31 hold viridis at i/15 for series coloured by a parameter.
constexpr int kViridisSlot0 = 16;
constexpr int kViridisSlots = 16;
struct Rgb {
  int r, g, b;
};
Rgb viridis_rgb(double fraction);

// A stream with the house page: white background, black axes, the palette above.
struct Page {
  plstream pls;
  /// Draws into `file` with PLplot's driver of the format, or into `external` (extcairo).
  Page(Format f, const fs::path& file, PageSize size, cairo_t* external = nullptr) {
    if (external) {
      pls.sdev("extcairo");
    } else {
      pls.sdev(device_of(f).c_str());
      pls.sfnam(file.c_str());
    }
    pls.spage(0, 0, size.width, size.height, 0, 0);
    pls.scmap0n(kViridisSlot0 + kViridisSlots);
    for (int i = 0; i < 3 + kSeriesColours; ++i)
      pls.scol0(i, kPalette[i][0], kPalette[i][1], kPalette[i][2]);
    for (int i = 0; i < kViridisSlots; ++i) {
      const auto [r, g, b] = viridis_rgb(static_cast<double>(i) / (kViridisSlots - 1));
      pls.scol0(kViridisSlot0 + i, r, g, b);
    }
    pls.init();
    if (external) pls.cmd(PLESC_DEVINIT, external);
    pls.adv(0);
    pls.schr(0, 0.9);
  }
};

// cmap1: viridis (van der Walt & Smith, perceptually uniform, colour-blind-safe), sampled at k/32
// from matplotlib 3.6's table and interpolated linearly in RGB (within 2.7/255 of the full
// table). PLplot ships no viridis; the table is data, not code, so it is written out here.
constexpr int kViridisPoints = 33;
const PLFLT kViridisR[kViridisPoints] = {
    0.2670, 0.2770, 0.2823, 0.2829, 0.2788, 0.2706, 0.2590, 0.2450, 0.2297, 0.2143, 0.1994,
    0.1856, 0.1727, 0.1607, 0.1490, 0.1378, 0.1276, 0.1206, 0.1206, 0.1323, 0.1579, 0.1966,
    0.2461, 0.3041, 0.3692, 0.4401, 0.5160, 0.5958, 0.6785, 0.7624, 0.8456, 0.9261, 0.9932};
const PLFLT kViridisG[kViridisPoints] = {
    0.0049, 0.0503, 0.0950, 0.1359, 0.1755, 0.2141, 0.2515, 0.2877, 0.3224, 0.3556, 0.3876,
    0.4186, 0.4488, 0.4785, 0.5081, 0.5375, 0.5669, 0.5964, 0.6258, 0.6550, 0.6838, 0.7118,
    0.7389, 0.7647, 0.7889, 0.8111, 0.8312, 0.8487, 0.8637, 0.8764, 0.8873, 0.8973, 0.9062};
const PLFLT kViridisB[kViridisPoints] = {
    0.3294, 0.3757, 0.4173, 0.4534, 0.4834, 0.5071, 0.5247, 0.5373, 0.5457, 0.5512, 0.5546,
    0.5568, 0.5579, 0.5581, 0.5573, 0.5549, 0.5506, 0.5436, 0.5335, 0.5197, 0.5017, 0.4792,
    0.4520, 0.4199, 0.3829, 0.3410, 0.2943, 0.2433, 0.1895, 0.1371, 0.0997, 0.1041, 0.1439};

Rgb viridis_rgb(double fraction) {
  const double x = std::clamp(fraction, 0.0, 1.0) * (kViridisPoints - 1);
  const int i = std::min(kViridisPoints - 2, static_cast<int>(x));
  const double f = x - i;
  auto at = [&](const PLFLT* c) {
    return static_cast<int>(std::lround(255.0 * (c[i] * (1 - f) + c[i + 1] * f)));
  };
  return {at(kViridisR), at(kViridisG), at(kViridisB)};
}

// The colour bar's map (PLplot's cmap1, 256 levels along the table).
void viridis(plstream& pls) {
  PLFLT pos[kViridisPoints];
  for (int i = 0; i < kViridisPoints; ++i)
    pos[i] = i / static_cast<PLFLT>(kViridisPoints - 1);
  pls.scmap1n(256);
  pls.scmap1l(true, kViridisPoints, pos, kViridisR, kViridisG, kViridisB, nullptr);
}

// The same map for the image's pixels, t in [0, 1] → 0xFFRRGGBB (cairo's ARGB32, opaque).
std::uint32_t viridis_argb(double t) {
  const double u = std::clamp(t, 0.0, 1.0) * (kViridisPoints - 1);
  const int i = std::min(static_cast<int>(u), kViridisPoints - 2);
  const double w = u - i;
  auto ch = [&](const PLFLT* c) {
    return static_cast<std::uint32_t>(std::lround(255.0 * ((1 - w) * c[i] + w * c[i + 1])));
  };
  return 0xFF000000u | (ch(kViridisR) << 16) | (ch(kViridisG) << 8) | ch(kViridisB);
}

// A cairo surface of the figure's format that PLplot draws into (its extcairo device) beside
// our own image: PLplot's image fill draws every map pixel as a polygon (about 1 µs each), cairo
// paints the whole raster at once and the vector formats embed it as one image.
class CairoPage {
 public:
  CairoPage(Format f, const fs::path& file, PageSize size) : f_(f), file_(file) {
    switch (f) {
      case Format::png:
        surface_ = cairo_image_surface_create(CAIRO_FORMAT_RGB24, size.width, size.height);
        break;
      case Format::svg:
        surface_ = cairo_svg_surface_create(file.c_str(), size.width, size.height);
        break;
      case Format::pdf:
        surface_ = cairo_pdf_surface_create(file.c_str(), size.width, size.height);
        break;
    }
    cr_ = cairo_create(surface_);
    cairo_set_source_rgb(cr_, 1, 1, 1);
    cairo_paint(cr_);
  }
  ~CairoPage() {
    if (cr_) cairo_destroy(cr_);
    if (surface_) cairo_surface_destroy(surface_);
  }
  CairoPage(const CairoPage&) = delete;
  CairoPage& operator=(const CairoPage&) = delete;
  cairo_t* context() { return cr_; }
  void finish() {
    cairo_destroy(cr_);
    cr_ = nullptr;
    cairo_status_t st = CAIRO_STATUS_SUCCESS;
    if (f_ == Format::png) st = cairo_surface_write_to_png(surface_, file_.c_str());
    cairo_surface_finish(surface_);
    if (st == CAIRO_STATUS_SUCCESS) st = cairo_surface_status(surface_);
    if (st != CAIRO_STATUS_SUCCESS) {
      throw OutputError(fmt::format("{}: cairo: {}", file_.string(), cairo_status_to_string(st)));
    }
  }

 private:
  Format f_;
  fs::path file_;
  cairo_surface_t* surface_ = nullptr;
  cairo_t* cr_ = nullptr;
};

std::pair<double, double> padded(double lo, double hi, bool log) {
  if (!(hi > lo)) {
    const double d = lo == 0 ? 1.0 : std::abs(lo) * 0.1;
    return {lo - d, hi + d};
  }
  if (log) return {lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)};
  return {lo - 0.04 * (hi - lo), hi + 0.04 * (hi - lo)};
}

// PLplot ends the process when it cannot open its output file, so the file is created here
// first: a directory without write permission becomes an OutputError naming the figure.
void probe_writable(const fs::path& tmp, const fs::path& out) {
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) {
    throw OutputError(fmt::format("{}: cannot create: {}", out.string(), std::strerror(errno)));
  }
  std::fclose(f);
}

void check_drawn(const fs::path& tmp, const fs::path& out) {
  std::error_code ec;
  if (!fs::exists(tmp, ec) || fs::file_size(tmp, ec) == 0) {
    throw OutputError(fmt::format("{}: PLplot wrote no figure", out.string()));
  }
}

}  // namespace

const char* to_string(Format f) {
  switch (f) {
    case Format::png:
      return "png";
    case Format::svg:
      return "svg";
    case Format::pdf:
      return "pdf";
  }
  return "png";
}

Format format_from_string(const std::string& s) {
  if (s == "png") return Format::png;
  if (s == "svg") return Format::svg;
  if (s == "pdf") return Format::pdf;
  throw ConfigError(fmt::format("figure format '{}': expected png, svg or pdf", s));
}

Format format_from_path(const fs::path& p) {
  std::string e = p.extension().string();
  if (!e.empty()) e.erase(0, 1);
  if (e == "png" || e == "svg" || e == "pdf") return format_from_string(e);
  throw OutputError(fmt::format("{}: a figure's name ends in .png, .svg or .pdf", p.string()));
}

std::pair<double, double> map_colour_range(const LayerMap& map, const MapFigureOptions& options) {
  double lo = 0, hi = 1;
  if ((!options.z_min || !options.z_max) && valid_count(map) == 0) {
    throw AnalysisError(fmt::format("map {}: no valid pixel to draw", map.name));
  }
  if (!options.z_min || !options.z_max) {
    const auto p = percentiles_linear(map, {1.0, 99.0});
    lo = p.at(0).value_um;
    hi = p.at(1).value_um;
  }
  if (options.z_min) lo = *options.z_min;
  if (options.z_max) hi = *options.z_max;
  if (!(hi > lo)) hi = lo + 1.0;  // a flat map still gets a colour bar
  return {lo, hi};
}

MapLayout map_layout(const LayerMap& map) {
  return mm_layout(map.length_x_mm(), map.length_y_mm());
}

MapLayout mm_layout(double width_mm, double height_mm) {
  const double aspect = height_mm / width_mm;
  MapLayout l;
  l.box_width = aspect <= 1 ? 900.0 : std::max(900.0 / aspect, 4.0);
  l.box_height = aspect <= 1 ? std::max(900.0 * aspect, 4.0) : 900.0;
  // Margins: 90 left (y axis), 170 right (colour bar), 80 below (x axis), 90 above (title,
  // scale bar); at least 500 units of box width on the page so the title fits.
  l.page.width = static_cast<int>(std::lround(std::max(l.box_width, 500.0) + 260.0));
  l.page.height = static_cast<int>(std::lround(l.box_height + 170.0));
  return l;
}

double scale_bar_mm(double width_mm) {
  const double target = width_mm / 5.0;
  double p = std::pow(10.0, std::floor(std::log10(target)));
  double best = p;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p <= target * (1 + 1e-12)) best = m * p;
  return best;
}

std::string line_figure_csv(const LineFigure& fig) {
  bool band = false, err = false;
  for (const auto& s : fig.series) {
    band = band || !s.lower.empty();
    err = err || !s.error.empty();
  }
  std::string out;
  out += fmt::format("# figure: {}\n", fig.title);
  out += fmt::format("# x: {}\n# y: {}\n", fig.x_label, fig.y_label);
  for (const auto& n : fig.notes)
    out += "# " + n + "\n";
  std::vector<std::string> head = {"series", "x", "y"};
  if (band) head.insert(head.end(), {"lower", "upper"});
  if (err) head.emplace_back("error");
  out += join_csv(head);
  for (const auto& s : fig.series) {
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      std::vector<std::string> row = {s.label, format_number(s.x[i]), format_number(s.y[i])};
      if (band) {
        row.push_back(s.lower.empty() ? "" : format_number(s.lower[i]));
        row.push_back(s.upper.empty() ? "" : format_number(s.upper[i]));
      }
      if (err) row.push_back(s.error.empty() ? "" : format_number(s.error[i]));
      out += join_csv(row);
    }
  }
  return out;
}

std::string map_figure_csv(const LayerMap& map, const MapFigureOptions& options) {
  const auto [lo, hi] = map_colour_range(map, options);
  const double px_mm = map.pixel_size_um * 1e-3;
  std::string out;
  out += fmt::format("# figure: {}\n", options.title);
  out += fmt::format("# map: {} ({} x {} px, pixel {} um)\n", map.name, map.cols(), map.rows(),
                     format_number(map.pixel_size_um));
  out += fmt::format("# cells: {}; empty = invalid pixel\n", options.colour_label);
  out += fmt::format("# colour range: {} to {} um\n", format_number(lo), format_number(hi));
  out += "# first row: pixel centre x (mm); first column: pixel centre y (mm)\n";
  for (const auto& n : options.notes)
    out += "# " + n + "\n";
  out.reserve(out.size() + static_cast<std::size_t>(map.depth_um.size()) * 10);
  out += "y_mm\\x_mm";
  for (Eigen::Index c = 0; c < map.cols(); ++c) {
    out += ',';
    out += format_number((static_cast<double>(c) + 0.5) * px_mm);
  }
  out += "\n";
  for (Eigen::Index r = 0; r < map.rows(); ++r) {
    out += format_number((static_cast<double>(r) + 0.5) * px_mm);
    for (Eigen::Index c = 0; c < map.cols(); ++c) {
      out += ',';
      if (map.is_valid(r, c)) out += format_number(static_cast<double>(map.depth_um(r, c)));
    }
    out += "\n";
  }
  return out;
}

void render_line_figure(const LineFigure& fig, const fs::path& out, bool force) {
  const Format f = format_from_path(out);
  require_device(device_of(f), f, out);
  for (const auto& s : fig.series) {
    const std::size_t n = s.x.size();
    const bool band_ok = s.lower.empty() == s.upper.empty() &&
                         (s.lower.empty() || s.lower.size() == n) &&
                         (s.upper.empty() || s.upper.size() == n);
    if (s.y.size() != n || !band_ok || (!s.error.empty() && s.error.size() != n)) {
      throw std::invalid_argument(fmt::format(
          "figure '{}': series '{}' has {} x but {} y, {} lower, {} upper, {} error values",
          fig.title, s.label, n, s.y.size(), s.lower.size(), s.upper.size(), s.error.size()));
    }
  }
  auto tr_x = [&](double v) { return fig.log_x ? std::log10(v) : v; };
  auto tr_y = [&](double v) { return fig.log_y ? std::log10(v) : v; };
  auto ok_x = [&](double v) { return std::isfinite(v) && (!fig.log_x || v > 0); };
  auto ok_y = [&](double v) { return std::isfinite(v) && (!fig.log_y || v > 0); };

  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : fig.series) {
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!ok_x(s.x[i])) continue;
      auto take_y = [&](double v) {
        if (!ok_y(v)) return;
        y0 = std::min(y0, tr_y(v));
        y1 = std::max(y1, tr_y(v));
      };
      if (!ok_y(s.y[i])) continue;
      x0 = std::min(x0, tr_x(s.x[i]));
      x1 = std::max(x1, tr_x(s.x[i]));
      take_y(s.y[i]);
      if (!s.lower.empty()) take_y(s.lower[i]);
      if (!s.upper.empty()) take_y(s.upper[i]);
      if (!s.error.empty()) {
        take_y(s.y[i] - s.error[i]);
        take_y(s.y[i] + s.error[i]);
      }
    }
  }
  if (!(x1 >= x0) || !(y1 >= y0)) {
    throw AnalysisError(
        fmt::format("{}: figure '{}' has no point to plot", out.string(), fig.title));
  }
  // Plain variables, not structured bindings: the drawing lambda below captures them.
  const auto wx = padded(x0, x1, fig.log_x), wy = padded(y0, y1, fig.log_y);
  const double wx0 = wx.first, wx1 = wx.second;
  double wy0 = wy.first, wy1 = wy.second;
  if (fig.y_min) wy0 = tr_y(*fig.y_min);
  if (fig.y_max) wy1 = tr_y(*fig.y_max);

  const std::lock_guard<std::mutex> lock(g_plplot);
  write_atomically(out, force, [&](const fs::path& tmp) {
    probe_writable(tmp, out);
    {
      Page page(f, tmp, {1000, 640});
      plstream& pls = page.pls;
      pls.vpor(0.1, 0.72, 0.12, 0.9);
      pls.wind(wx0, wx1, wy0, wy1);
      pls.col0(1);
      pls.width(1.0);
      const std::string xo = fig.log_x ? "bcnstl" : "bcnst";
      const std::string yo = fig.log_y ? "bcnstvl" : "bcnstv";
      pls.box(xo.c_str(), 0, 0, yo.c_str(), 0, 0);
      pls.lab(pl_text(fig.x_label).c_str(), pl_text(fig.y_label).c_str(),
              pl_text(fig.title).c_str());

      std::vector<PLINT> opts, line_col, line_sty, box_col, box_pat;
      std::vector<PLFLT> line_w, box_scale, box_lw;
      std::vector<std::string> texts;  // owns the legend's strings until it is drawn
      texts.reserve(fig.series.size());
      std::vector<const char*> text;
      std::vector<PLINT> text_col, sym_col, sym_num;
      std::vector<PLFLT> sym_scale;
      std::vector<const char*> syms;
      for (std::size_t k = 0; k < fig.series.size(); ++k) {
        const Series& s = fig.series[k];
        const int colour =
            s.muted ? kMutedColour
            : s.colour_fraction
                ? kViridisSlot0 +
                      static_cast<int>(std::lround(std::clamp(*s.colour_fraction, 0.0, 1.0) *
                                                   (kViridisSlots - 1)))
                : 2 + static_cast<int>(k % kSeriesColours);
        const bool dashed = s.dashed || (!s.muted && !s.colour_fraction && k >= kSeriesColours);
        std::vector<PLFLT> xs, ys, lo, hi;
        for (std::size_t i = 0; i < s.x.size(); ++i) {
          if (!ok_x(s.x[i]) || !ok_y(s.y[i])) continue;
          xs.push_back(tr_x(s.x[i]));
          ys.push_back(tr_y(s.y[i]));
          if (!s.lower.empty()) {
            lo.push_back(ok_y(s.lower[i]) ? tr_y(s.lower[i]) : wy0);
            hi.push_back(ok_y(s.upper[i]) ? tr_y(s.upper[i]) : wy0);
          }
        }
        if (!lo.empty()) {
          std::vector<PLFLT> px(xs), py(hi);
          px.insert(px.end(), xs.rbegin(), xs.rend());
          py.insert(py.end(), lo.rbegin(), lo.rend());
          int rgb[3] = {0, 0, 0};
          pls.gcol0(colour, rgb[0], rgb[1], rgb[2]);
          pls.scol0a(15, rgb[0], rgb[1], rgb[2], 0.25);
          pls.col0(15);
          pls.fill(static_cast<PLINT>(px.size()), px.data(), py.data());
        }
        pls.col0(colour);
        pls.width(s.muted ? 1.0 : 2.0);
        pls.lsty(dashed ? 2 : 1);
        if (xs.size() > 1 && !s.points_only)
          pls.line(static_cast<PLINT>(xs.size()), xs.data(), ys.data());
        if (s.markers || s.points_only)
          pls.string(static_cast<PLINT>(xs.size()), xs.data(), ys.data(), "●");
        if (!s.error.empty()) {
          for (std::size_t i = 0; i < s.x.size(); ++i) {
            if (!ok_x(s.x[i]) || !ok_y(s.y[i]) || !std::isfinite(s.error[i])) continue;
            const double a = s.y[i] - s.error[i], b = s.y[i] + s.error[i];
            if (!ok_y(a) || !ok_y(b)) continue;
            pls.join(tr_x(s.x[i]), tr_y(a), tr_x(s.x[i]), tr_y(b));
          }
        }
        pls.lsty(1);
        if (s.muted) continue;
        opts.push_back((s.points_only ? 0 : PL_LEGEND_LINE) |
                       (s.markers || s.points_only ? PL_LEGEND_SYMBOL : 0));
        line_col.push_back(colour);
        line_sty.push_back(dashed ? 2 : 1);
        line_w.push_back(2.0);
        texts.push_back(pl_text(s.label));
        text.push_back(texts.back().c_str());
        text_col.push_back(1);
        box_col.push_back(colour);
        box_pat.push_back(0);
        box_scale.push_back(1.0);
        box_lw.push_back(1.0);
        sym_col.push_back(colour);
        sym_scale.push_back(1.0);
        sym_num.push_back(1);
        syms.push_back("●");
      }
      if (!opts.empty()) {
        PLFLT lw = 0, lh = 0;
        pls.col0(1);
        pls.legend(&lw, &lh, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
                   PL_POSITION_RIGHT | PL_POSITION_OUTSIDE | PL_POSITION_VIEWPORT, 0.03, 0.0, 0.08,
                   0, 1, 1, static_cast<PLINT>(opts.size()), 1, static_cast<PLINT>(opts.size()),
                   opts.data(), 0.6, 0.7, 1.8, 0.0, text_col.data(), text.data(), box_col.data(),
                   box_pat.data(), box_scale.data(), box_lw.data(), line_col.data(),
                   line_sty.data(), line_w.data(), sym_col.data(), sym_scale.data(), sym_num.data(),
                   syms.data());
      }
    }  // the stream ends here: PLplot writes and closes the file
    check_drawn(tmp, out);
  });
}

namespace {

/// What a figure in mm at true aspect shows around its content: the window, labels and the
/// colour bar's range.
struct MmFrame {
  double u0 = 0, u1 = 1, v0 = 0, v1 = 1;  ///< mm
  std::string title, subtitle, x_label, y_label, colour_label;
  double lo = 0, hi = 1;
};

/// Maps mm to cairo page units (y down) inside the layout's box.
struct PageTransform {
  MapLayout layout;
  double u0, v0, sx, sy;  ///< page units per mm
  double x(double u) const { return layout.box_left + (u - u0) * sx; }
  double y(double v) const { return layout.page.height - layout.box_bottom - (v - v0) * sy; }
};

/// Draws `frame` with `paint` filling its box (cairo, page units, clipped to the box): axes in
/// mm, title, scale bar above the box, colour bar at its right.
void draw_mm_figure(const MmFrame& frame, const MapLayout& layout, const fs::path& out, bool force,
                    const std::function<void(cairo_t*, const PageTransform&)>& paint) {
  const Format f = format_from_path(out);
  require_device("extcairo", f, out);
  const PageSize size = layout.page;
  const double w_mm = frame.u1 - frame.u0, h_mm = frame.v1 - frame.v0;
  const std::lock_guard<std::mutex> lock(g_plplot);
  write_atomically(out, force, [&](const fs::path& tmp) {
    probe_writable(tmp, out);
    CairoPage canvas(f, tmp, size);
    {
      Page page(f, tmp, size, canvas.context());
      plstream& pls = page.pls;
      viridis(pls);
      // Plot box in page fractions that keep one mm the same length on both axes.
      const double W = size.width, H = size.height;
      const double bx0 = layout.box_left / W, bx1 = (layout.box_left + layout.box_width) / W;
      const double by0 = layout.box_bottom / H, by1 = (layout.box_bottom + layout.box_height) / H;
      pls.vpor(bx0, bx1, by0, by1);
      pls.wind(frame.u0, frame.u1, frame.v0, frame.v1);
      {
        cairo_t* cr = canvas.context();
        cairo_save(cr);
        cairo_identity_matrix(cr);  // page units, y down: PLplot leaves its own transform set
        cairo_reset_clip(cr);
        cairo_rectangle(cr, layout.box_left, H - layout.box_bottom - layout.box_height,
                        layout.box_width, layout.box_height);
        cairo_clip(cr);
        const PageTransform tr{layout, frame.u0, frame.v0, layout.box_width / w_mm,
                               layout.box_height / h_mm};
        paint(cr, tr);
        cairo_restore(cr);
      }
      pls.col0(1);
      pls.width(1.0);
      pls.box("bcnst", 0, 0, "bcnstv", 0, 0);
      pls.lab(pl_text(frame.x_label).c_str(), pl_text(frame.y_label).c_str(), "");
      pls.mtex("t", frame.subtitle.empty() ? 3.2 : 4.4, 0.5, 0.5, pl_text(frame.title).c_str());
      if (!frame.subtitle.empty()) {
        pls.schr(0, 0.75);
        pls.mtex("t", 3.0, 0.5, 0.5, pl_text(frame.subtitle).c_str());
        pls.schr(0, 0.9);
      }

      // Scale bar: above the box at its left end, in a strip of its own with the figure's mm scale.
      const double bar = scale_bar_mm(w_mm);
      pls.vpor(bx0, bx1, by1 + 8.0 / H, by1 + 20.0 / H);
      pls.wind(0, w_mm, 0, 1);
      const PLFLT rx[4] = {0, bar, bar, 0};
      const PLFLT ry[4] = {0, 0, 1, 1};
      pls.col0(1);
      pls.fill(4, rx, ry);
      const std::string bar_text = fmt::format("{:g} mm", bar);
      pls.ptex(bar + 0.01 * w_mm, 0.5, 1, 0, 0.0, bar_text.c_str());
      pls.vpor(bx0, bx1, by0, by1);
      pls.wind(frame.u0, frame.u1, frame.v0, frame.v1);

      // Colour bar at the right of the box.
      pls.col0(1);
      PLFLT cw = 0, ch = 0;
      PLINT label_opts[1] = {PL_COLORBAR_LABEL_RIGHT};
      const std::string colour_label = pl_text(frame.colour_label);
      const char* labels[1] = {colour_label.c_str()};
      const char* axis_opts[1] = {"bcvtm"};
      PLFLT ticks[1] = {0.0};
      PLINT sub_ticks[1] = {0};
      PLINT n_values[1] = {2};
      PLFLT range[2] = {frame.lo, frame.hi};
      const PLFLT* values[1] = {range};
      pls.colorbar(&cw, &ch, PL_COLORBAR_GRADIENT,
                   PL_POSITION_RIGHT | PL_POSITION_VIEWPORT | PL_POSITION_OUTSIDE, 0.02, 0.0, 0.025,
                   1.0, 0, 1, 1, 0.0, 1.0, 0, 0.0, 1, label_opts, labels, 1, axis_opts, ticks,
                   sub_ticks, n_values, values);
    }  // the stream ends here, then the surface is written
    canvas.finish();
    check_drawn(tmp, out);
  });
}

void stroke_outlines(cairo_t* cr, const PageTransform& tr, const std::vector<Outline>& outlines) {
  cairo_set_line_width(cr, 1.5);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  for (const auto& o : outlines) {
    if (o.x_mm.empty() || o.x_mm.size() != o.y_mm.size()) continue;
    const auto& rgb = kOutlineColours[std::clamp(o.colour, 0, 3)];
    cairo_set_source_rgb(cr, rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0);
    if (o.x_mm.size() == 1) {
      const double h = 0.5 * o.mark_mm;
      cairo_rectangle(cr, tr.x(o.x_mm[0] - h), tr.y(o.y_mm[0] + h), 2 * h * tr.sx, 2 * h * tr.sy);
      cairo_stroke(cr);
      continue;
    }
    cairo_move_to(cr, tr.x(o.x_mm[0]), tr.y(o.y_mm[0]));
    for (std::size_t i = 1; i < o.x_mm.size(); ++i)
      cairo_line_to(cr, tr.x(o.x_mm[i]), tr.y(o.y_mm[i]));
    cairo_stroke(cr);
  }
}

}  // namespace

void render_map_figure(const LayerMap& map, const MapFigureOptions& options, const fs::path& out,
                       bool force) {
  format_from_path(out);
  const auto [lo, hi] = map_colour_range(map, options);
  const Eigen::Index nx = map.cols(), ny = map.rows();

  // The raster, top row first (y up in the figure): invalid pixels transparent, values outside
  // the colour range at its ends.
  const int stride = cairo_format_stride_for_width(CAIRO_FORMAT_ARGB32, static_cast<int>(nx));
  std::vector<unsigned char> raster(static_cast<std::size_t>(stride) *
                                    static_cast<std::size_t>(ny));
  for (Eigen::Index r = 0; r < ny; ++r) {
    auto* row = reinterpret_cast<std::uint32_t*>(raster.data() + (ny - 1 - r) * stride);
    for (Eigen::Index c = 0; c < nx; ++c) {
      const double v = map.is_valid(r, c) ? static_cast<double>(map.depth_um(r, c)) : kNan;
      row[c] = std::isfinite(v) ? viridis_argb((v - lo) / (hi - lo)) : 0u;
    }
  }
  MmFrame frame{0,
                map.length_x_mm(),
                0,
                map.length_y_mm(),
                options.title,
                options.subtitle,
                "x, spreading direction (mm)",
                "y (mm)",
                options.colour_label,
                lo,
                hi};
  draw_mm_figure(frame, map_layout(map), out, force, [&](cairo_t* cr, const PageTransform& tr) {
    // The image fills the box exactly, each map pixel a block of its own (nearest neighbour,
    // no smoothing across pixels).
    cairo_surface_t* img = cairo_image_surface_create_for_data(
        raster.data(), CAIRO_FORMAT_ARGB32, static_cast<int>(nx), static_cast<int>(ny), stride);
    cairo_save(cr);
    cairo_translate(cr, tr.layout.box_left,
                    tr.layout.page.height - tr.layout.box_bottom - tr.layout.box_height);
    cairo_scale(cr, tr.layout.box_width / static_cast<double>(nx),
                tr.layout.box_height / static_cast<double>(ny));
    cairo_set_source_surface(cr, img, 0, 0);
    cairo_pattern_set_filter(cairo_get_source(cr), CAIRO_FILTER_NEAREST);
    cairo_rectangle(cr, 0, 0, static_cast<double>(nx), static_cast<double>(ny));
    cairo_fill(cr);
    cairo_restore(cr);
    cairo_surface_destroy(img);
    stroke_outlines(cr, tr, options.outlines);
  });
}

std::string disc_figure_csv(const DiscFigure& fig) {
  std::string out = fmt::format("# figure: {}\n# window: {} .. {} mm by {} .. {} mm\n", fig.title,
                                format_number(fig.u0_mm), format_number(fig.u1_mm),
                                format_number(fig.v0_mm), format_number(fig.v1_mm));
  for (const auto& n : fig.notes)
    out += "# " + n + "\n";
  out += join_csv({fig.x_label, fig.y_label, "radius (mm)", fig.colour_label});
  for (std::size_t i = 0; i < fig.u_mm.size(); ++i) {
    out += join_csv({format_number(fig.u_mm[i]), format_number(fig.v_mm[i]),
                     format_number(fig.r_mm[i]), format_number(fig.value[i])});
  }
  return out;
}

void render_disc_figure(const DiscFigure& fig, const fs::path& out, bool force) {
  format_from_path(out);
  if (!(fig.u1_mm > fig.u0_mm && fig.v1_mm > fig.v0_mm)) {
    throw ConfigError(fmt::format("{}: empty window {} .. {} × {} .. {} mm", out.string(),
                                  fig.u0_mm, fig.u1_mm, fig.v0_mm, fig.v1_mm));
  }
  const double lo = fig.value_min, hi = fig.value_max > lo ? fig.value_max : lo + 1.0;
  MmFrame frame{fig.u0_mm,   fig.u1_mm,   fig.v0_mm,        fig.v1_mm, fig.title, fig.subtitle,
                fig.x_label, fig.y_label, fig.colour_label, lo,        hi};
  const MapLayout layout = mm_layout(fig.u1_mm - fig.u0_mm, fig.v1_mm - fig.v0_mm);
  draw_mm_figure(frame, layout, out, force, [&](cairo_t* cr, const PageTransform& tr) {
    for (std::size_t i = 0; i < fig.u_mm.size(); ++i) {
      const std::uint32_t c = viridis_argb((fig.value[i] - lo) / (hi - lo));
      cairo_set_source_rgb(cr, ((c >> 16) & 0xFF) / 255.0, ((c >> 8) & 0xFF) / 255.0,
                           (c & 0xFF) / 255.0);
      cairo_new_sub_path(cr);
      cairo_arc(cr, tr.x(fig.u_mm[i]), tr.y(fig.v_mm[i]), fig.r_mm[i] * tr.sx, 0,
                2 * std::numbers::pi);
      cairo_fill(cr);
    }
    cairo_set_source_rgb(cr, 0, 0, 0);
    cairo_set_line_width(cr, 1.5);
    if (fig.circle_mm) {
      const auto& [cu, cv, cr_mm] = *fig.circle_mm;
      cairo_new_sub_path(cr);
      cairo_arc(cr, tr.x(cu), tr.y(cv), cr_mm * tr.sx, 0, 2 * std::numbers::pi);
      cairo_stroke(cr);
    }
    if (fig.substrate_line) {
      cairo_move_to(cr, tr.x(fig.u0_mm), tr.y(0));
      cairo_line_to(cr, tr.x(fig.u1_mm), tr.y(0));
      cairo_stroke(cr);
    }
  });
}

}  // namespace layerscope::reports
