// Reports: figures (PLplot) and study manifests. References: closed forms (a sinusoid's variance
// A²/2, its PSD in one bin, a sample sd), matplotlib's viridis table (values at points between
// the colour map's control points, from `/usr/bin/python3 -c "from matplotlib import cm;
// print(cm.viridis(t))"`), and the layout the figure functions document.
#include <gtest/gtest.h>
#include <png.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "layerscope/error.hpp"
#include "layerscope/reports/figure.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/store.hpp"
#include "lib/test_util.hpp"

namespace layerscope {
namespace {

namespace fs = std::filesystem;
using namespace reports;

class Reports : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir_ = fs::temp_directory_path() / ("layerscope_reports_" + std::to_string(rd()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!std::getenv("LAYERSCOPE_KEEP_TEST_FILES")) fs::remove_all(dir_);
  }
  fs::path dir_;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

void write(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
}

struct Rgb {
  int r, g, b;
};
struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
  Rgb at(int x, int y) const {
    const std::size_t i = 3 * (static_cast<std::size_t>(y) * width + x);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

Image read_png(const fs::path& p) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, p.c_str())) throw std::runtime_error(img.message);
  img.format = PNG_FORMAT_RGB;
  Image out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.rgb.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, out.rgb.data(), 0, nullptr)) {
    throw std::runtime_error(img.message);
  }
  return out;
}

// CSV rows without the '#' header lines, split at commas (the test data have no quoted cells).
std::vector<std::vector<std::string>> csv_rows(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, ','))
      cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    rows.push_back(cells);
  }
  return rows;
}

TEST(ScaleBar, IsOneTwoOrFiveTimesAPowerOfTenUpToAFifthOfTheWidth) {
  EXPECT_DOUBLE_EQ(scale_bar_mm(12.4), 2.0);  // fifth 2.48
  EXPECT_DOUBLE_EQ(scale_bar_mm(7.0), 1.0);   // fifth 1.4
  EXPECT_DOUBLE_EQ(scale_bar_mm(30.0), 5.0);  // fifth 6
  EXPECT_DOUBLE_EQ(scale_bar_mm(100.0), 20.0);
  EXPECT_DOUBLE_EQ(scale_bar_mm(1.0), 0.2);
  EXPECT_DOUBLE_EQ(scale_bar_mm(0.5), 0.1);
}

