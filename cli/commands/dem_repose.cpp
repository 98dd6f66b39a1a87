// `layerscope dem repose` and `dem calibrate-repose`: the angle of repose of a poured heap, and the
// surface energy whose simulated angle matches a measured one (docs/dem.md "Angle of repose").
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/dem_run.hpp"
#include "layerscope/dem/repose.hpp"
#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/studies/sweep.hpp"

namespace layerscope::cli {
namespace {

namespace fs = std::filesystem;

struct ReposeCli {
  std::string config, preset, output, sweep;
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

/// The tests a calibration rests on: the curve θ(γ) it inverts and the simulation's scatter.
struct Calibration {
  std::vector<Point> curve;  ///< one angle per γ (one seed's, or the mean over seeds)
  std::vector<Point> runs;   ///< every test
  double scatter_sd = 0;     ///< sample std of one test's angle at a given γ (degrees)
  std::vector<double> scatter_angles;
  double curve_sd = 0;  ///< std of the curve's angles: scatter_sd / √(seeds per point)
  ordered_json source;  ///< how the tests were run
};

void check_target(const ReposeCli& o) {
  if (!(o.target_deg > 0 && o.target_deg < 90)) throw ConfigError("--target-deg: expected 0 … 90");
  if (!(o.sigma_deg >= 0)) throw ConfigError("--sigma-deg: expected ≥ 0");
}

/// In this process: the range's ends, bisection in ln γ at the configuration's seed, then the
/// scatter over `seeds` unseen seeds at the result.
Calibration calibrate_here(const ReposeCli& o) {
  if (o.range.size() != 2 || !(o.range[0] > 0) || !(o.range[1] > o.range[0]))
    throw ConfigError("--range LO,HI: expected 0 < LO < HI (mJ/m²)");
  const dem::SpreadConfig base = pour_config(o);
  auto at = [&](double gamma, std::uint64_t seed) {
    dem::SpreadConfig c = base;
    c.surface_energy_mj_m2 = gamma, c.seed = seed;
    c.resolve();
    const auto m = pour(c, o.output, false).angle;
    spdlog::info("γ = {:.4g} mJ/m², seed {}: {}", gamma, seed, angle_line(m));
    return Point{gamma, m.angle_deg, m.spread_deg, seed};
  };
  Calibration cal;
  Point lo = at(o.range[0], base.seed), hi = at(o.range[1], base.seed);
  cal.curve = {lo, hi};
  if (!(lo.angle <= o.target_deg && o.target_deg <= hi.angle)) {
    throw AnalysisError(fmt::format(
        "dem calibrate-repose: the target {:.2f}° is not between the angles at the range's ends "
        "({:.2f}° at {} and {:.2f}° at {} mJ/m²); widen --range",
        o.target_deg, lo.angle, lo.gamma, hi.angle, hi.gamma));
  }
  for (int k = 0; k < o.steps; ++k) {
    const Point mid = at(std::sqrt(lo.gamma * hi.gamma), base.seed);
    cal.curve.push_back(mid);
    (mid.angle < o.target_deg ? lo : hi) = mid;
  }
  cal.runs = cal.curve;
  bool clamped = false;
  const double best = gamma_at(cal.curve, o.target_deg, clamped);
  for (int s = 1; s <= o.seeds; ++s) {
    cal.runs.push_back(at(best, base.seed + static_cast<std::uint64_t>(s)));
    cal.scatter_angles.push_back(cal.runs.back().angle);
  }
  const auto n = static_cast<double>(cal.scatter_angles.size());
  double mean = 0, var = 0;
  for (const double a : cal.scatter_angles)
    mean += a / n;
  for (const double a : cal.scatter_angles)
    var += (a - mean) * (a - mean);
  cal.scatter_sd = n > 1 ? std::sqrt(var / (n - 1)) : 0;
  cal.curve_sd = cal.scatter_sd;  // the curve is one seed's
  cal.source = {{"config", base.to_toml()}, {"method", "bisection in ln γ, one seed"}};
  return cal;
}

/// From a repose sweep (`sweep plan` of a manifest with kind = "repose"): the mean angle per γ
/// over the members' seeds, the scatter pooled over the γ with two or more members.
Calibration calibrate_from_sweep(const ReposeCli& o) {
  const studies::SweepPlan plan = studies::read_sweep_plan(o.sweep);
  if (plan.kind != studies::MemberKind::repose)
    throw ConfigError(fmt::format(
        "{}: not an angle-of-repose sweep (its manifest needs kind = \"repose\")", o.sweep));
  Calibration cal;
  std::map<double, std::vector<Point>> by_gamma;
  std::vector<std::string> not_done;
  for (const auto& m : plan.members) {
    const auto s = studies::member_status(o.sweep, m);
    if (s.state != studies::MemberState::done) {
      not_done.push_back(m.id + " (" + studies::state_name(s.state) + ")");
      continue;
    }
    const auto r = dem::read_repose(studies::member_output(o.sweep, m).string());
    const Point p{m.config.surface_energy_mj_m2, r.angle_deg, r.spread_deg, m.config.seed};
    cal.runs.push_back(p);
    by_gamma[p.gamma].push_back(p);
  }
  if (!not_done.empty())
    throw AnalysisError(
        fmt::format("{}: {} of {} members are not done: {}; run them first "
                    "('sweep run', 'sweep slurm', 'sweep parallel')",
                    o.sweep, not_done.size(), plan.members.size(), fmt::join(not_done, ", ")));
  if (by_gamma.size() < 2 || !(by_gamma.begin()->first > 0))
    throw ConfigError(
        fmt::format("{}: the sweep needs two or more surface energies above 0 "
                    "(an axis \"material.surface_energy_mj_m2\"); it has {}",
                    o.sweep, by_gamma.size()));
  double ss = 0, dof = 0;
  std::size_t per_point = 0;
  for (const auto& [g, pts] : by_gamma) {
    const auto n = static_cast<double>(pts.size());
    double mean = 0;
    for (const auto& p : pts)
      mean += p.angle / n;
    for (const auto& p : pts)
      ss += (p.angle - mean) * (p.angle - mean);
    dof += n - 1;
    per_point = per_point == 0 ? pts.size() : std::min(per_point, pts.size());
    cal.curve.push_back(Point{g, mean, 0, 0});
  }
  if (dof > 0) {
    cal.scatter_sd = std::sqrt(ss / dof);
  } else {
    spdlog::warn(
        "{}: one seed per surface energy: the simulation's scatter is unknown (taken as 0)",
        o.sweep);
  }
  cal.curve_sd = cal.scatter_sd / std::sqrt(static_cast<double>(per_point));
  cal.source = {{"sweep", fs::absolute(o.sweep).lexically_normal().string()},
                {"method", fmt::format("monotone piecewise-linear θ(ln γ) through the mean over "
                                       "{} or more seeds per γ",
                                       per_point)},
                {"surface_energies_mj_m2", by_gamma.size()},
                {"seeds_per_point", per_point}};
  return cal;
}

/// The γ at the target and at θ ± σ (68 %) and θ ± 1.96 σ (95 %) on the curve, σ the target's
/// uncertainty combined with the curve's (√(σ_target² + σ_curve²)); the JSON and the summary.
void report_calibration(const ReposeCli& o, const Calibration& cal) {
  bool clamped = false;
  const double best = gamma_at(cal.curve, o.target_deg, clamped);
  const double total = std::hypot(o.sigma_deg, cal.curve_sd);
  bool lo_clamped = false, hi_clamped = false, lo95_clamped = false, hi95_clamped = false;
  const double g_lo = gamma_at(cal.curve, o.target_deg - total, lo_clamped);
  const double g_hi = gamma_at(cal.curve, o.target_deg + total, hi_clamped);
  const double g_lo95 = gamma_at(cal.curve, o.target_deg - 1.96 * total, lo95_clamped);
  const double g_hi95 = gamma_at(cal.curve, o.target_deg + 1.96 * total, hi95_clamped);
  const auto points = [](const std::vector<Point>& pts, bool with_seed) {
    ordered_json a = ordered_json::array();
    for (const auto& p : pts) {
      ordered_json e = {{"surface_energy_mj_m2", p.gamma}, {"angle_deg", p.angle}};
      if (with_seed) e["seed"] = p.seed, e["spread_deg"] = p.spread;
      a.push_back(e);
    }
    return a;
  };
  ordered_json j = {{"layerscope", version_json()},
                    {"source", cal.source},
                    {"target_deg", o.target_deg},
                    {"target_sigma_deg", o.sigma_deg},
                    {"surface_energy_mj_m2", best},
                    {"at_range_end", clamped},
                    {"interval_68_mj_m2", {g_lo, g_hi}},
                    {"interval_68_at_range_end", {lo_clamped, hi_clamped}},
                    {"interval_95_mj_m2", {g_lo95, g_hi95}},
                    {"interval_95_at_range_end", {lo95_clamped, hi95_clamped}},
                    {"simulation_scatter_deg", cal.scatter_sd},
                    {"scatter_angles_deg", cal.scatter_angles},
                    {"curve_sigma_deg", cal.curve_sd},
                    {"combined_sigma_deg", total},
                    {"curve", points(cal.curve, false)},
                    {"runs", points(cal.runs, true)}};
  write_text_atomically(o.output, o.force, j.dump(2) + "\n");
  std::cout << fmt::format(
      "dem calibrate-repose: target {:.2f}° ± {:.2f}°\n"
      "  surface energy {}{:.4g} mJ/m²; 68 % interval {}{:.4g} … {}{:.4g}, 95 % {}{:.4g} … "
      "{}{:.4g} mJ/m² (the target's σ combined with the curve's {:.2f}°, from the simulation's "
      "scatter {:.2f}°: σ = {:.2f}°)\n"
      "  {} tests; wrote {}\n",
      o.target_deg, o.sigma_deg, clamped ? "at the range's end, " : "", best,
      lo_clamped ? "≤ " : "", g_lo, hi_clamped ? "≥ " : "", g_hi, lo95_clamped ? "≤ " : "", g_lo95,
      hi95_clamped ? "≥ " : "", g_hi95, cal.curve_sd, cal.scatter_sd, total, cal.runs.size(),
      o.output);
}

void run_calibrate_cmd(const ReposeCli& o) {
  if (o.output.empty()) throw ConfigError("dem calibrate-repose: give -o/--output FILE.json");
  if (o.config.empty() == o.sweep.empty())
    throw ConfigError("dem calibrate-repose: give either -c/--config or --sweep DIR");
  check_target(o);
  preflight({o.output}, o.force);
  report_calibration(o, o.sweep.empty() ? calibrate_here(o) : calibrate_from_sweep(o));
}

void common_options(CLI::App* s, ReposeCli* o, bool config_required) {
  auto* c = s->add_option("-c,--config", o->config,
                          "Spreading configuration (TOML): material, particles, contact, the box "
                          "(geometry.heap_length_mm, width_mm) and the span measured "
                          "(bed_length_mm)")
                ->check(CLI::ExistingFile);
  if (config_required) c->required();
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
  common_options(r, o.get(), true);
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
      "range's ends, bisection in ln γ, the simulation's scatter over unseen seeds at the result "
      "(or, with --sweep, the members of a repose sweep), and the interval implied by the "
      "target's σ and that scatter (JSON)");
  common_options(c, k.get(), false);
  c->add_option("--sweep", k->sweep,
                "Instead of -c: fit the members of an angle-of-repose sweep (kind = \"repose\", "
                "run on any sweep engine): the mean angle per surface energy over its seeds")
      ->check(CLI::ExistingDirectory);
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
