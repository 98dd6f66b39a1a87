// Spreading configuration: presets, TOML reading, resolved TOML text.
#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>

#include "layerscope/config_reader.hpp"
#include "layerscope/dem/spread.hpp"
#include "layerscope/error.hpp"

namespace layerscope::dem {

namespace fs = std::filesystem;

namespace {
constexpr double kUm = 1e-6, kMm = 1e-3;

void need(bool ok, const std::string& key, double v, const char* expected) {
  if (!ok)
    throw ConfigError(fmt::format("spread config: '{}' = {}; expected {}", key, v, expected));
}

void validate_hopper(const SpreadConfig& c);

std::string material_key(const std::string& m) {
  if (m == "Ti-6Al-4V" || m == "ti64" || m == "Ti64") return "Ti-6Al-4V";
  if (m == "Al-10Si-Mg" || m == "alsimg" || m == "AlSi10Mg") return "Al-10Si-Mg";
  return {};
}
}  // namespace

namespace {
void validate_hopper(const SpreadConfig& c) {
  const HopperConfig& h = c.hopper;
  const double a = c.hopper_pitch_m();
  need(h.slot_width_m >= a, "hopper.slot_width_mm", h.slot_width_m / kMm,
       "at least one lattice pitch (2 R_max + interaction range + R_max / 10)");
  need(c.width_m >= a, "geometry.width_mm", c.width_m / kMm, "at least one hopper lattice pitch");
  need(h.height_m >= 2 * a && h.height_m <= 0.05, "hopper.height_mm", h.height_m / kMm,
       "at least two lattice pitches and at most 50 mm");
  need(h.start_x_m >= 0 && h.start_x_m <= c.bed_length_m, "hopper.start_x_mm", h.start_x_m / kMm,
       "on the bed");
  need(h.end_x_m >= h.start_x_m && h.end_x_m <= c.bed_length_m, "hopper.end_x_mm", h.end_x_m / kMm,
       "on the bed, not before hopper.start_x_mm");
  need(h.traverse_m_s >= 0, "hopper.traverse_mm_s", h.traverse_m_s * 1e3,
       "≥ 0 (0: a fixed line source)");
  need(h.traverse_m_s > 0 ? h.end_x_m > h.start_x_m : h.release_s > 0,
       h.traverse_m_s > 0 ? "hopper.end_x_mm" : "hopper.release_ms",
       h.traverse_m_s > 0 ? h.end_x_m / kMm : h.release_s * 1e3,
       h.traverse_m_s > 0 ? "beyond hopper.start_x_mm" : "> 0 (the fixed source's release time)");
  need(h.exit_speed_m_s > 0 && h.exit_speed_m_s <= 10, "hopper.exit_speed_mm_s",
       h.exit_speed_m_s * 1e3, "in (0, 10000]");
  // Each layer holds the dose's share of its interval: it must fit the slot's sites.
  const double layers = std::floor(
      h.release_time_s() / (static_cast<double>(c.hopper_steps_per_layer()) * c.time_step_s()));
  const double per_layer = static_cast<double>(c.particle_count()) / std::max(1.0, layers);
  const std::size_t sites = c.hopper_sites();
  if (per_layer > 0.8 * static_cast<double>(sites)) {
    throw ConfigError(fmt::format(
        "spread config: the hopper releases {:.0f} particles per layer but its slot holds {} "
        "sites ({} of which may be used); widen hopper.slot_width_mm, raise "
        "hopper.exit_speed_mm_s or lengthen the release (a slower hopper.traverse_mm_s, or a "
        "longer hopper.release_ms for a fixed source)",
        per_layer, sites, static_cast<std::size_t>(0.8 * static_cast<double>(sites))));
  }
}
}  // namespace

SpreadConfig spread_preset(const std::string& name) {
  SpreadConfig c;
  c.preset = name;
  if (name == "seed") return c;  // the struct defaults are the seed paper's case (Table S1)
  if (name == "quick") {
    // A few thousand particles on a short, narrow bed at 50 mm/s: about a minute on two cores.
    c.count = 3000;
    c.bed_length_m = 2.0 * kMm;
    c.width_m = 0.25 * kMm;
    c.heap_length_m = 1.0 * kMm;
    c.window_m = 1.0 * kMm;
    c.dt_fraction = 1.0;
    c.settle_max_time_s = 0.1;
    c.rest_max_time_s = 0.02;
    c.layer_name = "dem_quick";
    return c;
  }
  throw ConfigError(fmt::format("unknown spread preset '{}'; expected seed or quick", name));
}

void SpreadConfig::set_material_preset(const std::string& name, const std::string& what) {
  const std::string m = material_key(name);
  if (m.empty()) {
    throw ConfigError(fmt::format(
        "{} = '{}'; expected Ti-6Al-4V or Al-10Si-Mg (other materials: set [material] name and "
        "density_kg_m3)",
        what, name));
  }
  material = m;
  density_kg_m3 = m == "Ti-6Al-4V" ? 4430.0 : 2670.0;  // Table S1
}

void SpreadConfig::resolve() {
  const std::string m = material_key(material);
  if (!m.empty()) material = m;
  need(density_kg_m3 > 0, "material.density_kg_m3", density_kg_m3, "> 0");
  need(surface_energy_mj_m2 >= 0, "material.surface_energy_mj_m2", surface_energy_mj_m2, "≥ 0");
  if (surface_energy_mj_m2 > 0) {
    AdhesionVdWDMT a = std::holds_alternative<AdhesionVdWDMT>(law.adhesion)
                           ? std::get<AdhesionVdWDMT>(law.adhesion)
                           : AdhesionVdWDMT{};
    a.surface_energy_j_m2 = surface_energy_mj_m2 * 1e-3;
    law.adhesion = a;
  } else {
    law.adhesion = std::monostate{};
  }
  law.validate();
  radii.validate();
  need(count >= 1 || dose_layers > 0, "particles.count", static_cast<double>(count), "≥ 1");
  need(dose_layers >= 0, "particles.dose_layers", dose_layers, "≥ 0");
  need(dose_packing_fraction > 0 && dose_packing_fraction <= 0.74,
       "particles.dose_packing_fraction", dose_packing_fraction, "in (0, 0.74]");
  need(bed_length_m > 0, "geometry.bed_length_mm", bed_length_m / kMm, "> 0");
  if (!initial_file.empty() && initial_units != "si" && initial_units != "cgs" &&
      initial_units != "micro") {
    throw ConfigError(
        fmt::format("'initial.units' = '{}'; expected si, cgs or micro", initial_units));
  }
  if (window_x_m && !((*window_x_m)[0] >= 0 && (*window_x_m)[1] <= bed_length_m)) {
    throw ConfigError(
        fmt::format("'output.window_x_mm' = [{}, {}] must lie on the bed (0 to {} mm)",
                    (*window_x_m)[0] / kMm, (*window_x_m)[1] / kMm, bed_length_m / kMm));
  }
  need(width_m > 0, "geometry.width_mm", width_m / kMm, "> 0");
  need(gap_m > 0, "geometry.gap_um", gap_m / kUm, "> 0");
  if (scenario != "heap" && scenario != "hopper") {
    throw ConfigError(
        fmt::format("spread config: 'scenario' = '{}'; expected heap or hopper", scenario));
  }
  if (scenario == "hopper" && !initial_file.empty())
    throw ConfigError("spread config: scenario 'hopper' and [initial] exclude each other");
  need(scenario == "hopper" || !initial_file.empty() ||
           (heap_length_m > 4 * radii.max_m && heap_length_m < bed_length_m),
       "geometry.heap_length_mm", heap_length_m / kMm, "longer than 4 R_max, shorter than the bed");
  if (spreader != "roller" && spreader != "blade") {
    throw ConfigError(
        fmt::format("spread config: 'spreader.kind' = '{}'; expected roller or blade", spreader));
  }
  need(traverse_m_s > 0, "spreader.traverse_mm_s", traverse_m_s * 1e3, "> 0");
  need(roller_diameter_m > 4 * gap_m, "spreader.diameter_mm", roller_diameter_m / kMm,
       "larger than four gaps");
  need(facets >= 8, "spreader.facets", facets, "≥ 8");
  need(rpm >= 0, "spreader.rpm", rpm, "≥ 0 (the sense is spreader.rotation)");
  need(blade_thickness_m > 2 * blade_edge_radius_m, "spreader.blade_thickness_um",
       blade_thickness_m / kUm, "more than twice the edge radius");
  need(blade_edge_radius_m >= 0, "spreader.blade_edge_radius_um", blade_edge_radius_m / kUm, "≥ 0");
  need(blade_height_m > 2 * blade_edge_radius_m, "spreader.blade_height_mm", blade_height_m / kMm,
       "more than twice the edge radius");
  need(settle_rms_speed_m_s > 0, "settle.rms_speed_mm_s", settle_rms_speed_m_s * 1e3, "> 0");
  need(settle_max_time_s > settle_min_time_s && settle_min_time_s >= 0, "settle.max_time_ms",
       settle_max_time_s * 1e3, "> settle.min_time_ms ≥ 0");
  need(dt_s >= 0, "run.dt_us", dt_s / kUm, "≥ 0 (0: from the critical step)");
  need(dt_fraction > 0 && dt_fraction <= 1, "run.dt_fraction", dt_fraction, "in (0, 1]");
  need(skin_m > 0, "run.skin_um", skin_m / kUm, "> 0");
  need(skin_max_factor >= 1, "run.skin_max_factor", skin_max_factor, "≥ 1 (1: a uniform skin)");
  need(skin_lookahead_steps >= 0, "run.skin_lookahead_steps", skin_lookahead_steps, "≥ 0");
  need(overlap_limit_fraction > 0 && overlap_limit_fraction <= 2, "run.overlap_limit_fraction",
       overlap_limit_fraction, "in (0, 2]");
  need(rest_rms_speed_m_s > 0, "run.rest_rms_speed_mm_s", rest_rms_speed_m_s * 1e3, "> 0");
  need(rest_max_time_s > 0, "run.rest_max_time_ms", rest_max_time_s * 1e3, "> 0");
  need(pixel_m >= 0.1e-6 && pixel_m <= 1e-3, "output.pixel_um", pixel_m / kUm,
       "in 0.1 … 1000 (µm)");
  need(bed_length_m <= 1.0, "geometry.bed_length_mm", bed_length_m / kMm, "≤ 1000 (a 1 m bed)");
  need(width_m <= 1.0, "geometry.width_mm", width_m / kMm, "≤ 1000");
  need(subsample >= 1 && subsample <= 64, "output.subsample", subsample, "in 1..64");
  const double window_px = (window_x_m ? (*window_x_m)[1] - (*window_x_m)[0] : window_m) / pixel_m;
  need(window_px * (width_m / pixel_m) <= 2e8, "output.pixel_um", pixel_m / kUm,
       "coarse enough that the map has at most 2e8 pixels (window × width)");
  need(window_m >= 4 * pixel_m && window_m <= bed_length_m, "output.window_mm", window_m / kMm,
       "at least 4 pixels and at most the bed length");
  need(force_sample_s > 0, "output.force_sample_us", force_sample_s / kUm, "> 0");
  need(snapshot_interval_s >= 0, "output.snapshot_interval_ms", snapshot_interval_s * 1e3, "≥ 0");
  need(checkpoint_minutes > 0, "output.checkpoint_minutes", checkpoint_minutes, "> 0");
  if (layer_name.empty() || layer_name.find('/') != std::string::npos) {
    throw ConfigError(
        fmt::format("spread config: 'output.layer_name' = '{}' is not a valid name", layer_name));
  }
  if (particle_count() == 0) throw ConfigError("spread config: the dose holds no particle");
  if (scenario == "hopper") validate_hopper(*this);
}

double SpreadConfig::hopper_pitch_m() const {
  return 2.0 * radii.max_m + law.interaction_range_m() + 0.1 * radii.max_m;
}

std::size_t SpreadConfig::hopper_sites() const {
  const double a = hopper_pitch_m();
  return static_cast<std::size_t>(std::floor(hopper.slot_width_m / a)) *
         static_cast<std::size_t>(std::floor(width_m / a));
}

std::uint64_t SpreadConfig::hopper_steps_per_layer() const {
  return static_cast<std::uint64_t>(
      std::max(1.0, std::ceil(hopper_pitch_m() / (hopper.exit_speed_m_s * time_step_s()))));
}

std::size_t SpreadConfig::particle_count() const {
  if (!(dose_layers > 0)) return count;
  // Bulk dose V = k · L_bed · w · h0 at packing φ: N = φ V / <V_particle>, <V> from 20 000 draws.
  const auto r = radii.sample(20000, seed);
  double v = 0;
  for (double x : r)
    v += 4.0 / 3.0 * std::numbers::pi * x * x * x;
  v /= static_cast<double>(r.size());
  return static_cast<std::size_t>(
      std::llround(dose_packing_fraction * dose_layers * bed_length_m * width_m * gap_m / v));
}

double SpreadConfig::time_step_s() const {
  if (dt_s > 0) return dt_s;
  const double r = radii.min_m;  // both cut-off modes bound R from below
  const double m_min = density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  return dt_fraction * critical_time_step(law, m_min);
}

double SpreadConfig::roller_omega_rad_s() const {
  const double w = rpm * 2.0 * std::numbers::pi / 60.0;
  return counter_rotation ? -w : w;
}

namespace {
/// An optional [lo, hi] pair in mm (increasing, finite), returned in m; ConfigError naming the key.
std::optional<std::array<double, 2>> mm_pair(ConfigReader& r, const std::string& key) {
  const toml::node* n = r.node(key);
  if (!n) return std::nullopt;
  const auto* a = n->as_array();
  std::optional<double> lo, hi;
  if (a && a->size() == 2) lo = a->get(0)->value<double>(), hi = a->get(1)->value<double>();
  if (!lo || !hi || !std::isfinite(*lo) || !std::isfinite(*hi) || !(*hi > *lo)) {
    throw ConfigError(
        fmt::format("{}: key '{}' (line {}) must be two increasing numbers [lo, hi] "
                    "in mm",
                    r.file(), key, n->source().begin.line));
  }
  return std::array<double, 2>{*lo * kMm, *hi * kMm};
}
}  // namespace

SpreadConfig parse_spread_config(const std::string& text, const std::string& file,
                                 const std::optional<std::string>& preset_override) {
  const toml::table root = parse_toml(text, file);
  ConfigReader r(root, file);
  const auto file_preset = r.get<std::string>("preset");
  SpreadConfig c = spread_preset(preset_override ? *preset_override : file_preset.value_or("seed"));
  c.source_file = file;
  c.seed = static_cast<std::uint64_t>(r.get_or<double>("seed", static_cast<double>(c.seed)));
  c.scenario = r.get_or("scenario", c.scenario);
  auto& hp = c.hopper;
  hp.slot_width_m = r.get_or("hopper.slot_width_mm", hp.slot_width_m / kMm) * kMm;
  hp.height_m = r.get_or("hopper.height_mm", hp.height_m / kMm) * kMm;
  hp.start_x_m = r.get_or("hopper.start_x_mm", hp.start_x_m / kMm) * kMm;
  hp.end_x_m = r.get_or("hopper.end_x_mm", hp.end_x_m / kMm) * kMm;
  hp.traverse_m_s = r.get_or("hopper.traverse_mm_s", hp.traverse_m_s * 1e3) * 1e-3;
  hp.release_s = r.get_or("hopper.release_ms", hp.release_s * 1e3) * 1e-3;
  hp.exit_speed_m_s = r.get_or("hopper.exit_speed_mm_s", hp.exit_speed_m_s * 1e3) * 1e-3;
  if (auto s = r.get<std::string>("material.preset"))
    c.set_material_preset(*s, file + ": 'material.preset'");
  c.material = r.get_or("material.name", c.material);
  c.density_kg_m3 = r.get_or("material.density_kg_m3", c.density_kg_m3);
  c.surface_energy_mj_m2 = r.get_or("material.surface_energy_mj_m2", c.surface_energy_mj_m2);
  auto& n = c.law.normal;
  n.stiffness_n_m = r.get_or("contact.stiffness_n_m", n.stiffness_n_m);
  n.restitution = r.get_or("contact.restitution", n.restitution);
  n.tension_cutoff = r.get_or("contact.tension_cutoff", n.tension_cutoff);
  c.law.tangential.poisson_ratio =
      r.get_or("contact.poisson_ratio", c.law.tangential.poisson_ratio);
  c.law.tangential.friction = r.get_or("contact.friction", c.law.tangential.friction);
  c.law.tangential.damping_ratio =
      r.get_or("contact.tangential_damping_ratio", c.law.tangential.damping_ratio);
  const std::string history = r.get_or<std::string>("contact.tangential_history", "sticking");
  if (history != "sticking" && history != "always") {
    throw ConfigError(fmt::format(
        "{}: 'contact.tangential_history' = '{}'; expected sticking or always", file, history));
  }
  c.law.tangential.history_always = history == "always";
  const std::string lever = r.get_or<std::string>("contact.lever_arm", "contact_point");
  if (lever != "contact_point" && lever != "radius") {
    throw ConfigError(fmt::format(
        "{}: 'contact.lever_arm' = '{}'; expected contact_point or radius", file, lever));
  }
  c.law.lever_arm = lever == "radius" ? LeverArm::radius : LeverArm::contact_point;
  const std::string rolling = r.get_or<std::string>("contact.rolling_model", "coulomb");
  const double mu_r = r.get_or("contact.rolling_friction", 0.07);
  if (rolling == "coulomb") {
    c.law.rolling = RollingCoulomb{mu_r};
  } else if (rolling == "viscous") {
    RollingViscous v;
    v.friction = mu_r;
    v.young_modulus_pa = r.get_or("contact.young_modulus_pa", v.young_modulus_pa);
    v.max_velocity_m_s = r.get_or("contact.max_velocity_m_s", v.max_velocity_m_s);
    c.law.rolling = v;
  } else if (rolling == "none") {
    c.law.rolling = std::monostate{};
  } else {
    throw ConfigError(fmt::format(
        "{}: 'contact.rolling_model' = '{}'; expected coulomb, viscous or none", file, rolling));
  }
  AdhesionVdWDMT a;
  a.hamaker_j = r.get_or("contact.hamaker_j", a.hamaker_j);
  a.cutoff_m = r.get_or("contact.adhesion_cutoff_um", a.cutoff_m / kUm) * kUm;
  a.shifted = r.get_or("contact.vdw_shifted", a.shifted);
  c.law.adhesion = a;
  auto& d = c.radii;
  d.median_m = r.get_or("particles.median_radius_um", d.median_m / kUm) * kUm;
  d.sigma = r.get_or("particles.sigma", d.sigma);
  d.min_m = r.get_or("particles.min_radius_um", d.min_m / kUm) * kUm;
  d.max_m = r.get_or("particles.max_radius_um", d.max_m / kUm) * kUm;
  const std::string mode = r.get_or<std::string>("particles.cutoff_mode", "clamp");
  if (mode != "clamp" && mode != "truncate") {
    throw ConfigError(
        fmt::format("{}: 'particles.cutoff_mode' = '{}'; expected clamp or truncate", file, mode));
  }
  d.mode = mode == "clamp" ? CutoffMode::clamp : CutoffMode::truncate;
  if (auto v = r.get<double>("particles.count")) {  // as a double, so that no value wraps
    if (!(*v >= 1 && *v <= 20e6) || *v != std::floor(*v))
      throw ConfigError(fmt::format(
          "{}: 'particles.count' = {}; expected an integer in 1..20000000 (about 2 kB each)", file,
          *v));
    c.count = static_cast<std::size_t>(*v);
  }
  c.dose_layers = r.get_or("particles.dose_layers", c.dose_layers);
  c.dose_packing_fraction = r.get_or("particles.dose_packing_fraction", c.dose_packing_fraction);
  c.bed_length_m = r.get_or("geometry.bed_length_mm", c.bed_length_m / kMm) * kMm;
  c.width_m = r.get_or("geometry.width_mm", c.width_m / kMm) * kMm;
  c.gap_m = r.get_or("geometry.gap_um", c.gap_m / kUm) * kUm;
  c.heap_length_m = r.get_or("geometry.heap_length_mm", c.heap_length_m / kMm) * kMm;
  c.spreader = r.get_or("spreader.kind", c.spreader);
  c.traverse_m_s = r.get_or("spreader.traverse_mm_s", c.traverse_m_s * 1e3) * 1e-3;
  c.roller_diameter_m = r.get_or("spreader.diameter_mm", c.roller_diameter_m / kMm) * kMm;
  c.facets = r.get_or("spreader.facets", c.facets);
  c.rpm = r.get_or("spreader.rpm", c.rpm);
  const std::string rot = r.get_or<std::string>("spreader.rotation", "counter");
  if (rot != "counter" && rot != "forward") {
    throw ConfigError(
        fmt::format("{}: 'spreader.rotation' = '{}'; expected counter or forward", file, rot));
  }
  c.counter_rotation = rot == "counter";
  c.blade_thickness_m = r.get_or("spreader.blade_thickness_um", c.blade_thickness_m / kUm) * kUm;
  c.blade_edge_radius_m =
      r.get_or("spreader.blade_edge_radius_um", c.blade_edge_radius_m / kUm) * kUm;
  c.blade_height_m = r.get_or("spreader.blade_height_mm", c.blade_height_m / kMm) * kMm;
  c.settle_rms_speed_m_s = r.get_or("settle.rms_speed_mm_s", c.settle_rms_speed_m_s * 1e3) * 1e-3;
  c.settle_min_time_s = r.get_or("settle.min_time_ms", c.settle_min_time_s * 1e3) * 1e-3;
  c.settle_max_time_s = r.get_or("settle.max_time_ms", c.settle_max_time_s * 1e3) * 1e-3;
  c.dt_s = r.get_or("run.dt_us", c.dt_s / kUm) * kUm;
  c.dt_fraction = r.get_or("run.dt_fraction", c.dt_fraction);
  c.skin_m = r.get_or("run.skin_um", c.skin_m / kUm) * kUm;
  c.skin_max_factor = r.get_or("run.skin_max_factor", c.skin_max_factor);
  c.skin_lookahead_steps = r.get_or("run.skin_lookahead_steps", c.skin_lookahead_steps);
  c.overlap_limit_fraction = r.get_or("run.overlap_limit_fraction", c.overlap_limit_fraction);
  c.rest_rms_speed_m_s = r.get_or("run.rest_rms_speed_mm_s", c.rest_rms_speed_m_s * 1e3) * 1e-3;
  c.rest_max_time_s = r.get_or("run.rest_max_time_ms", c.rest_max_time_s * 1e3) * 1e-3;
  c.pixel_m = r.get_or("output.pixel_um", c.pixel_m / kUm) * kUm;
  c.subsample = r.get_or("output.subsample", c.subsample);
  c.window_m = r.get_or("output.window_mm", c.window_m / kMm) * kMm;
  c.force_sample_s = r.get_or("output.force_sample_us", c.force_sample_s / kUm) * kUm;
  c.snapshot_interval_s =
      r.get_or("output.snapshot_interval_ms", c.snapshot_interval_s * 1e3) * 1e-3;
  c.checkpoint_minutes = r.get_or("output.checkpoint_minutes", c.checkpoint_minutes);
  c.layer_name = r.get_or("output.layer_name", c.layer_name);
  c.window_x_m = mm_pair(r, "output.window_x_mm");
  c.x_range_m = mm_pair(r, "domain.x_range_mm");
  if (auto v = r.get<double>("spreader.start_x_mm")) c.start_x_m = *v * kMm;
  c.initial_file = r.get_or("initial.file", c.initial_file);
  c.initial_units = r.get_or("initial.units", c.initial_units);
  if (!c.initial_file.empty() && !fs::path(c.initial_file).is_absolute() && !file.empty()) {
    c.initial_file = (fs::path(file).parent_path() / c.initial_file).string();
  }
  r.check_unknown();
  return c;
}

SpreadConfig load_spread_config(const std::string& path,
                                const std::optional<std::string>& preset_override) {
  return parse_spread_config(read_config_file(path), path, preset_override);
}

namespace {
/// Numbers converted between SI and the user's units (µm, mm) print as e.g. 2.5000000000000004;
/// 15 significant digits give back the decimal the user wrote. The computed time step keeps
/// its full precision, so a printed config reproduces the run bit for bit.
std::string tidy_numbers(const std::string& toml) {
  std::istringstream in(toml);
  std::string line, out;
  while (std::getline(in, line)) {
    const auto eq = line.find(" = ");
    if (eq != std::string::npos && line.rfind("dt_us", 0) != 0) {
      const std::string v = line.substr(eq + 3);
      double d = 0;
      const auto r = std::from_chars(v.data(), v.data() + v.size(), d);
      if (r.ec == std::errc{} && r.ptr == v.data() + v.size() &&
          v.find_first_of(".eE") != std::string::npos) {
        std::string t = fmt::format("{:.15g}", d);
        if (t.find_first_of(".eEn") == std::string::npos) t += ".0";  // stays a TOML float
        line = line.substr(0, eq + 3) + t;
      }
    }
    out += line + "\n";
  }
  return out;
}

/// The LAMMPS-compatible contact keys, written only when they differ from 4C's defaults (so a
/// default run's configuration text, and the heaps it may reuse, stay as they were).
std::string lammps_contact_keys(const ContactLaw& law) {
  std::string s;
  if (law.tangential.damping_ratio != 1.0)
    s += fmt::format("tangential_damping_ratio = {}\n", law.tangential.damping_ratio);
  if (law.tangential.history_always) s += "tangential_history = \"always\"\n";
  if (law.lever_arm == LeverArm::radius) s += "lever_arm = \"radius\"\n";
  return s;
}

/// The scenario and [hopper] keys, only for the hopper (a heap run's text stays as it was).
std::string hopper_part(const SpreadConfig& c) {
  if (c.scenario != "hopper") return {};
  const HopperConfig& h = c.hopper;
  return fmt::format(
      "\n[hopper]\nslot_width_mm = {}\nheight_mm = {}\nstart_x_mm = {}\n"
      "end_x_mm = {}\ntraverse_mm_s = {}\nrelease_ms = {}\nexit_speed_mm_s = {}\n",
      h.slot_width_m / kMm, h.height_m / kMm, h.start_x_m / kMm, h.end_x_m / kMm,
      h.traverse_m_s * 1e3, h.release_s * 1e3, h.exit_speed_m_s * 1e3);
}

std::string heap_part(const SpreadConfig& c) {
  const auto* a = std::get_if<AdhesionVdWDMT>(&c.law.adhesion);
  std::string rolling = "none";
  double mu_r = 0.07;
  if (const auto* rc = std::get_if<RollingCoulomb>(&c.law.rolling))
    rolling = "coulomb", mu_r = rc->friction;
  if (const auto* rv = std::get_if<RollingViscous>(&c.law.rolling))
    rolling = "viscous", mu_r = rv->friction;
  std::string s = fmt::format(
      "seed = {}\n\n[material]\nname = \"{}\"\ndensity_kg_m3 = {}\n\n"
      "[contact]\nstiffness_n_m = {}\nrestitution = {}\ntension_cutoff = {}\npoisson_ratio = {}\n"
      "friction = {}\nrolling_model = \"{}\"\nrolling_friction = {}\nhamaker_j = {}\n"
      "adhesion_cutoff_um = {}\nvdw_shifted = {}\n{}\n"
      "[particles]\ncount = {}\ndose_layers = {}\ndose_packing_fraction = {}\n"
      "median_radius_um = {}\nsigma = {}\nmin_radius_um = {}\nmax_radius_um = {}\n"
      "cutoff_mode = \"{}\"\n\n"
      "[geometry]\nbed_length_mm = {}\nwidth_mm = {}\ngap_um = {}\nheap_length_mm = {}\n\n"
      "[settle]\nrms_speed_mm_s = {}\nmin_time_ms = {}\nmax_time_ms = {}\n",
      c.seed, c.material, c.density_kg_m3, c.law.normal.stiffness_n_m, c.law.normal.restitution,
      c.law.normal.tension_cutoff, c.law.tangential.poisson_ratio, c.law.tangential.friction,
      rolling, mu_r, a ? a->hamaker_j : 4e-19, a ? a->cutoff_m / kUm : 2.5, a ? a->shifted : true,
      lammps_contact_keys(c.law), c.count, c.dose_layers, c.dose_packing_fraction,
      c.radii.median_m / kUm, c.radii.sigma, c.radii.min_m / kUm, c.radii.max_m / kUm,
      c.radii.mode == CutoffMode::clamp ? "clamp" : "truncate", c.bed_length_m / kMm,
      c.width_m / kMm, c.gap_m / kUm, c.heap_length_m / kMm, c.settle_rms_speed_m_s * 1e3,
      c.settle_min_time_s * 1e3, c.settle_max_time_s * 1e3);
  if (c.scenario == "hopper") s.insert(s.find('\n') + 1, "scenario = \"hopper\"\n");
  return s + hopper_part(c);
}
}  // namespace

std::string SpreadConfig::heap_toml() const {
  return tidy_numbers(heap_part(*this) +
                      fmt::format("\n[run]\ndt_us = {}\nskin_um = {}\nskin_max_factor = {}\n"
                                  "skin_lookahead_steps = {}\n",
                                  time_step_s() / kUm, skin_m / kUm, skin_max_factor,
                                  skin_lookahead_steps));
}

std::string SpreadConfig::to_toml() const {
  std::string s =
      fmt::format("# layerscope dem spread: resolved configuration\npreset = \"{}\"\n", preset);
  std::string h = heap_part(*this);
  // surface energy belongs to [material]
  const std::string key = "density_kg_m3 = ";
  const auto at = h.find('\n', h.find(key));
  h.insert(at + 1, fmt::format("surface_energy_mj_m2 = {}\n", surface_energy_mj_m2));
  s += h;
  s += fmt::format(
      "\n[spreader]\nkind = \"{}\"\ntraverse_mm_s = {}\ndiameter_mm = {}\nfacets = {}\nrpm = {}\n"
      "rotation = \"{}\"\nblade_thickness_um = {}\nblade_edge_radius_um = {}\n"
      "blade_height_mm = {}\n\n"
      "[run]\ndt_us = {}\ndt_fraction = {}\nskin_um = {}\nskin_max_factor = {}\n"
      "skin_lookahead_steps = {}\noverlap_limit_fraction = {}\n"
      "rest_rms_speed_mm_s = {}\n"
      "rest_max_time_ms = {}\n\n"
      "[output]\npixel_um = {}\nsubsample = {}\nwindow_mm = {}\nforce_sample_us = {}\n"
      "snapshot_interval_ms = {}\ncheckpoint_minutes = {}\nlayer_name = \"{}\"\n",
      spreader, traverse_m_s * 1e3, roller_diameter_m / kMm, facets, rpm,
      counter_rotation ? "counter" : "forward", blade_thickness_m / kUm, blade_edge_radius_m / kUm,
      blade_height_m / kMm, time_step_s() / kUm, dt_fraction, skin_m / kUm, skin_max_factor,
      skin_lookahead_steps, overlap_limit_fraction, rest_rms_speed_m_s * 1e3, rest_max_time_s * 1e3,
      pixel_m / kUm, subsample, window_m / kMm, force_sample_s / kUm, snapshot_interval_s * 1e3,
      checkpoint_minutes, layer_name);
  // Keys that are absent by default appear only when set, so default runs keep their text.
  auto pair = [](const std::array<double, 2>& v) {
    return fmt::format("[{}, {}]", v[0] / kMm, v[1] / kMm);
  };
  if (window_x_m) s += fmt::format("window_x_mm = {}\n", pair(*window_x_m));
  if (start_x_m) {
    const auto line_end = s.find('\n', s.find("blade_height_mm = "));
    s.insert(line_end + 1, fmt::format("start_x_mm = {}\n", *start_x_m / kMm));
  }
  if (x_range_m) s += fmt::format("\n[domain]\nx_range_mm = {}\n", pair(*x_range_m));
  if (!initial_file.empty()) {
    s += fmt::format("\n[initial]\nfile = \"{}\"\nunits = \"{}\"\n", initial_file, initial_units);
  }
  return tidy_numbers(s);
}

}  // namespace layerscope::dem