TEST_F(Reports, MapFigureColoursPixelsByViridisWithXRightYUpAndBlankInvalidPixels) {
  // 100 × 20 px of 10 µm: five stripes along x at 5, 30, 55, 80, 95 µm on a 0–100 µm scale; the
  // upper quarter (high y) of the first stripe is invalid.
  LayerMap m = test::make_map(20, 100, 10.0);
  const double level[5] = {5, 30, 55, 80, 95};
  for (Eigen::Index r = 0; r < 20; ++r)
    for (Eigen::Index c = 0; c < 100; ++c)
      m.depth_um(r, c) = static_cast<float>(level[c / 20]);
  for (Eigen::Index r = 15; r < 20; ++r)
    for (Eigen::Index c = 0; c < 20; ++c)
      m.valid(r, c) = 0;
  MapFigureOptions o;
  o.title = "stripes";
  o.z_min = 0.0;
  o.z_max = 100.0;
  const fs::path png = dir_ / "m.png";
  render_map_figure(m, o, png, false);
  const Image img = read_png(png);
  const MapLayout layout = map_layout(m);
  ASSERT_EQ(img.width, layout.page.width);
  ASSERT_EQ(img.height, layout.page.height);
  // The box: 900 px along x, 900 × (L_y / L_x) = 180 px along y, its lower left corner at the
  // layout's place (the image's rows count from the top).
  ASSERT_DOUBLE_EQ(layout.box_width, 900.0);
  ASSERT_DOUBLE_EQ(layout.box_height, 180.0);
  const double box_bottom = layout.page.height - layout.box_bottom, box_h = 180;
  auto px = [&](double col) { return static_cast<int>(layout.box_left + col / 100.0 * 900.0); };
  auto py = [&](double row) { return static_cast<int>(box_bottom - row / 20.0 * box_h); };
  // matplotlib's viridis at 0.05, 0.30, 0.55, 0.80, 0.95 (×255).
  const double ref[5][3] = {{71.5, 18.7, 101.3},
                            {52.7, 94.8, 141.0},
                            {30.5, 155.8, 137.4},
                            {121.8, 209.5, 81.1},
                            {223.4, 227.2, 24.3}};
  for (int k = 0; k < 5; ++k) {
    const Rgb c = img.at(px(20.0 * k + 10.0), py(7.5));
    EXPECT_NEAR(c.r, ref[k][0], 4.0) << "stripe " << k;
    EXPECT_NEAR(c.g, ref[k][1], 4.0) << "stripe " << k;
    EXPECT_NEAR(c.b, ref[k][2], 4.0) << "stripe " << k;
  }
  const Rgb blank = img.at(px(10.0), py(17.5));  // invalid: the page's white shows
  EXPECT_EQ(blank.r, 255);
  EXPECT_EQ(blank.g, 255);
  EXPECT_EQ(blank.b, 255);
  // Pixel edges where the map puts them (9 px per map pixel here): 0.4 px either side of the
  // invalid block's lower edge (row 15) and of the first stripe's right edge (column 20).
  EXPECT_EQ(img.at(px(10.0), py(15.4)).g, 255);
  EXPECT_NEAR(img.at(px(10.0), py(14.6)).g, ref[0][1], 4.0);
  EXPECT_NEAR(img.at(px(19.6), py(7.5)).g, ref[0][1], 4.0);
  EXPECT_NEAR(img.at(px(20.4), py(7.5)).g, ref[1][1], 4.0);
  EXPECT_NEAR(img.at(px(99.6), py(19.6)).g, ref[4][1], 4.0);
  // Scale bar: 0.2 mm (a fifth of 1 mm) = 180 px, black, in the strip 8–20 px above the box.
  const int bar_y = static_cast<int>(box_bottom - box_h - 14);
  for (int x : {px(0.5), px(10.0), px(19.5)}) {
    const Rgb c = img.at(x, bar_y);
    EXPECT_LT(c.r + c.g + c.b, 60) << "scale bar at x = " << x;
  }
  const Rgb past = img.at(px(50.0), bar_y);
  EXPECT_EQ(past.r + past.g + past.b, 3 * 255) << "nothing drawn past the bar and its text";
}

TEST(MapLayout, KeepsTheMapsAspectRatioForLongAndTallMaps) {
  const auto strip = map_layout(test::make_map(10, 1000, 10.0));  // 10 × 0.1 mm
  EXPECT_DOUBLE_EQ(strip.box_width, 900.0);
  EXPECT_DOUBLE_EQ(strip.box_height, 9.0);
  const auto tall = map_layout(test::make_map(400, 100, 10.0));  // 1 × 4 mm
  EXPECT_DOUBLE_EQ(tall.box_height, 900.0);
  EXPECT_DOUBLE_EQ(tall.box_width, 225.0);
  EXPECT_GE(tall.page.width, 225 + 260);
  const auto thread = map_layout(test::make_map(1, 4000, 10.0));  // 40 × 0.01 mm: 4 px at least
  EXPECT_DOUBLE_EQ(thread.box_height, 4.0);
}

