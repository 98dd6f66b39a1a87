// `layerscope xray budget` (systematic-uncertainty budget of the model's assumed inputs) and
// `layerscope xray calibrate` (fit assumed inputs to a step wedge).
#include <fmt/format.h>

#include <cmath>
#include <iostream>
#include <memory>

#include "commands/common.hpp"
#include "commands/xray_commands.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/figure.hpp"
#include "layerscope/xray/budget.hpp"
#include "layerscope/xray/calibrate.hpp"

namespace layerscope::cli {
namespace {

using namespace layerscope::xray;

struct BudgetOptions {
  std::string config, output, figure;
  std::vector<double> depths = {0, 25, 50, 100, 200};
  std::size_t lhs_samples = 64;
  std::uint64_t seed = 1;
  bool force = false;
};

/// Long CSV: one row per input and depth, then the combined rows (input = combined_standard,
/// rss_bound, lhs_worst).
std::string budget_csv(const Budget& b) {
  std::string s = join_csv({"input", "unit", "nominal", "lo", "hi", "origin", "depth_um",
                            "shift_lo_um", "shift_hi_um", "sensitivity_um_per_unit", "standard_um",
                            "bound_um", "bound_fraction_of_depth"});
  auto fraction = [](double v, double d) { return d > 0 ? format_number(v / d) : std::string(); };
  for (const auto& l : b.lines) {
    const auto& in = l.input;
    for (std::size_t k = 0; k < b.depths_um.size(); ++k) {
      const double d = b.depths_um[k];
      s += join_csv({in.key, in.unit, format_number(in.nominal), format_number(in.lo),
                     format_number(in.hi), in.origin, format_number(d),
                     format_number(l.shift_lo_um[k]), format_number(l.shift_hi_um[k]),
                     format_number(l.sensitivity_um_per_unit[k]), format_number(l.standard_um[k]),
                     format_number(l.bound_um[k]), fraction(l.bound_um[k], d)});
    }
  }
  const std::pair<const char*, const std::vector<double>*> combined[] = {
      {"combined_standard", &b.combined_standard_um},
      {"rss_bound", &b.rss_bound_um},
      {"lhs_worst", &b.lhs_worst_um}};
  for (const auto& [name, v] : combined) {
    for (std::size_t k = 0; k < b.depths_um.size(); ++k) {
      const double d = b.depths_um[k];
      const bool standard = std::string(name) == "combined_standard";
      s += join_csv({name, "um", "", "", "", fmt::format("{} samples", b.lhs_samples),
                     format_number(d), "", "", "", standard ? format_number((*v)[k]) : "",
                     standard ? "" : format_number((*v)[k]), fraction((*v)[k], d)});
    }
  }
  return s;
}

std::string budget_table(const Budget& b, const std::string& config) {
  std::string s = fmt::format(
      "Systematic budget of {}: depth error bound (µm) of each input over its range, at each "
      "depth\n{:<30} {:>22} {:>6}",
      config, "input", "range", "unit");
  for (double d : b.depths_um)
    s += fmt::format(" {:>8}", fmt::format("{} µm", d));
  s += "\n";
  for (const auto& l : b.lines) {
    s += fmt::format("{:<30} {:>22} {:>6}", l.input.key,
                     fmt::format("{} .. {}", format_significant(l.input.lo, 4),
                                 format_significant(l.input.hi, 4)),
                     l.input.unit.substr(0, 6));
    for (double v : l.bound_um)
      s += fmt::format(" {:>8}", format_significant(v, 3));
    s += "\n";
  }
  auto row = [&](const std::string& name, const std::vector<double>& v) {
    s += fmt::format("{:<60}", name);
    for (double x : v)
      s += fmt::format(" {:>8}", format_significant(x, 3));
    s += "\n";
  };
  row("combined standard uncertainty sqrt(sum u_i^2)", b.combined_standard_um);
  row("one-at-a-time bound sqrt(sum b_i^2)", b.rss_bound_um);
  row(fmt::format("Latin-hypercube worst case ({} samples)", b.lhs_samples), b.lhs_worst_um);
  return s;
}

reports::LineFigure budget_figure(const Budget& b, const std::string& config) {
  reports::LineFigure f;
  f.title = "systematic depth error of each assumed input";
  f.x_label = "effective depth (µm)";
  f.y_label = "depth error bound (µm)";
  for (const auto& l : b.lines) {
    reports::Series s;
    s.label = l.input.key;
    s.x = b.depths_um;
    s.y = l.bound_um;
    s.markers = true;
    f.series.push_back(s);
  }
  reports::Series rss;
  rss.label = "one-at-a-time bound (RSS)";
  rss.x = b.depths_um;
  rss.y = b.rss_bound_um;
  rss.dashed = true;
  f.series.push_back(rss);
  f.notes.push_back("config: " + config);
  return f;
}

void run_budget(const BudgetOptions& o) {
  preflight({o.output, o.figure}, o.force);
  const auto c = load_xray_config(o.config);
  const Budget b = systematic_budget(c, o.depths, o.lhs_samples, o.seed);
  std::cout << budget_table(b, o.config);
  if (!o.output.empty()) emit(o.output, o.force, xray_csv_preamble(c) + budget_csv(b));
  if (!o.figure.empty()) reports::render_line_figure(budget_figure(b, o.config), o.figure, o.force);
}

struct CalibrateOptions {
  std::string config, wedge, output;
  std::vector<std::string> fit = {"source.take_off_angle_deg", "filter.al_um"};
  bool force = false;
};

void run_calibrate(const CalibrateOptions& o) {
  preflight({o.output}, o.force);
  const auto c = load_xray_config(o.config);
  const auto wedge = read_step_wedge(o.wedge);
  const Calibration r = calibrate(c, wedge, o.fit);
  std::cout << fmt::format("calibration of {} against {} ({} points): {} after {} iterations\n",
                           o.config, o.wedge, wedge.size(),
                           r.converged ? "converged" : "NOT converged", r.iterations);
  for (std::size_t i = 0; i < r.keys.size(); ++i)
    std::cout << fmt::format("  {:<28} {:>12} ± {:<10} (start {})\n", r.keys[i],
                             format_significant(r.value[i], 6), format_significant(r.sd[i], 3),
                             format_significant(r.start[i], 6));
  const std::size_t p = r.keys.size();
  for (std::size_t i = 0; i < p; ++i)
    for (std::size_t j = i + 1; j < p; ++j) {
      const double rho = r.covariance[i * p + j] / (r.sd[i] * r.sd[j]);
      std::cout << fmt::format("  correlation {} / {}: {}\n", r.keys[i], r.keys[j],
                               format_significant(rho, 6));
      if (std::abs(rho) > 0.99)
        std::cerr << fmt::format(
            "layerscope: warning: {} and {} are nearly degenerate (correlation {}): the ± are "
            "the linearised covariance and understate a curved valley; fix one of them, or "
            "measure a second wedge material\n",
            r.keys[i], r.keys[j], format_significant(rho, 4));
    }
  std::cout << fmt::format("  chi2 = {} for {} degrees of freedom (chi2/dof = {})\n",
                           format_significant(r.chi2, 5), r.dof,
                           format_significant(r.chi2 / static_cast<double>(r.dof), 4));
  std::cout << "  thickness_um  transmission  residual/sigma\n";
  for (std::size_t i = 0; i < wedge.size(); ++i)
    std::cout << fmt::format(
        "  {:>12} {:>13} {:>15}\n", format_significant(wedge[i].thickness_um, 5),
        format_significant(wedge[i].transmission, 6), format_significant(r.residual[i], 3));
  if (!o.output.empty()) {
    std::string toml = fmt::format("# fitted by `{}`: ", command_line());
    for (std::size_t i = 0; i < p; ++i)
      toml += fmt::format("{}{} = {} ± {}", i ? ", " : "", r.keys[i], r.value[i], r.sd[i]);
    toml += fmt::format("; chi2/dof = {}\n", r.chi2 / static_cast<double>(r.dof));
    emit(o.output, o.force, toml + r.fitted.to_toml());
  }
  if (!r.converged) throw AnalysisError("calibrate: the fit did not converge in 200 iterations");
}

}  // namespace

void add_xray_budget(CLI::App& xr) {
  auto o = std::make_shared<BudgetOptions>();
  auto* s = xr.add_subcommand(
      "budget",
      "Systematic-uncertainty budget: the depth error each assumed input of the forward model "
      "causes over its range, combined (GUM: range, sensitivity, contribution)");
  s->add_option("-c,--config", o->config, "X-ray configuration (TOML; ranges from [uncertainty])")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--depths", o->depths, "Effective depths (µm) at which to evaluate")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 1e5))
      ->capture_default_str();
  s->add_option("-o,--output", o->output, "Budget CSV (one row per input and depth)");
  s->add_option("--figure", o->figure, "Figure (PNG/SVG/PDF): error bound against depth");
  s->add_option("--lhs-samples", o->lhs_samples, "Latin-hypercube sample size")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  s->add_option("--seed", o->seed, "Seed of the Latin-hypercube sample")->capture_default_str();
  s->add_flag("--force", o->force, "Overwrite existing outputs");
  s->callback([o] { run_budget(*o); });
}

void add_xray_calibrate(CLI::App& xr) {
  auto o = std::make_shared<CalibrateOptions>();
  auto* s = xr.add_subcommand(
      "calibrate",
      "Fit assumed inputs (default: take-off angle and an effective Al filter) to transmissions "
      "measured through known thicknesses of the powder alloy (least squares, GSL)");
  s->add_option("-c,--config", o->config, "X-ray configuration (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--step-wedge", o->wedge, "CSV: thickness_um,transmission,sigma")
      ->required()
      ->check(CLI::ExistingFile);
  s->add_option("--fit", o->fit,
                "Parameters to fit: budget inputs (e.g. source.take_off_angle_deg, "
                "detector.thickness_um) or filter.al_um")
      ->delimiter(',')
      ->capture_default_str();
  s->add_option("-o,--output", o->output, "Write the fitted configuration (TOML)");
  s->add_flag("--force", o->force, "Overwrite an existing output");
  s->callback([o] { run_calibrate(*o); });
}

}  // namespace layerscope::cli
