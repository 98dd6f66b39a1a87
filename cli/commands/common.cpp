#include "commands/common.hpp"

#include <fmt/format.h>

#include <cmath>
#include <iostream>
#include <limits>

#include "layerscope/error.hpp"
#include "layerscope/version.hpp"

namespace layerscope::cli {

namespace {
std::string g_command_line;
}

const std::string& command_line() {
  return g_command_line;
}

void set_command_line(int argc, char** argv) {
  g_command_line.clear();
  for (int i = 0; i < argc; ++i) {
    if (i) g_command_line += ' ';
    g_command_line += argv[i];
  }
}

ordered_json version_json() {
  return {{"version", kVersion}, {"git_revision", kGitRevision}};
}

std::string display_name(const LayerMap& m) {
  auto f = m.info.provenance.find("input_file");
  auto k = m.info.provenance.find("input_format");
  if (f == m.info.provenance.end()) return m.name;
  if (k != m.info.provenance.end() && k->second == "hdf5") return f->second + ":" + m.name;
  return f->second;
}

std::string csv_preamble(const ordered_json& config, const std::vector<LayerMap>& inputs) {
  std::string s = fmt::format("# layerscope {} ({})\n", kVersion, kGitRevision);
  s += fmt::format("# command: {}\n", command_line());
  s += fmt::format("# config: {}\n",
                   config.dump(-1, ' ', false, ordered_json::error_handler_t::replace));
  for (const auto& m : inputs) {
    auto f = m.info.provenance.find("input_file");
    auto h = m.info.provenance.find("input_sha256");
    if (f != m.info.provenance.end() && h != m.info.provenance.end()) {
      s += fmt::format("# input: {} {} layer={}\n", h->second, f->second, m.name);
    }
  }
  return s;
}

void preflight(const std::vector<std::string>& outputs, bool force) {
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (outputs[i].empty() || outputs[i] == "-") continue;
      std::error_code e1, e2;
      if (fs::weakly_canonical(outputs[i], e1) == fs::weakly_canonical(outputs[j], e2)) {
        throw OutputError(fmt::format("{}: named as two different outputs", outputs[i]));
      }
    }
  }
  for (const auto& p : outputs) {
    if (p.empty() || p == "-") continue;
    std::error_code ec;
    if (fs::exists(p, ec) && !force) {
      throw OutputError(fmt::format("{}: exists; refusing to overwrite it (use --force)", p));
    }
    const fs::path dir = fs::path(p).has_parent_path() ? fs::path(p).parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec)) {
      throw OutputError(fmt::format("{}: directory {} does not exist", p, dir.string()));
    }
  }
}

void emit(const std::string& path, bool force, const std::string& text) {
  if (path.empty() || path == "-") {
    std::cout << text << std::flush;
    return;
  }
  write_atomically(path, force, [&](const fs::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw OutputError(fmt::format("{}: cannot create", path));
    const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    if (std::fclose(f) != 0 || !ok) throw OutputError(fmt::format("{}: write failed", path));
  });
}

std::string num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{}", v);
}
std::string num(const std::optional<double>& v) {
  return v ? num(*v) : "";
}
std::string sig(double v, int digits) {
  if (!std::isfinite(v)) return num(v);
  return fmt::format("{:.{}g}", v, digits);
}
std::string sig(const std::optional<double>& v, int digits) {
  return v ? sig(*v, digits) : "-";
}

ordered_json jnum(double v) {
  return std::isfinite(v) ? ordered_json(v) : ordered_json(nullptr);
}
ordered_json jnum(const std::optional<double>& v) {
  return v ? jnum(*v) : ordered_json(nullptr);
}

void MapInputOptions::add(CLI::App& app) {
  app.add_option("--pixel-size-um", pixel_size_um,
                 "Pixel size (µm) of TIFF maps; overrides their resolution tags")
      ->check(CLI::PositiveNumber);
  app.add_flag("--mask-nonfinite", mask_nonfinite,
               "Mask NaN/Inf pixels instead of stopping with an error");
}