TEST_F(Reports, MapFigureCsvHoldsThePlottedValuesAndPixelCentres) {
  LayerMap m = test::make_map(3, 4, 15.5);
  for (Eigen::Index r = 0; r < 3; ++r)
    for (Eigen::Index c = 0; c < 4; ++c)
      m.depth_um(r, c) = static_cast<float>(10 * r + c + 0.25);
  m.valid(1, 2) = 0;
  const auto rows = csv_rows(map_figure_csv(m, {}));
  ASSERT_EQ(rows.size(), 4U);
  ASSERT_EQ(rows[0].size(), 5U);
  EXPECT_EQ(rows[0][0], "y_mm\\x_mm");
  EXPECT_DOUBLE_EQ(std::stod(rows[0][1]), 0.00775);
  EXPECT_DOUBLE_EQ(std::stod(rows[0][4]), 3.5 * 0.0155);
  EXPECT_DOUBLE_EQ(std::stod(rows[2][0]), 1.5 * 0.0155);
  EXPECT_DOUBLE_EQ(std::stod(rows[3][4]), 23.25);
  EXPECT_EQ(rows[2][3], "");  // invalid pixel (row 1, column 2)
  EXPECT_DOUBLE_EQ(std::stod(rows[2][4]), 13.25);
}

TEST_F(Reports, LineFigureCsvHoldsEverySeriesBandAndErrorBar) {
  LineFigure f;
  f.title = "t";
  f.x_label = "x (mm)";
  f.y_label = "y (µm)";
  Series a;
  a.label = "band";
  a.x = {0, 1, 2};
  a.y = {0.5, 0.6, 0.7};
  a.lower = {0.4, 0.5, 0.6};
  a.upper = {0.6, 0.7, 0.8};
  Series b;
  b.label = "points";
  b.x = {1, 2};
  b.y = {3, 4};
  b.error = {0.1, 0.2};
  f.series = {a, b};
  const std::string csv = line_figure_csv(f);
  EXPECT_NE(csv.find("# x: x (mm)"), std::string::npos);
  EXPECT_NE(csv.find("# y: y (µm)"), std::string::npos);
  const auto rows = csv_rows(csv);
  ASSERT_EQ(rows.size(), 6U);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"series", "x", "y", "lower", "upper", "error"}));
  EXPECT_EQ(rows[2], (std::vector<std::string>{"band", "1", "0.6", "0.5", "0.7", ""}));
  EXPECT_EQ(rows[5], (std::vector<std::string>{"points", "2", "4", "", "", "0.2"}));
  // The figure itself in every format: well-formed files, refused when present without force.
  for (const char* ext : {"png", "svg", "pdf"}) {
    const fs::path p = dir_ / (std::string("f.") + ext);
    render_line_figure(f, p, false);
    const std::string s = slurp(p);
    if (std::string(ext) == "png") {
      EXPECT_EQ(s.substr(1, 3), "PNG");
    } else if (std::string(ext) == "svg") {
      EXPECT_NE(s.find("<svg"), std::string::npos);
    } else {
      EXPECT_EQ(s.substr(0, 5), "%PDF-");
      EXPECT_NE(s.rfind("%%EOF"), std::string::npos);
    }
    EXPECT_THROW(render_line_figure(f, p, false), OutputError);
    EXPECT_NO_THROW(render_line_figure(f, p, true));
  }
  EXPECT_THROW(render_line_figure(f, dir_ / "f.jpg", false), OutputError);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 3)
      << "no temporary file left behind";
}

// A study of three sinusoid layers (A = 4 µm along x, 8 periods: variance A²/2 = 8 µm², all of
// it in one radial bin, in the spreading wedge, none across it) at means 40, 44 (p = 1) and 60 µm
// (p = 2).
class Study : public Reports {
 protected:
  void SetUp() override {
    Reports::SetUp();
    std::vector<LayerMap> maps;
    for (double mean : {40.0, 44.0, 60.0}) {
      LayerMap m = test::plane_wave(32, 128, 8, 0, 4.0, mean, 10.0);
      m.name = "mean" + std::to_string(static_cast<int>(mean));
      maps.push_back(m);
    }
    write_layers_h5(dir_ / "waves.h5", maps, false);
    LayerMap small = test::plane_wave(8, 32, 2, 0, 4.0, 50.0, 10.0);
    small.name = "small";
    write_layers_h5(dir_ / "small.h5", {small}, false);
  }
  fs::path manifest(const std::string& body) {
    const fs::path p = dir_ / "study.toml";
    write(p, body);
    return p;
  }
  static constexpr const char* kLayers = R"(
[[layers]]
file = "waves.h5"
layer = "mean40"
group = "g"
params = { p = 1 }

[[layers]]
file = "waves.h5"
layer = "mean44"
group = "g"
params = { p = 1 }

[[layers]]
file = "waves.h5"
layer = "mean60"
group = "g"
params = { p = 2 }
)";
};

