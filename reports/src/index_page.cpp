#include "index_page.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <map>
#include <set>

#include "layerscope/reports/format.hpp"

namespace layerscope::reports {
namespace {

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

struct Section {
  const char* id;
  const char* title;
  const char* prefix;  ///< figure stems starting with it
};
constexpr Section kSections[] = {{"maps", "Maps", "map_"},
                                 {"maps", "Maps", "unc_"},
                                 {"cdf", "CDF", "cdf_"},
                                 {"psd", "PSD", "psd_"},
                                 {"sweeps", "Sweeps", "sweep_"},
                                 {"comparison", "Comparison", "compare_"},
                                 {"defects", "Defects", "defects_"},
                                 {"renders", "Particles", "render_"}};

const Section* section_of(const std::string& stem) {
  for (const auto& s : kSections)
    if (stem.rfind(s.prefix, 0) == 0) return &s;
  return nullptr;
}

constexpr const char* kStyle = R"(
body{font-family:sans-serif;margin:0;color:#222}
nav{position:sticky;top:0;background:#f4f4f4;border-bottom:1px solid #ccc;padding:6px 12px;z-index:2}
nav a{margin-right:14px;text-decoration:none;color:#0072b2;font-weight:bold}
main{padding:0 16px 40px}
h2{border-bottom:1px solid #ddd;padding-top:8px}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(320px,1fr));gap:14px}
figure{margin:0;border:1px solid #ddd;padding:6px;background:#fff}
figure img{width:100%;cursor:zoom-in;display:block}
figcaption{font-size:12px;word-break:break-all}
figcaption a{margin-right:6px}
.readout{font-family:monospace;font-size:12px;min-height:1.3em;color:#333}
table.layers{border-collapse:collapse;font-size:13px}
table.layers th,table.layers td{border:1px solid #ccc;padding:3px 6px;text-align:right}
table.layers th{cursor:pointer;background:#eee}
table.layers td:first-child,table.layers td:nth-child(2){text-align:left}
#overlay{display:none;position:fixed;inset:0;background:rgba(0,0,0,.8);z-index:5;cursor:zoom-out}
#overlay img{max-width:96vw;max-height:94vh;display:block;margin:2vh auto;background:#fff}
)";

constexpr const char* kScript = R"(
window.LS_ERRORS = [];
window.addEventListener('error', e => LS_ERRORS.push(String(e.message || e)));
function lsSort(th) {
  const table = th.closest('table'), col = Array.from(th.parentNode.children).indexOf(th);
  const rows = Array.from(table.tBodies[0].rows);
  const asc = th.dataset.dir !== 'asc';
  const key = r => { const t = r.cells[col].textContent.trim(), v = parseFloat(t);
                     return isNaN(v) ? t : v; };
  rows.sort((a, b) => { const x = key(a), y = key(b);
                        const c = (typeof x === 'number' && typeof y === 'number') ? x - y
                                  : String(x).localeCompare(String(y));
                        return asc ? c : -c; });
  rows.forEach(r => table.tBodies[0].appendChild(r));
  table.querySelectorAll('th').forEach(h => delete h.dataset.dir);
  th.dataset.dir = asc ? 'asc' : 'desc';
}
function lsOpen(img) {
  const o = document.getElementById('overlay');
  o.querySelector('img').src = img.src;
  o.style.display = 'block';
}
/* Map readout: page units of the figure from the cursor, the plot box, the pixel under it. */
function lsPixel(img, ev) {
  const m = (window.LS_MAPS || {})[img.dataset.map];
  if (!m) return null;
  const r = img.getBoundingClientRect();
  const px = (ev.clientX - r.left) / r.width * m.page[0];
  const pyUp = m.page[1] - (ev.clientY - r.top) / r.height * m.page[1];
  const fx = (px - m.box[0]) / m.box[2], fy = (pyUp - m.box[1]) / m.box[3];
  if (fx < 0 || fx >= 1 || fy < 0 || fy >= 1) return null;
  const col = Math.floor(fx * m.cols), row = Math.floor(fy * m.rows);
  return {m, row, col, x_mm: (col + 0.5) * m.pixel_um / 1000, y_mm: (row + 0.5) * m.pixel_um / 1000,
          value: m.data[row * m.cols + col]};
}
function lsReadout(img, ev) {
  const p = lsPixel(img, ev), out = img.parentNode.querySelector('.readout');
  if (!out) return;
  out.textContent = p ? `x = ${p.x_mm.toFixed(4)} mm, y = ${p.y_mm.toFixed(4)} mm, ` +
      `${p.m.quantity} = ${p.value === null ? 'invalid' : p.value.toPrecision(6) + ' ' + p.m.unit}` +
      ` (row ${p.row}, column ${p.col})` : '';
}
/* index.html#selftest: checks, as a headless browser's --dump-dom shows them. */
function lsSelfTest() {
  const res = {errors: LS_ERRORS.slice()};
  const imgs = Array.from(document.images).filter(i => i.closest('figure'));
  res.images = imgs.length;
  res.images_loaded = imgs.filter(i => i.complete && i.naturalWidth > 0).length;
  const th = document.querySelector('table.layers th[data-key="mean_um"]');
  if (th) {
    lsSort(th);
    const col = Array.from(th.parentNode.children).indexOf(th);
    const v = Array.from(th.closest('table').tBodies[0].rows).map(r => parseFloat(r.cells[col].textContent));
    res.sorted = v.every((x, i) => i === 0 || v[i - 1] <= x);
    res.sorted_values = v;
  }
  const img = document.querySelector('img[data-map]');
  if (img && window.LS_MAPS && LS_MAPS[img.dataset.map]) {
    const m = LS_MAPS[img.dataset.map], row = Math.floor(m.rows / 2), col = Math.floor(m.cols / 3);
    img.style.width = (2 * img.naturalWidth) + 'px';  /* events land on whole CSS pixels */
    const r = img.getBoundingClientRect();
    const px = m.box[0] + (col + 0.5) / m.cols * m.box[2];
    const py = m.page[1] - (m.box[1] + (row + 0.5) / m.rows * m.box[3]);
    const ev = new MouseEvent('mousemove', {clientX: r.left + px / m.page[0] * r.width,
                                            clientY: r.top + py / m.page[1] * r.height});
    img.dispatchEvent(ev);
    res.readout = {map: img.dataset.map, row, col, text: img.parentNode.querySelector('.readout').textContent};
  }
  document.getElementById('selftest').textContent = JSON.stringify(res);
}
window.addEventListener('load', () => {
  document.querySelectorAll('img[data-map]').forEach(i =>
      i.addEventListener('mousemove', ev => lsReadout(i, ev)));
  if (location.hash === '#selftest') lsSelfTest();
});
)";

std::string layers_html(const IndexPage& p) {
  std::string h =
      "<section id=\"layers\"><h2>Layers</h2>\n<p>Click a column to sort.</p>\n"
      "<table class=\"layers\"><thead><tr>";
  const std::pair<const char*, const char*> cols[] = {{"label", "label"},
                                                      {"group", "group"},
                                                      {"size", "size (px)"},
                                                      {"mean_um", "mean (µm)"},
                                                      {"variance_um2", "variance (µm²)"},
                                                      {"skewness", "skewness"},
                                                      {"coverage", "coverage"},
                                                      {"packing", "packing fraction"}};
  for (const auto& [k, t] : cols)
    h += fmt::format("<th data-key=\"{}\" onclick=\"lsSort(this)\">{}</th>", k, t);
  h += "</tr></thead><tbody>\n";
  for (const auto& l : p.layers) {
    h += fmt::format(
        "<tr><td>{}</td><td>{}</td><td>{} × {}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>"
        "<td>{}</td></tr>\n",
        esc(l.label), esc(l.group), l.cols, l.rows, format_significant(l.mean_um, 5),
        format_significant(l.variance_um2, 5), format_significant(l.skewness, 4),
        format_significant(l.coverage, 4), format_significant(l.packing_fraction, 4));
  }
  return h + "</tbody></table></section>\n";
}

std::string figure_html(const IndexPage& p, std::size_t first, bool readout) {
  const std::string stem = std::filesystem::path(p.figures[first]).stem().string();
  std::string shown;
  for (std::size_t k = 0; k < p.formats; ++k) {
    const auto ext = std::filesystem::path(p.figures[first + k]).extension();
    if (shown.empty() && (ext == ".png" || ext == ".svg")) shown = p.figures[first + k];
  }
  std::string h = "<figure>";
  if (!shown.empty())
    h += fmt::format("<img src=\"{}\" alt=\"{}\" onclick=\"lsOpen(this)\"{}>", esc(shown),
                     esc(stem), readout ? fmt::format(" data-map=\"{}\"", esc(stem)) : "");
  if (readout) h += "<div class=\"readout\"></div>";
  h += "<figcaption>" + esc(stem) + ": ";
  for (std::size_t k = 0; k < p.formats; ++k)
    h += fmt::format(
        "<a href=\"{0}\">{1}</a>", esc(p.figures[first + k]),
        esc(std::filesystem::path(p.figures[first + k]).extension().string().substr(1)));
  h += fmt::format("<a href=\"{}.csv\">csv</a></figcaption></figure>\n", esc(stem));
  return h;
}

}  // namespace

std::string map_data_js(const std::string& stem, const LayerMap& map, const std::string& quantity) {
  const MapLayout l = map_layout(map);
  std::string s = fmt::format(
      "window.LS_MAPS = window.LS_MAPS || {{}};\nLS_MAPS[{}] = {{rows: {}, cols: {}, pixel_um: {}, "
      "page: [{}, {}], box: [{}, {}, {}, {}], unit: \"µm\", quantity: {}, data: [",
      ordered_json(stem).dump(), map.rows(), map.cols(), format_number(map.pixel_size_um),
      l.page.width, l.page.height, format_number(l.box_left), format_number(l.box_bottom),
      format_number(l.box_width), format_number(l.box_height), ordered_json(quantity).dump());
  for (Eigen::Index r = 0; r < map.rows(); ++r)
    for (Eigen::Index c = 0; c < map.cols(); ++c) {
      if (r || c) s += ',';
      const float v = map.depth_um(r, c);
      s += map.is_valid(r, c) && std::isfinite(v) ? fmt::format("{}", v) : "null";
    }
  return s + "]};\n";
}

std::string index_html(const IndexPage& p) {
  // Figures by section, in the order written; the CSV of each figure goes with it.
  std::map<std::string, std::vector<std::size_t>> by_section;
  std::vector<std::string> order;
  std::set<std::string> figure_csvs;
  for (std::size_t i = 0; i < p.figures.size(); i += p.formats) {
    const std::string stem = std::filesystem::path(p.figures[i]).stem().string();
    const Section* s = section_of(stem);
    const std::string id = s ? s->id : "other";
    if (!by_section.count(id)) order.push_back(id);
    by_section[id].push_back(i);
    figure_csvs.insert(stem + ".csv");
  }
  std::map<std::string, std::string> titles = {{"other", "Other figures"}};
  for (const auto& s : kSections)
    titles[s.id] = s.title;
  const std::set<std::string> readouts(p.readouts.begin(), p.readouts.end());
  const bool washboard =
      std::find(p.tables.begin(), p.tables.end(), "washboard.csv") != p.tables.end();

  std::string h = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" +
                  esc(p.title) + "</title>\n<style>" + kStyle + "</style>\n";
  for (const auto& stem : p.readouts)
    h += fmt::format("<script src=\"{}.data.js\"></script>\n", esc(stem));
  h += std::string("<script>") + kScript +
       "</script>\n</head>\n<body>\n<nav><a href=\"#layers\">Layers</a>";
  for (const auto& id : order)
    h += fmt::format("<a href=\"#{}\">{}</a>", id, titles[id]);
  if (washboard) h += "<a href=\"#washboard\">Washboard</a>";
  h += "<a href=\"#tables\">Tables</a></nav>\n<main>\n<h1>" + esc(p.title) + "</h1>\n";
  h += fmt::format(
      "<p>layerscope {} ({}); manifest <code>{}</code>; provenance: <a "
      "href=\"provenance.json\">provenance.json</a></p>\n",
      esc(p.version), esc(p.git_revision), esc(p.manifest));
  h += layers_html(p);
  for (const auto& id : order) {
    h += fmt::format("<section id=\"{}\"><h2>{}</h2>\n<div class=\"grid\">\n", id, titles[id]);
    for (std::size_t i : by_section[id]) {
      const std::string stem = std::filesystem::path(p.figures[i]).stem().string();
      h += figure_html(p, i, readouts.count(stem) > 0);
    }
    h += "</div></section>\n";
  }
  if (washboard)
    h += "<section id=\"washboard\"><h2>Washboard</h2>\n<p>Predicted against detected washboard "
         "of every layer that states its speeds and runout: <a href=\"washboard.csv\">"
         "washboard.csv</a>.</p></section>\n";
  h += "<section id=\"tables\"><h2>Tables</h2>\n<ul>\n";
  for (const auto& t : p.tables)
    if (!figure_csvs.count(t)) h += fmt::format("<li><a href=\"{0}\">{0}</a></li>\n", esc(t));
  h += "</ul><p>Each figure's CSV is linked beside it.</p></section>\n";
  h += "<pre id=\"selftest\"></pre>\n</main>\n<div id=\"overlay\" "
       "onclick=\"this.style.display='none'\">"
       "<img alt=\"figure\"></div>\n</body></html>\n";
  return h;
}

}  // namespace layerscope::reports
