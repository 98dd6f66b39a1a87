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

std::string display_name(const LayerMap& m) {
  auto f = m.info.provenance.find("input_file");
  auto k = m.info.provenance.find("input_format");
  if (f == m.info.provenance.end()) return m.name;
  if (k != m.info.provenance.end() && k->second == "hdf5") return f->second + ":" + m.name;
  return f->second;
}

std::string csv_preamble(const ordered_json& config, const std::vector<LayerMap>& inputs) {
  return reports::csv_preamble(config, inputs, command_line());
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
  write_text_atomically(path, force, text);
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

}  // namespace layerscope::cli