TEST_F(Study, SweepMeansErrorBarsAndSpectraFollowTheClosedForms) {
  const auto m = load_study_manifest(manifest(std::string("[study]\ntitle = \"waves\"\n"
                                                          "map_range_um = [0, 100]\n"
                                                          "formats = [\"png\"]\n") +
                                              kLayers +
                                              "\n[sweep]\nparameter = \"p\"\n"
                                              "metrics = [\"mean_um\", \"variance_um2\"]\n"));
  const fs::path out = dir_ / "report";
  const auto r = run_study(m, out, false, {{"version", "test"}}, "test");
  EXPECT_EQ(r.layers, 3U);
  for (const char* f :
       {"index.html", "provenance.json", "summary.csv", "spectra.csv", "cdf_g.csv", "cdf_g.png",
        "map_mean40.png", "psd_mean60.png", "sweep_mean_um.png", "sweep_variance_um2.csv"}) {
    EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
  }
  EXPECT_NE(slurp(out / "map_mean40.csv").find("# colour range: 0 to 100 um"), std::string::npos);
  const auto mean = csv_rows(slurp(out / "sweep_mean_um.csv"));
  ASSERT_EQ(mean.size(), 3U);
  EXPECT_NEAR(std::stod(mean[1][2]), 42.0, 1e-5);
  EXPECT_NEAR(std::stod(mean[1][3]), std::sqrt(8.0), 1e-5);  // sd of 40 and 44 (J − 1)
  EXPECT_NEAR(std::stod(mean[2][2]), 60.0, 1e-5);
  EXPECT_EQ(std::stod(mean[2][3]), 0.0);
  const auto var = csv_rows(slurp(out / "sweep_variance_um2.csv"));
  for (std::size_t i = 1; i < var.size(); ++i)
    EXPECT_NEAR(std::stod(var[i][2]), 8.0, 8e-5);

  // Spectra: the whole variance in the radial bins and the spreading wedge (Parseval), none in
  // the transverse wedge, and in one bin only.
  const auto sp = csv_rows(slurp(out / "spectra.csv"));
  ASSERT_GT(sp.size(), 1U);
  std::size_t col_var = 0, col_layer = 0, col_region = 0;
  for (std::size_t k = 0; k < sp[0].size(); ++k) {
    if (sp[0][k] == "variance_um2") col_var = k;
    if (sp[0][k] == "layer") col_layer = k;
    if (sp[0][k] == "region") col_region = k;
  }
  for (const char* layer : {"mean40", "mean60"}) {
    double radial = 0, spreading = 0, transverse = 0, radial_max = 0;
    for (std::size_t i = 1; i < sp.size(); ++i) {
      if (sp[i][col_layer] != layer || sp[i][col_var] == "nan") continue;
      const double v = std::stod(sp[i][col_var]);
      if (sp[i][col_region] == "radial") radial += v, radial_max = std::max(radial_max, v);
      if (sp[i][col_region] == "spreading_wedge") spreading += v;
      if (sp[i][col_region] == "transverse_wedge") transverse += v;
    }
    EXPECT_NEAR(radial, 8.0, 8e-5) << layer;
    EXPECT_NEAR(radial_max, 8.0, 8e-5) << layer;
    EXPECT_NEAR(spreading, 8.0, 8e-5) << layer;
    EXPECT_NEAR(transverse, 0.0, 1e-6) << layer;
  }

  // Resolved bands of a 128 × 32 px map of 10 µm pixels: 1 / 1.28 mm along x (spreading),
  // 1 / 0.32 mm across, Nyquist 1 / (2 · 10 µm) = 50 / mm.
  const auto bands = csv_rows(slurp(out / "psd_bands.csv"));
  ASSERT_EQ(bands.size(), 4U);
  EXPECT_EQ(bands[0][6], "spreading_f_lo_per_mm");
  EXPECT_EQ(bands[1][0], "mean40");
  EXPECT_NEAR(std::stod(bands[1][4]), 1.28, 1e-9);
  EXPECT_NEAR(std::stod(bands[1][5]), 0.32, 1e-9);
  EXPECT_NEAR(std::stod(bands[1][6]), 1 / 1.28, 1e-6);
  EXPECT_NEAR(std::stod(bands[1][7]), 1 / 0.32, 1e-6);
  EXPECT_NEAR(std::stod(bands[1][8]), 50.0, 1e-9);

  // CDF band: mean ± 3 sample sd of the three layers' CDFs at each depth, clipped to [0, 1].
  const auto cdf = csv_rows(slurp(out / "cdf_g.csv"));
  std::map<std::string, std::vector<std::vector<double>>> by;  // series → rows of y, lo, hi
  for (std::size_t i = 1; i < cdf.size(); ++i) {
    by[cdf[i][0]].push_back({std::stod(cdf[i][2]), cdf[i][3].empty() ? 0 : std::stod(cdf[i][3]),
                             cdf[i][4].empty() ? 0 : std::stod(cdf[i][4])});
  }
  ASSERT_EQ(by.size(), 4U);
  const auto& band = by.at("mean ± 3σ");
  for (std::size_t t = 0; t < band.size(); ++t) {
    const double a = by.at("mean40")[t][0], b = by.at("mean44")[t][0], c = by.at("mean60")[t][0];
    const double mu = (a + b + c) / 3;
    const double sd =
        std::sqrt(((a - mu) * (a - mu) + (b - mu) * (b - mu) + (c - mu) * (c - mu)) / 2);
    EXPECT_NEAR(band[t][0], mu, 1e-12);
    EXPECT_NEAR(band[t][1], std::clamp(mu - 3 * sd, 0.0, 1.0), 1e-12);
    EXPECT_NEAR(band[t][2], std::clamp(mu + 3 * sd, 0.0, 1.0), 1e-12);
  }

  // The directory is refused the second time, and replaced with force.
  EXPECT_THROW(run_study(m, out, false, {}, "test"), OutputError);
  write(out / "mine.txt", "keep");
  EXPECT_THROW(run_study(m, out, false, {}, "test"), OutputError);
  EXPECT_TRUE(fs::exists(out / "mine.txt"));
  EXPECT_NO_THROW(run_study(m, dir_ / "report/", true, {}, "test"));  // a trailing slash too
  EXPECT_FALSE(fs::exists(out / "mine.txt")) << "the old directory is replaced whole";
  EXPECT_TRUE(fs::is_regular_file(out / "index.html"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 4)
      << "two map files, the manifest, the report: nothing moved aside is left";
}

TEST_F(Study, WashboardLineNeedsTheSpeedsAndTheTableAPackingFractionUpToOne) {
  // 50 mm/s and 250 rpm: f0 = (250 / 60) / 50 = 1/12 per mm. With a nominal thickness of 10 µm
  // the 40 µm layer's packing fraction is 4, so it gets the line but no washboard row.
  LayerMap m = test::plane_wave(32, 128, 8, 0, 4.0, 40.0, 10.0);
  m.name = "fast";
  m.info.traverse_mm_s = 50.0;
  m.info.roller_rpm = 250.0;
  m.info.runout_um = 15.0;
  m.info.nominal_thickness_um = 10.0;
  write_layers_h5(dir_ / "fast.h5", {m}, false);
  const auto r = run_study(load_study_manifest(manifest("[study]\nformats = [\"svg\"]\n"
                                                        "[[layers]]\nfile = \"fast.h5\"\n")),
                           dir_ / "report", false, {}, "test");
  EXPECT_FALSE(fs::exists(dir_ / "report" / "washboard.csv"));
  const auto rows = csv_rows(slurp(dir_ / "report" / "psd_fast.csv"));
  std::vector<double> x;
  for (const auto& row : rows)
    if (row[0] == "washboard f₀") x.push_back(std::stod(row[1]));
  ASSERT_EQ(x.size(), 2U);
  EXPECT_NEAR(x[0], 1.0 / 12.0, 1e-15);
  EXPECT_NEAR(x[1], 1.0 / 12.0, 1e-15);
}

TEST_F(Study, BadManifestsAreRefusedNamingTheKeyAndLineWithNothingWritten) {
  auto message = [&](const std::string& body) {
    try {
      const auto m = load_study_manifest(manifest(body));
      run_study(m, dir_ / "report", false, {}, "test");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  auto has = [](const std::string& s, const std::string& part) {
    return s.find(part) != std::string::npos;
  };
  std::string e = message(std::string("[study]\ncolour = \"red\"\n") + kLayers);
  EXPECT_TRUE(has(e, "unknown key 'study.colour' (line 2)")) << e;
  e = message("[study]\n\n[[layers]]\nfile = \"nowhere.h5\"\n");
  EXPECT_TRUE(has(e, "layers[0].file' (line 4)") && has(e, "nowhere.h5")) << e;
  e = message(std::string("[study]\nformats = [\"png\", \"jpg\"]\n") + kLayers);
  EXPECT_TRUE(has(e, "study.formats' (line 2)") && has(e, "'jpg'")) << e;
  e = message(std::string(kLayers) + "\n[sweep]\nparameter = \"q\"\n");
  EXPECT_TRUE(has(e, "layers[0]") && has(e, "params.q")) << e;
  e = message(std::string(kLayers) + "\n[sweep]\nparameter = \"p\"\nmetrics = [\"height\"]\n");
  EXPECT_TRUE(has(e, "sweep.metrics") && has(e, "'height'")) << e;
  e = message(
      "[[layers]]\nfile = \"waves.h5\"\nlayer = \"mean40\"\nlabel = \"a b\"\n"
      "[[layers]]\nfile = \"waves.h5\"\nlayer = \"mean44\"\nlabel = \"a_b\"\n");
  EXPECT_TRUE(has(e, "same file names")) << e;
  e = message("[[layers]]\nfile = \"waves.h5\"\nlayer = \"mean41\"\n");
  EXPECT_TRUE(has(e, "layers[0] (line 1)") && has(e, "mean41")) << e;
  e = message(std::string("[study]\nformats = [\"png\", \"png\"]\n") + kLayers);
  EXPECT_TRUE(has(e, "study.formats' (line 2)") && has(e, "twice")) << e;
  e = message(std::string(kLayers) +
              "\n[sweep]\nparameter = \"p\"\nmetrics = [\"packing_fraction\"]\n");
  EXPECT_TRUE(has(e, "layers[0] (line 2)") && has(e, "no nominal thickness")) << e;
  e = message(std::string(kLayers) + "\n[[layers]]\nfile = \"small.h5\"\ngroup = \"g\"\n");
  EXPECT_TRUE(has(e, "layers[3] (line 20)") && has(e, "group 'g'") && has(e, "32 × 8 px")) << e;
  e = message(
      "[[layers]]\nfile = \"small.h5\"\ngroup = \"a b\"\nlabel = \"one\"\n"
      "[[layers]]\nfile = \"small.h5\"\ngroup = \"a_b\"\nlabel = \"two\"\n");
  EXPECT_TRUE(has(e, "same file names")) << e;
  e = message(std::string("[study]\nmap_range_um = [5, 1]\n") + kLayers);
  EXPECT_TRUE(has(e, "study.map_range_um' (line 2)")) << e;
  e = message("[study]\ntitle = \"x\"\n");
  EXPECT_TRUE(has(e, "no [[layers]]")) << e;
  EXPECT_FALSE(fs::exists(dir_ / "report"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator{}), 3)
      << "only the two map files and the manifest: no temporary directory left behind";
}

}  // namespace
}  // namespace layerscope
