#include "layerscope/xray/budget.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "layerscope/error.hpp"
#include "layerscope/xray/forward_model.hpp"

namespace layerscope::xray {
namespace {

/// Default ranges where the configuration's [uncertainty] gives none: the [A] inputs (not stated
/// for the seed's instrument) and the densities and platform thickness (tolerances).
struct DefaultRange {
  const char* key;
  double lo_rel, hi_rel;  ///< factors of the nominal value (abs_lo/abs_hi when both are 0)
  double abs_lo, abs_hi;
  const char* unit;
  const char* reason;
};
constexpr DefaultRange kDefaults[] = {
    {"source.take_off_angle_deg", 0, 0, 15.0, 35.0, "deg",
     "[A] not in the tube's data sheet; microfocus tubes are built with 15-35 deg"},
    {"source.window.thickness_um", 0.75, 1.5, 0, 0, "um",
     "[A] Be exit windows of microfocus tubes are 150-300 um"},
    {"source.air_path_mm", 0, 0, 0.0, 500.0, "mm",
     "[A] air between tube and detector, not modelled by default; up to 500 mm in a cabinet"},
    {"detector.thickness_um", 2.0 / 3.0, 4.0 / 3.0, 0, 0, "um",
     "[A] CsI(Tl) thickness not stated for the panel; 400-800 um is the range of such panels"},
    {"detector.density_g_cm3", 0.98, 1.0, 0, 0, "g/cm3",
     "columnar CsI fills 98-100 % of its volume"},
    {"platform.thickness_um", 0.975, 1.025, 0, 0, "um", "machining tolerance +/-2.5 %"},
    {"platform.density_g_cm3", 0.995, 1.005, 0, 0, "g/cm3", "alloy density +/-0.5 %"},
    {"powder.density_g_cm3", 0.995, 1.005, 0, 0, "g/cm3", "alloy density +/-0.5 %"},
};

const char* unit_of(const std::string& key) {
  for (const auto& d : kDefaults)
    if (key == d.key) return d.unit;
  return "mass fraction";
}

Material& material_of(XrayConfig& c, const std::string& side) {
  return side == "platform" ? c.platform.material : c.powder;
}

/// Sets element `symbol`'s mass fraction to w, the others scaled by (1 − w)/(1 − w₀).
void set_fraction(Material& m, const std::string& where, const std::string& symbol, double w) {
  auto it = std::find_if(m.elements.begin(), m.elements.end(),
                         [&](const ElementFraction& e) { return e.symbol == symbol; });
  const double w0 = it == m.elements.end() ? 0.0 : it->mass_fraction;
  if (it == m.elements.end() && w == 0.0) return;
  if (!(w >= 0.0 && w < 1.0))
    throw ConfigError(fmt::format("{}: mass fraction {} is outside [0, 1)", where, w));
  const double scale = (1.0 - w) / (1.0 - w0);
  for (auto& e : m.elements)
    e.mass_fraction *= scale;
  if (it == m.elements.end())
    m.elements.push_back({symbol, atomic_number(where, symbol), w});
  else
    it->mass_fraction = w;
  m.elements.erase(std::remove_if(m.elements.begin(), m.elements.end(),
                                  [](const ElementFraction& e) { return e.mass_fraction <= 0; }),
                   m.elements.end());
}

/// Solves R_p(t) = target for t by Newton's method from `guess` (R_p falls strictly).
double invert_exactly(const ForwardModel& m, double target, double guess) {
  double t = guess;
  for (int it = 0; it < 100; ++it) {
    const double f = m.transmission(t) - target;
    const double step = f / m.dtransmission_dt(t);
    t -= step;
    if (std::abs(step) < 1e-10) return t;
  }
  throw AnalysisError(fmt::format("budget: the depth for T = {} did not converge", target));
}

ForwardModel model_of(const XrayConfig& c) {
  return ForwardModel(beam_spectrum(c), c.detector, c.powder);
}

}  // namespace

double config_value(const XrayConfig& c, const std::string& key) {
  if (key == "source.take_off_angle_deg") return c.tube.take_off_angle_deg;
  if (key == "source.air_path_mm") return c.air_path_mm;
  if (key == "source.window.thickness_um") return c.window.thickness_um;
  if (key == "detector.thickness_um") return c.detector.thickness_um;
  if (key == "detector.density_g_cm3") return c.detector.scintillator.density_g_cm3;
  if (key == "platform.thickness_um") return c.platform.thickness_um;
  if (key == "platform.density_g_cm3") return c.platform.material.density_g_cm3;
  if (key == "powder.density_g_cm3") return c.powder.density_g_cm3;
  for (const char* side : {"platform", "powder"}) {
    const std::string prefix = std::string(side) + ".composition.";
    if (key.rfind(prefix, 0) == 0) {
      const std::string sym = key.substr(prefix.size());
      const Material& m = side[1] == 'l' ? c.platform.material : c.powder;
      for (const auto& e : m.elements)
        if (e.symbol == sym) return e.mass_fraction;
      atomic_number(key, sym);  // an unknown symbol is an error naming the key
      return 0.0;
    }
  }
  throw ConfigError(fmt::format(
      "'uncertainty.{}' is not an input the budget can vary; known: source.take_off_angle_deg, "
      "source.air_path_mm, source.window.thickness_um, detector.thickness_um, "
      "detector.density_g_cm3, platform.thickness_um, platform.density_g_cm3, "
      "powder.density_g_cm3, platform.composition.<El>, powder.composition.<El>",
      key));
}

XrayConfig with_input(const XrayConfig& c0, const std::string& key, double v) {
  XrayConfig c = c0;
  config_value(c, key);  // refuses an unknown key
  if (key == "source.take_off_angle_deg") c.tube.take_off_angle_deg = v;
  if (key == "source.air_path_mm") c.air_path_mm = v;
  if (key == "source.window.thickness_um") c.window.thickness_um = v;
  if (key == "detector.thickness_um") c.detector.thickness_um = v;
  if (key == "detector.density_g_cm3") c.detector.scintillator.density_g_cm3 = v;
  if (key == "platform.thickness_um") c.platform.thickness_um = v;
  if (key == "platform.density_g_cm3") c.platform.material.density_g_cm3 = v;
  if (key == "powder.density_g_cm3") c.powder.density_g_cm3 = v;
  for (const char* side : {"platform", "powder"}) {
    const std::string prefix = std::string(side) + ".composition.";
    if (key.rfind(prefix, 0) == 0)
      set_fraction(material_of(c, side), "uncertainty." + key, key.substr(prefix.size()), v);
  }
  return c;
}

std::vector<BudgetInput> budget_inputs(const XrayConfig& c) {
  std::vector<BudgetInput> in;
  for (const auto& r : c.uncertainty)
    in.push_back(
        {r.key, config_value(c, r.key), r.lo, r.hi, unit_of(r.key), "config [uncertainty]"});
  for (const auto& d : kDefaults) {
    const bool given =
        std::any_of(in.begin(), in.end(), [&](const auto& b) { return b.key == d.key; });
    if (given) continue;
    const double nom = config_value(c, d.key);
    const bool relative = d.lo_rel > 0 || d.hi_rel > 0;
    BudgetInput b{
        d.key,  nom,     relative ? nom * d.lo_rel : d.abs_lo, relative ? nom * d.hi_rel : d.abs_hi,
        d.unit, d.reason};
    if (!(b.lo <= nom && nom <= b.hi)) {  // a nominal outside the generic range: centre on it
      const double half = 0.5 * (b.hi - b.lo);
      b.lo = std::max(0.0, nom - half);
      b.hi = nom + half;
    }
    in.push_back(b);
  }
  return in;
}

std::vector<double> depth_shifts(const XrayConfig& nominal, const XrayConfig& perturbed,
                                 const std::vector<double>& depths) {
  const ForwardModel m0 = model_of(nominal), mp = model_of(perturbed);
  std::vector<double> out;
  for (double d : depths)  // R(0) = 1 for every model (the weights are normalised): δ(0) = 0
    out.push_back(d == 0 ? 0.0 : invert_exactly(mp, m0.transmission(d), d) - d);
  return out;
}

Budget systematic_budget(const XrayConfig& c, const std::vector<double>& depths,
                         std::size_t lhs_samples, std::uint64_t seed) {
  if (depths.empty()) throw ConfigError("budget: no depth given");
  for (double d : depths)
    if (!(d >= 0 && d < c.inversion.depth_max_um))
      throw ConfigError(
          fmt::format("budget: depth {} um is outside [0, inversion.depth_max_um = {})", d,
                      c.inversion.depth_max_um));
  if (lhs_samples < 2 || lhs_samples > 100000)
    throw ConfigError(
        fmt::format("budget: {} Latin-hypercube samples; expected 2..100000", lhs_samples));
  Budget b;
  b.depths_um = depths;
  b.lhs_samples = lhs_samples;
  b.seed = seed;
  const std::size_t n = depths.size();
  b.combined_standard_um.assign(n, 0.0);
  b.rss_bound_um.assign(n, 0.0);
  const auto inputs = budget_inputs(c);
  for (const auto& in : inputs) {
    BudgetLine l;
    l.input = in;
    l.shift_lo_um = depth_shifts(c, with_input(c, in.key, in.lo), depths);
    l.shift_hi_um = depth_shifts(c, with_input(c, in.key, in.hi), depths);
    const double width = in.hi - in.lo;
    for (std::size_t k = 0; k < n; ++k) {
      const double sens = width > 0 ? (l.shift_hi_um[k] - l.shift_lo_um[k]) / width : 0.0;
      l.sensitivity_um_per_unit.push_back(sens);
      l.standard_um.push_back(std::abs(sens) * width / std::sqrt(12.0));
      l.bound_um.push_back(std::max(std::abs(l.shift_lo_um[k]), std::abs(l.shift_hi_um[k])));
      b.combined_standard_um[k] += l.standard_um[k] * l.standard_um[k];
      b.rss_bound_um[k] += l.bound_um[k] * l.bound_um[k];
    }
    b.lines.push_back(std::move(l));
  }
  for (std::size_t k = 0; k < n; ++k) {
    b.combined_standard_um[k] = std::sqrt(b.combined_standard_um[k]);
    b.rss_bound_um[k] = std::sqrt(b.rss_bound_um[k]);
  }
  auto largest = [](const BudgetLine& l) {
    return *std::max_element(l.bound_um.begin(), l.bound_um.end());
  };
  std::stable_sort(b.lines.begin(), b.lines.end(),
                   [&](const auto& x, const auto& y) { return largest(x) > largest(y); });

  // Latin hypercube: input i takes stratum π_i(s) of N for sample s, uniformly inside it.
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<std::vector<std::size_t>> strata(inputs.size());
  for (auto& p : strata) {
    p.resize(lhs_samples);
    std::iota(p.begin(), p.end(), 0);
    std::shuffle(p.begin(), p.end(), rng);
  }
  b.lhs_worst_um.assign(n, 0.0);
  for (std::size_t s = 0; s < lhs_samples; ++s) {
    XrayConfig p = c;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      const double f =
          (static_cast<double>(strata[i][s]) + u01(rng)) / static_cast<double>(lhs_samples);
      p = with_input(p, inputs[i].key, inputs[i].lo + f * (inputs[i].hi - inputs[i].lo));
    }
    const auto shift = depth_shifts(c, p, depths);
    for (std::size_t k = 0; k < n; ++k)
      b.lhs_worst_um[k] = std::max(b.lhs_worst_um[k], std::abs(shift[k]));
  }
  return b;
}

