#include "layerscope/xray/config.hpp"

#include <fmt/format.h>

#include <toml++/toml.h>
#include <cmath>
#include <set>

#include "layerscope/config_reader.hpp"
#include "layerscope/error.hpp"
#include "layerscope/xray/budget.hpp"

namespace layerscope::xray {

namespace {

/// A material given as `material = "Al"` (pure element, optional density) or as
/// `composition = { Al = 0.98, ... }` plus `density_g_cm3`.
Material read_material(ConfigReader& r, const std::string& at, const std::string& default_name) {
  const auto sym = r.get<std::string>(at + ".material");
  const auto* comp = r.node(at + ".composition");
  const auto rho = r.get<double>(at + ".density_g_cm3");
  const auto name = r.get_or<std::string>(at + ".name", sym ? *sym : default_name);
  if (sym && comp) {
    throw ConfigError(fmt::format("{}: give either '{}.material' or '{}.composition', not both",
                                  r.file(), at, at));
  }
  if (sym) return pure_element(fmt::format("{}: {}", r.file(), at), *sym, rho.value_or(0.0));
  if (!comp) {
    throw ConfigError(
        fmt::format("{}: missing key '{}.composition' (element mass fractions)", r.file(), at));
  }
  const auto* tab = comp->as_table();
  if (!tab)
    throw ConfigError(fmt::format(
        "{}: '{}.composition' must be a table such as {{ Ti = 0.9, Al = 0.06, V = 0.04 }}",
        r.file(), at));
  std::vector<std::pair<std::string, double>> fr;
  for (const auto& [k, v] : *tab) {
    r.node(at + ".composition." + std::string(k.str()));
    const auto w = v.value<double>();
    if (!w) {
      throw ConfigError(
          fmt::format("{}: '{}.composition.{}' must be a number", r.file(), at, k.str()));
    }
    fr.emplace_back(std::string(k.str()), *w);
  }
  if (!rho) throw ConfigError(fmt::format("{}: missing key '{}.density_g_cm3'", r.file(), at));
  return make_material(fmt::format("{}: {}.composition", r.file(), at), name, fr, *rho);
}

Layer read_layer(ConfigReader& r, const std::string& at, const std::string& default_name) {
  Layer l;
  l.material = read_material(r, at, default_name);
  l.thickness_um = r.require<double>(at + ".thickness_um");
  if (!(l.thickness_um >= 0.0)) {
    throw ConfigError(
        fmt::format("{}: '{}.thickness_um' = {}; expected ≥ 0", r.file(), at, l.thickness_um));
  }
  return l;
}

std::string material_toml(const Material& m) {
  std::string s = fmt::format("name = \"{}\"\ncomposition = {{ ", m.name);
  for (std::size_t i = 0; i < m.elements.size(); ++i) {
    s += fmt::format("{}{} = {}", i ? ", " : "", m.elements[i].symbol, m.elements[i].mass_fraction);
  }
  return s + fmt::format(" }}\ndensity_g_cm3 = {}\n", m.density_g_cm3);
}

/// Collects [uncertainty]'s leaves: every key path whose value is a [lo, hi] pair of numbers.
void collect_ranges(const toml::node& n, const std::string& path, const std::string& file,
                    std::vector<UncertaintyRange>& out) {
  if (const auto* t = n.as_table()) {
    for (const auto& [k, v] : *t)
      collect_ranges(v, path.empty() ? std::string(k.str()) : path + "." + std::string(k.str()),
                     file, out);
    return;
  }
  const auto* a = n.as_array();
  double lo = std::nan(""), hi = std::nan("");
  if (a && a->size() == 2) {
    lo = a->get(0)->value<double>().value_or(lo);
    hi = a->get(1)->value<double>().value_or(hi);
  }
  if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi)
    throw ConfigError(fmt::format(
        "{}: 'uncertainty.{}' (line {}) must be a range [lo, hi] of finite numbers with lo <= hi",
        file, path, n.source().begin.line));
  out.push_back({path, lo, hi});
}

std::vector<UncertaintyRange> read_uncertainty(const toml::node* n, const std::string& file) {
  std::vector<UncertaintyRange> out;
  if (!n->as_table()) throw ConfigError(fmt::format("{}: 'uncertainty' must be a table", file));
  collect_ranges(*n, "", file, out);
  return out;
}

void positive(const std::string& file, const std::string& key, double v) {
  if (!(v > 0.0)) throw ConfigError(fmt::format("{}: '{}' = {}; expected > 0", file, key, v));
}

/// A key that sizes a grid or a table: [lo, hi], from what is physical and what fits in memory.
void in_range(const std::string& file, const std::string& key, double v, double lo, double hi,
              const char* why) {
  if (!(v >= lo && v <= hi)) {
    throw ConfigError(
        fmt::format("{}: '{}' = {}; expected {} to {} ({})", file, key, v, lo, hi, why));
  }
}

}  // namespace