LoadOptions MapInputOptions::load() const {
  LoadOptions o;
  o.fallback_pixel_size_um = pixel_size_um;
  o.check.mask_nonfinite = mask_nonfinite;
  return o;
}

ordered_json MapInputOptions::to_json() const {
  return {
      {"pixel_size_um", pixel_size_um > 0 ? ordered_json(pixel_size_um) : ordered_json(nullptr)},
      {"mask_nonfinite", mask_nonfinite}};
}

std::vector<LayerMap> load_all(const std::vector<std::string>& refs, const MapInputOptions& o) {
  std::vector<LayerMap> maps;
  for (const auto& r : refs) {
    for (auto& m : load_maps(r, o.load()))
      maps.push_back(std::move(m));
  }
  return maps;
}

ordered_json summary_json(const std::string& name, const Summary& s) {
  ordered_json p = ordered_json::object();
  for (const auto& q : s.percentiles)
    p[fmt::format("p{:g}", q.p)] = jnum(q.value_um);
  return {{"map", name},
          {"valid_pixels", s.valid_pixels},
          {"total_pixels", s.total_pixels},
          {"pixel_size_um", jnum(s.pixel_size_um)},
          {"mean_um", jnum(s.mean_um)},
          {"variance_um2", jnum(s.variance_um2)},
          {"sample_variance_um2", jnum(s.sample_variance_um2)},
          {"std_um", jnum(s.std_um)},
          {"skewness_g1", jnum(s.skewness_g1)},
          {"skewness_G1", jnum(s.skewness_G1)},
          {"min_um", jnum(s.min_um)},
          {"max_um", jnum(s.max_um)},
          {"percentiles_um", p},
          {"coverage", jnum(s.coverage)},
          {"coverage_threshold_um", jnum(s.coverage_threshold_um)},
          {"coverage_threshold_rule", s.coverage_threshold_rule},
          {"median_uncertainty_um", jnum(s.median_uncertainty_um)},
          {"nominal_thickness_um", jnum(s.nominal_thickness_um)},
          {"packing_fraction", jnum(s.packing_fraction)}};
}

std::vector<std::string> summary_csv_header(const Summary& example) {
  std::vector<std::string> h = {"map",
                                "valid_pixels",
                                "total_pixels",
                                "pixel_size_um",
                                "mean_um",
                                "variance_um2",
                                "sample_variance_um2",
                                "std_um",
                                "skewness_g1",
                                "skewness_G1",
                                "min_um",
                                "max_um"};
  for (const auto& q : example.percentiles)
    h.push_back(fmt::format("p{:g}_um", q.p));
  for (const char* c : {"coverage", "coverage_threshold_um", "coverage_threshold_rule",
                        "median_uncertainty_um", "nominal_thickness_um", "packing_fraction"}) {
    h.emplace_back(c);
  }
  return h;
}

std::vector<std::string> summary_csv_row(const std::string& name, const Summary& s) {
  std::vector<std::string> r = {name,
                                std::to_string(s.valid_pixels),
                                std::to_string(s.total_pixels),
                                num(s.pixel_size_um),
                                num(s.mean_um),
                                num(s.variance_um2),
                                num(s.sample_variance_um2),
                                num(s.std_um),
                                num(s.skewness_g1),
                                num(s.skewness_G1),
                                num(s.min_um),
                                num(s.max_um)};
  for (const auto& q : s.percentiles)
    r.push_back(num(q.value_um));
  r.push_back(num(s.coverage));
  r.push_back(num(s.coverage_threshold_um));
  r.push_back(s.coverage_threshold_rule);
  r.push_back(num(s.median_uncertainty_um));
  r.push_back(num(s.nominal_thickness_um));
  r.push_back(num(s.packing_fraction));
  return r;
}

std::string join_csv(const std::vector<std::string>& cells) {
  std::string s;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (i) s += ',';
    const auto& c = cells[i];
    if (c.find_first_of(",\"\n") != std::string::npos) {
      s += '"';
      for (char ch : c)
        s += ch == '"' ? std::string("\"\"") : std::string(1, ch);
      s += '"';
    } else {
      s += c;
    }
  }
  return s + "\n";
}

}  // namespace layerscope::cli