Budget add_systematic_grid(const XrayConfig& c, LayerMap& m, std::size_t points) {
  double tmax = 0;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index k = 0; k < m.cols(); ++k)
      if (m.is_valid(r, k)) tmax = std::max(tmax, std::abs(static_cast<double>(m.depth_um(r, k))));
  tmax = std::clamp(tmax, 1.0, 0.99 * c.inversion.depth_max_um);
  std::vector<double> depths;
  for (std::size_t i = 0; i < points; ++i)
    depths.push_back(tmax * static_cast<double>(i) / static_cast<double>(points - 1));
  Budget b = systematic_budget(c, depths, 2);
  m.systematic_um = DepthGrid::Zero(m.rows(), m.cols());
  const double step = depths[1];
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index k = 0; k < m.cols(); ++k) {
      const double t = std::min(std::abs(static_cast<double>(m.depth_um(r, k))), tmax);
      if (!std::isfinite(t)) continue;
      const auto i = std::min(points - 2, static_cast<std::size_t>(t / step));
      const double f = t / step - static_cast<double>(i);
      (*m.systematic_um)(r, k) =
          static_cast<float>(b.rss_bound_um[i] * (1 - f) + b.rss_bound_um[i + 1] * f);
    }
  }
  return b;
}

}  // namespace layerscope::xray