/// Dry air near sea level (NIST): mass fractions and density.
static Layer air_layer(double path_mm) {
  return {make_material("source.air_path_mm", "dry air",
                        {{"C", 0.000124}, {"N", 0.755268}, {"O", 0.231781}, {"Ar", 0.012827}},
                        1.205e-3),
          path_mm * 1000.0};
}

std::vector<Layer> XrayConfig::beam_layers() const {
  std::vector<Layer> l = {window};
  if (air_path_mm > 0) l.push_back(air_layer(air_path_mm));
  for (const auto& f : filters)
    l.push_back(f);
  l.push_back(platform);
  return l;
}

std::vector<double> XrayConfig::edges_kev() const {
  std::vector<double> e;
  for (const auto& l : beam_layers())
    for (double x : l.material.edges_kev())
      e.push_back(x);
  for (double x : detector.scintillator.edges_kev())
    e.push_back(x);
  for (double x : powder.edges_kev())
    e.push_back(x);
  return e;
}

Spectrum beam_spectrum(const XrayConfig& c) {
  return filtered(tube_spectrum(c.tube, c.energy, c.edges_kev()), c.beam_layers());
}

XrayConfig parse_xray_config(const std::string& text, const std::string& file) {
  const toml::table root = parse_toml(text, file);
  ConfigReader r(root, file);
  XrayConfig c;
  c.source_file = file;
  c.tube.kv = r.get_or("source.kv", 50.0);
  c.current_ua = r.get_or("source.current_ua", 200.0);
  c.tube.take_off_angle_deg = r.get_or("source.take_off_angle_deg", 20.0);
  c.air_path_mm = r.get_or("source.air_path_mm", 0.0);
  if (!(c.air_path_mm >= 0 && c.air_path_mm <= 10000))
    throw ConfigError(
        fmt::format("{}: 'source.air_path_mm' = {}; expected 0..10000 (mm)", file, c.air_path_mm));
  c.tube.thomson_whiddington_kev2_cm2_g = r.get<double>("source.thomson_whiddington_kev2_cm2_g");
  c.tube.self_absorption = r.get_or("source.self_absorption", true);
  c.tube.characteristic_lines = r.get_or("source.characteristic_lines", true);
  if (r.node("source.window")) {
    c.window = read_layer(r, "source.window", "window");
  } else {
    c.window = {pure_element("source.window", "Be"), 200.0};
  }
  if (const auto* f = r.node("filters")) {
    const auto* arr = f->as_array();
    if (!arr)
      throw ConfigError(
          fmt::format("{}: 'filters' must be an array of tables ([[filters]])", file));
    for (std::size_t i = 0; i < arr->size(); ++i) {
      c.filters.push_back(
          read_layer(r, fmt::format("filters[{}]", i), fmt::format("filter {}", i)));
    }
  }
  c.energy.min_kev = r.get_or("energy.min_kev", 1.0);
  c.energy.step_kev = r.get_or("energy.step_kev", 0.25);
  if (r.node("platform")) {
    c.platform = read_layer(r, "platform", "platform");
  } else {
    c.platform = {
        make_material("platform", "6061 aluminium",
                      {{"Al", 0.9792}, {"Mg", 0.010}, {"Si", 0.006}, {"Cu", 0.0028}, {"Cr", 0.002}},
                      2.70),
        2000.0};
  }
  c.detector.thickness_um = r.get_or("detector.thickness_um", 600.0);
  c.detector.scintillator = csi(r.get_or("detector.density_g_cm3", 4.51));
  c.detector.saturation_dn = r.get_or("detector.saturation_dn", 65535.0);
  if (!r.node("powder"))
    throw ConfigError(fmt::format(
        "{}: missing table [powder] (composition and density of the powder alloy)", file));
  c.powder = read_material(r, "powder", "powder");
  c.inversion.depth_step_um = r.get_or("inversion.depth_step_um", 0.25);
  c.inversion.depth_max_um = r.get_or("inversion.depth_max_um", 1000.0);
  c.inversion.transmission_max = r.get_or("inversion.transmission_max", 1.5);
  c.frames.pixel_size_um = r.get_or("frames.pixel_size_um", 15.5);
  c.frames.binning = r.get_or("frames.binning", 1);
  if (const auto* crop = r.node("frames.crop")) {
    const auto* a = crop->as_array();
    if (!a || a->size() != 4)
      throw ConfigError(fmt::format("{}: 'frames.crop' must be [x0, y0, width, height]", file));
    std::array<int, 4> v{};
    for (std::size_t i = 0; i < 4; ++i) {
      const auto x = a->get(i)->value<int64_t>();
      if (!x || *x < 0 || (i >= 2 && *x == 0)) {
        throw ConfigError(fmt::format(
            "{}: 'frames.crop[{}]' must be a non-negative integer (width, height > 0)", file, i));
      }
      v[i] = static_cast<int>(*x);
    }
    c.frames.crop = v;
  }
  c.masks.hot_dark_mad = r.get_or("masks.hot_dark_mad", 10.0);
  c.masks.noisy_dark_mad = r.get_or("masks.noisy_dark_mad", 10.0);
  c.masks.dead_flat_fraction = r.get_or("masks.dead_flat_fraction", 0.5);
  c.noise.gain_dn_per_quantum = r.get_or("noise.gain_dn_per_quantum", 0.0);
  c.noise.read_noise_dn = r.get_or("noise.read_noise_dn", 0.0);
  c.layer.nominal_thickness_um = r.get<double>("layer.nominal_thickness_um");
  c.layer.traverse_mm_s = r.get<double>("layer.traverse_mm_s");
  c.layer.roller_rpm = r.get<double>("layer.roller_rpm");
  c.layer.roller_diameter_mm = r.get<double>("layer.roller_diameter_mm");
  c.layer.runout_um = r.get<double>("layer.runout_um");
  if (const auto* u = r.node("uncertainty")) {
    r.mark_subtree("uncertainty");
    c.uncertainty = read_uncertainty(u, file);
  }
  r.check_unknown();

  in_range(file, "source.kv", c.tube.kv, 5.0, 450.0, "kV of a radiography tube");
  in_range(file, "energy.min_kev", c.energy.min_kev, 1.0, 450.0,
           "keV; the attenuation tables start at 1 keV");
  in_range(file, "energy.step_kev", c.energy.step_kev, 1e-3, 10.0, "keV per spectrum bin");
  in_range(file, "inversion.depth_step_um", c.inversion.depth_step_um, 1e-3, 100.0,
           "µm per lookup-table entry");
  in_range(file, "inversion.depth_max_um", c.inversion.depth_max_um, 1.0, 1e5,
           "µm of powder; 10 cm of metal transmits nothing");
  if ((c.inversion.depth_max_um / c.inversion.depth_step_um) > 2e7) {
    throw ConfigError(fmt::format(
        "{}: 'inversion.depth_max_um' / 'inversion.depth_step_um' = {:.3g} lookup-table entries; "
        "at most 2e7 (160 MB)",
        file, c.inversion.depth_max_um / c.inversion.depth_step_um));
  }
  in_range(file, "frames.pixel_size_um", c.frames.pixel_size_um, 1e-3, 1e4, "µm per pixel");
  in_range(file, "detector.thickness_um", c.detector.thickness_um, 1e-3, 1e5, "µm");
  positive(file, "detector.saturation_dn", c.detector.saturation_dn);
  positive(file, "inversion.transmission_max", c.inversion.transmission_max);
  if (c.frames.binning < 1)
    throw ConfigError(
        fmt::format("{}: 'frames.binning' = {}; expected ≥ 1", file, c.frames.binning));
  if (c.energy.min_kev >= c.tube.kv) {
    throw ConfigError(
        fmt::format("{}: 'energy.min_kev' = {} keV is not below the tube voltage {} kV; the energy "
                    "grid must lie under the tube voltage",
                    file, c.energy.min_kev, c.tube.kv));
  }
  if (c.noise.gain_dn_per_quantum < 0 || c.noise.read_noise_dn < 0) {
    throw ConfigError(
        fmt::format("{}: noise gain and read noise must be ≥ 0 (0 = estimate)", file));
  }
  if (!(c.masks.dead_flat_fraction >= 0 && c.masks.dead_flat_fraction < 1)) {
    throw ConfigError(fmt::format("{}: 'masks.dead_flat_fraction' must be in [0, 1)", file));
  }
  for (const auto& u : c.uncertainty) {
    const double nominal = config_value(c, u.key);
    if (!(u.lo <= nominal && nominal <= u.hi))
      throw ConfigError(fmt::format(
          "{}: 'uncertainty.{}' = [{}, {}] excludes the nominal value {}; a range must contain it",
          file, u.key, u.lo, u.hi, nominal));
  }
  return c;
}

