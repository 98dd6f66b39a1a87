// `layerscope dem repose` and `dem calibrate-repose`: the angle of repose of a poured heap, and the
// surface energy whose simulated angle matches a measured one (docs/dem.md "Angle of repose").
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/dem_run.hpp"
#include "layerscope/dem/repose.hpp"
#include "layerscope/error.hpp"
#include "layerscope/store.hpp"

namespace layerscope::cli {
namespace {

namespace fs = std::filesystem;

struct ReposeCli {
  std::string config, preset, output;
  std::optional<double> surface_energy;
  std::optional<std::uint64_t> seed;
  std::optional<std::size_t> particles;
  bool resume = false, force = false, json = false;
  // calibrate-repose
  double target_deg = 0, sigma_deg = 0;
  std::vector<double> range{0.01, 2.56};
  int steps = 6, seeds = 4;
};

dem::SpreadConfig pour_config(const ReposeCli& o) {
  std::optional<std::string> preset;
  if (!o.preset.empty()) preset = o.preset;
  dem::SpreadConfig c = dem::load_spread_config(o.config, preset);
  if (o.surface_energy) c.surface_energy_mj_m2 = *o.surface_energy;
  if (o.seed) c.seed = *o.seed;
  if (o.particles) c.count = *o.particles, c.dose_layers = 0;
  c = dem::repose_config(c);
  c.resolve();
  return c;
}

/// One pour with the progress line; its checkpoint beside `near` (resumable with --resume).
dem::ReposeRun pour(const dem::SpreadConfig& c, const std::string& near, bool resume) {
  dem::Particles heap;
  const std::string ckpt = near + ".pour.checkpoint.h5";
  run_spread_with_progress(c, dem::pour_options(heap, ckpt, resume));
  std::error_code ec;
  fs::remove(ckpt, ec);
  return dem::measure_pour(c, std::move(heap));
}

std::string angle_line(const dem::ReposeMeasurement& m) {
  return fmt::format(
      "angle of repose {:.2f}° ± {:.2f}° over {} flanks; heap {:.3g} mm high, feet at "
      "{:.3g} and {:.3g} mm from the axis; {} particles",
      m.angle_deg, m.spread_deg, m.angles_deg.size(), m.height_m * 1e3, m.radius_left_m * 1e3,
      m.radius_right_m * 1e3, m.particles);
}

void run_repose_cmd(const ReposeCli& o) {
  if (o.output.empty()) throw ConfigError("dem repose: give -o/--output FILE.h5");
  preflight({o.output}, o.force);
  const dem::SpreadConfig c = pour_config(o);
  const dem::ReposeRun r = pour(c, o.output, o.resume);
  dem::write_repose(o.output, r, o.force, {{"command_line", command_line()}});
  const auto& m = r.angle;
  if (o.json) {
    ordered_json j = {{"layerscope", version_json()},
                      {"output", o.output},
                      {"surface_energy_mj_m2", c.surface_energy_mj_m2},
                      {"seed", c.seed},
                      {"angle_deg", m.angle_deg},
                      {"spread_deg", m.spread_deg},
                      {"flank_angles_deg", m.angles_deg},
                      {"height_m", m.height_m},
                      {"radius_left_m", m.radius_left_m},
                      {"radius_right_m", m.radius_right_m},
                      {"particles", m.particles}};
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << fmt::format("dem repose: {}, γ = {} mJ/m², seed {}\n  {}{}\n  wrote {}\n",
                           c.material, c.surface_energy_mj_m2, c.seed, angle_line(m),
                           r.at_rest ? "" : " (not at rest when settle.max_time_ms ran out)",
                           o.output);
}

struct Point {
  double gamma, angle, spread;
  std::uint64_t seed;
};

/// γ where the piecewise-linear curve θ(ln γ) through `pts` (sorted by γ, made non-decreasing)
/// reaches `theta`; the range's end (and `clamped`) when it does not.
double gamma_at(std::vector<Point> pts, double theta, bool& clamped) {
  std::sort(pts.begin(), pts.end(),
            [](const Point& a, const Point& b) { return a.gamma < b.gamma; });
  for (std::size_t k = 1; k < pts.size(); ++k)
    pts[k].angle = std::max(pts[k].angle, pts[k - 1].angle);
  clamped = false;
  if (theta <= pts.front().angle) return clamped = true, pts.front().gamma;
  if (theta >= pts.back().angle) return clamped = true, pts.back().gamma;
  for (std::size_t k = 1; k < pts.size(); ++k) {
    if (theta <= pts[k].angle) {
      const double a = std::log(pts[k - 1].gamma), b = std::log(pts[k].gamma);
      const double d = pts[k].angle - pts[k - 1].angle;
      const double f = d > 0 ? (theta - pts[k - 1].angle) / d : 0.5;
      return std::exp(a + f * (b - a));
    }
  }
  return pts.back().gamma;
}

void run_calibrate_cmd(const ReposeCli& o) {
  if (o.output.empty()) throw ConfigError("dem calibrate-repose: give -o/--output FILE.json");
  if (o.range.size() != 2 || !(o.range[0] > 0) || !(o.range[1] > o.range[0]))
    throw ConfigError("--range LO,HI: expected 0 < LO < HI (mJ/m²)");
  if (!(o.target_deg > 0 && o.target_deg < 90)) throw ConfigError("--target-deg: expected 0 … 90");
  if (!(o.sigma_deg >= 0)) throw ConfigError("--sigma-deg: expected ≥ 0");
  preflight({o.output}, o.force);
  dem::SpreadConfig base = pour_config(o);
  std::vector<Point> pts;
  auto at = [&](double gamma, std::uint64_t seed) {
    dem::SpreadConfig c = base;
    c.surface_energy_mj_m2 = gamma, c.seed = seed;
    c.resolve();
    const auto m = pour(c, o.output, false).angle;
    spdlog::info("γ = {:.4g} mJ/m², seed {}: {}", gamma, seed, angle_line(m));
    return Point{gamma, m.angle_deg, m.spread_deg, seed};
  };
  // Bracket the target, then bisect in ln γ (one pour each, the configuration's seed).
  Point lo = at(o.range[0], base.seed), hi = at(o.range[1], base.seed);
  pts = {lo, hi};
  if (!(lo.angle <= o.target_deg && o.target_deg <= hi.angle)) {
    throw AnalysisError(fmt::format(
        "dem calibrate-repose: the target {:.2f}° is not between the angles at the range's ends "
        "({:.2f}° at {} and {:.2f}° at {} mJ/m²); widen --range",
        o.target_deg, lo.angle, lo.gamma, hi.angle, hi.gamma));
  }
  for (int k = 0; k < o.steps; ++k) {
    const Point mid = at(std::sqrt(lo.gamma * hi.gamma), base.seed);
    pts.push_back(mid);
    (mid.angle < o.target_deg ? lo : hi) = mid;
  }
  bool clamped = false;
  const double best = gamma_at(pts, o.target_deg, clamped);
  // The simulation's own scatter: the best γ poured at seeds it has not used.
  std::vector<double> scatter;
  for (int s = 1; s <= o.seeds; ++s)
    scatter.push_back(at(best, base.seed + static_cast<std::uint64_t>(s)).angle);
  double mean = 0, var = 0;
  for (const double a : scatter)
    mean += a / static_cast<double>(scatter.size());
  for (const double a : scatter)
    var += (a - mean) * (a - mean);
  const double sim_sd =
      scatter.size() > 1 ? std::sqrt(var / static_cast<double>(scatter.size() - 1)) : 0;
  const double total = std::hypot(o.sigma_deg, sim_sd);
  // The γ at θ ± σ (68 %) and θ ± 1.96 σ (95 %) on the bisection's curve, σ the target's
  // uncertainty combined with the simulation's scatter (the curve is one seed's).
  bool lo_clamped = false, hi_clamped = false, lo95_clamped = false, hi95_clamped = false;
  const double g_lo = gamma_at(pts, o.target_deg - total, lo_clamped);
  const double g_hi = gamma_at(pts, o.target_deg + total, hi_clamped);
  const double g_lo95 = gamma_at(pts, o.target_deg - 1.96 * total, lo95_clamped);
  const double g_hi95 = gamma_at(pts, o.target_deg + 1.96 * total, hi95_clamped);
  ordered_json runs = ordered_json::array();
  for (const auto& p : pts)
    runs.push_back({{"surface_energy_mj_m2", p.gamma},
                    {"seed", p.seed},
                    {"angle_deg", p.angle},
                    {"spread_deg", p.spread}});
  ordered_json j = {{"layerscope", version_json()},
                    {"config", base.to_toml()},
                    {"target_deg", o.target_deg},
                    {"target_sigma_deg", o.sigma_deg},
                    {"surface_energy_mj_m2", best},
                    {"interval_68_mj_m2", {g_lo, g_hi}},
                    {"interval_68_at_range_end", {lo_clamped, hi_clamped}},
                    {"interval_95_mj_m2", {g_lo95, g_hi95}},
                    {"interval_95_at_range_end", {lo95_clamped, hi95_clamped}},
                    {"simulation_scatter_deg", sim_sd},
                    {"scatter_angles_deg", scatter},
                    {"combined_sigma_deg", total},
                    {"runs", runs}};
  write_text_atomically(o.output, o.force, j.dump(2) + "\n");
  std::cout << fmt::format(
      "dem calibrate-repose: target {:.2f}° ± {:.2f}°\n"
      "  surface energy {:.4g} mJ/m²; 68 % interval {}{:.4g} … {}{:.4g}, 95 % {}{:.4g} … {}{:.4g} "
      "mJ/m² (the target's σ combined with the simulation's scatter {:.2f}° over {} seeds: "
      "σ = {:.2f}°)\n"
      "  {} tests; wrote {}\n",
      o.target_deg, o.sigma_deg, best, lo_clamped ? "≤ " : "", g_lo, hi_clamped ? "≥ " : "", g_hi,
      lo95_clamped ? "≤ " : "", g_lo95, hi95_clamped ? "≥ " : "", g_hi95, sim_sd, scatter.size(),
      total, pts.size() + scatter.size(), o.output);
}

void common_options(CLI::App* s, ReposeCli* o) {
  s->add_option("-c,--config", o->config,
                "Spreading configuration (TOML): material, particles, contact, the box "
                "(geometry.heap_length_mm, width_mm) and the span measured (bed_length_mm)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--preset", o->preset, "Defaults: seed (default) or quick");
  s->add_option("--particles", o->particles, "Particle count (overrides the dose)")
      ->check(CLI::Range(1, 20000000));
  s->add_option("--seed", o->seed, "Random seed (particle sizes, sites and jitter)")
      ->check(CLI::NonNegativeNumber);
  s->add_flag("--force", o->force, "Overwrite the output");
}

}  // namespace

void add_dem_repose(CLI::App& dem) {
  auto o = std::make_shared<ReposeCli>();
  auto* r = dem.add_subcommand(
      "repose",
      "Angle of repose: settle the dose in the heap box, remove both walls, let it collapse onto "
      "the plate and fit the flanks of the ridge (one HDF5 file: particles, profile, angles)");
  common_options(r, o.get());
  r->add_option("-o,--output", o->output, "Output HDF5 file");
  r->add_option("--surface-energy-mj-m2", o->surface_energy, "Surface energy γ (mJ/m²; 0: none)")
      ->check(CLI::NonNegativeNumber);
  r->add_flag("--resume", o->resume, "Continue an interrupted settling from its checkpoint");
  r->add_flag("--json", o->json, "Print the result as JSON");
  r->callback([o] { run_repose_cmd(*o); });

  auto k = std::make_shared<ReposeCli>();
  auto* c = dem.add_subcommand(
      "calibrate-repose",
      "The surface energy whose simulated angle of repose matches a measured one: tests at the "
      "range's ends, bisection in ln γ, the simulation's scatter over unseen seeds at the result, "
      "and the interval implied by the target's σ and that scatter (JSON)");
  common_options(c, k.get());
  c->add_option("-o,--output", k->output, "Output JSON file (every pour and the result)");
  c->add_option("--target-deg", k->target_deg, "Measured angle of repose (degrees)")->required();
  c->add_option("--sigma-deg", k->sigma_deg, "Its standard uncertainty (degrees)")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--range", k->range, "Surface energies bracketing the answer, LO,HI (mJ/m²)")
      ->delimiter(',')
      ->expected(2);
  c->add_option("--steps", k->steps, "Bisection steps (one test each)")->check(CLI::Range(1, 20));
  c->add_option("--seeds", k->seeds, "Tests at the result with unseen seeds (its scatter)")
      ->check(CLI::Range(0, 20));
  c->callback([k] { run_calibrate_cmd(*k); });
}

}  // namespace layerscope::cli