XrayConfig load_xray_config(const std::string& path) {
  return parse_xray_config(read_config_file(path), path);
}

std::string XrayConfig::to_toml() const {
  std::string s = "# resolved layerscope X-ray configuration\n";
  s += fmt::format("[source]\nkv = {}\ncurrent_ua = {}\ntake_off_angle_deg = {}\n", tube.kv,
                   current_ua, tube.take_off_angle_deg);
  s += fmt::format("thomson_whiddington_kev2_cm2_g = {}\n",
                   tube.thomson_whiddington_kev2_cm2_g.value_or(tucker_c_tw(tube.kv)));
  s += fmt::format("self_absorption = {}\ncharacteristic_lines = {}\nair_path_mm = {}\n",
                   tube.self_absorption, tube.characteristic_lines, air_path_mm);
  s += "\n[source.window]\n" + material_toml(window.material) +
       fmt::format("thickness_um = {}\n", window.thickness_um);
  for (const auto& f : filters) {
    s += "\n[[filters]]\n" + material_toml(f.material) +
         fmt::format("thickness_um = {}\n", f.thickness_um);
  }
  s += fmt::format("\n[energy]\nmin_kev = {}\nstep_kev = {}\n", energy.min_kev, energy.step_kev);
  s += "\n[platform]\n" + material_toml(platform.material) +
       fmt::format("thickness_um = {}\n", platform.thickness_um);
  s += fmt::format("\n[detector]\nthickness_um = {}\ndensity_g_cm3 = {}\nsaturation_dn = {}\n",
                   detector.thickness_um, detector.scintillator.density_g_cm3,
                   detector.saturation_dn);
  s += "\n[powder]\n" + material_toml(powder);
  s += fmt::format("\n[inversion]\ndepth_step_um = {}\ndepth_max_um = {}\ntransmission_max = {}\n",
                   inversion.depth_step_um, inversion.depth_max_um, inversion.transmission_max);
  s += fmt::format("\n[frames]\npixel_size_um = {}\nbinning = {}\n", frames.pixel_size_um,
                   frames.binning);
  if (frames.crop) {
    s += fmt::format("crop = [{}, {}, {}, {}]\n", (*frames.crop)[0], (*frames.crop)[1],
                     (*frames.crop)[2], (*frames.crop)[3]);
  }
  s += fmt::format("\n[masks]\nhot_dark_mad = {}\nnoisy_dark_mad = {}\ndead_flat_fraction = {}\n",
                   masks.hot_dark_mad, masks.noisy_dark_mad, masks.dead_flat_fraction);
  s += fmt::format("\n[noise]\ngain_dn_per_quantum = {}\nread_noise_dn = {}\n",
                   noise.gain_dn_per_quantum, noise.read_noise_dn);
  s += "\n[layer]\n";
  auto opt = [&](const char* k, const std::optional<double>& v) {
    if (v) s += fmt::format("{} = {}\n", k, *v);
  };
  opt("nominal_thickness_um", layer.nominal_thickness_um);
  opt("traverse_mm_s", layer.traverse_mm_s);
  opt("roller_rpm", layer.roller_rpm);
  opt("roller_diameter_mm", layer.roller_diameter_mm);
  opt("runout_um", layer.runout_um);
  if (!uncertainty.empty()) {
    s += "\n[uncertainty]\n";
    for (const auto& u : uncertainty)
      s += fmt::format("\"{}\" = [{}, {}]\n", u.key, u.lo, u.hi);
  }
  return s;
}

}  // namespace layerscope::xray
