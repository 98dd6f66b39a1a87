#include "layerscope/xray/spectrum.hpp"

#include <fmt/format.h>
#include <gsl/gsl_sf_dawson.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "layerscope/error.hpp"

namespace layerscope::xray {

double Spectrum::total() const {
  double t = 0.0;
  for (double w : weight)
    t += w;
  return t;
}

double tucker_c_tw(double kv) {
  // Tucker, Barnes & Chakraborty (1991), tungsten (docs/physics.md C.2).
  static const double kv_tab[] = {50, 75, 100, 150, 200};
  static const double c_tab[] = {5.4e5, 6.25e5, 7.0e5, 8.4e5, 1.0e6};
  if (kv <= kv_tab[0]) return c_tab[0];
  for (int i = 1; i < 5; ++i) {
    if (kv <= kv_tab[i]) {
      const double f = (kv - kv_tab[i - 1]) / (kv_tab[i] - kv_tab[i - 1]);
      return c_tab[i - 1] + f * (c_tab[i] - c_tab[i - 1]);
    }
  }
  return c_tab[4];
}

namespace {

/// ∫_E^{T0} exp(−a (T0² − T²)) dT in closed form: with Dawson's F(x) = e^{−x²} ∫_0^x e^{s²} ds,
/// ∫_0^X e^{a s²} ds = e^{a X²} F(√a X)/√a, so the integral is
/// [F(√a T0) − e^{−a (T0² − E²)} F(√a E)] / √a (every factor bounded).
double slowing_integral(double a, double e, double t0) {
  if (a <= 1e-14) return t0 - e;
  const double r = std::sqrt(a);
  return (gsl_sf_dawson(r * t0) - std::exp(-a * (t0 * t0 - e * e)) * gsl_sf_dawson(r * e)) / r;
}

}  // namespace

double tube_intensity(const TubeSettings& tube, double e) {
  const double t0 = tube.kv;
  if (e >= t0 || e <= 0.0) return 0.0;
  const double c_tw = tube.thomson_whiddington_kev2_cm2_g.value_or(tucker_c_tw(t0));
  const double sin_t = std::sin(tube.take_off_angle_deg * std::numbers::pi / 180.0);
  const double mu_w = tube.self_absorption ? element_mass_attenuation_cm2_g(74, e) : 0.0;
  return (2.0 / (c_tw * e)) * slowing_integral(mu_w / (c_tw * sin_t), e, t0);
}

Spectrum tube_spectrum(const TubeSettings& tube, const EnergyGridSettings& grid,
                       const std::vector<double>& edges_kev) {
  const double t0 = tube.kv;
  if (!(t0 > 1.0) || !std::isfinite(t0)) {
    throw ConfigError(fmt::format("source.kv = {}; expected > 1 kV", t0));
  }
  if (!(grid.step_kev > 0.0)) {
    throw ConfigError(fmt::format("energy.step_kev = {}; expected > 0", grid.step_kev));
  }
  if (!(grid.min_kev > 0.0) || grid.min_kev >= t0) {
    throw ConfigError(fmt::format(
        "energy.min_kev = {} keV; expected > 0 and below the tube voltage ({} kV): the energy "
        "grid must lie under the tube voltage",
        grid.min_kev, t0));
  }
  if (!(tube.take_off_angle_deg > 0.0 && tube.take_off_angle_deg < 90.0)) {
    throw ConfigError(fmt::format("source.take_off_angle_deg = {}; expected in (0, 90)",
                                  tube.take_off_angle_deg));
  }
  if (tube.thomson_whiddington_kev2_cm2_g && !(*tube.thomson_whiddington_kev2_cm2_g > 0.0)) {
    throw ConfigError("source.thomson_whiddington_kev2_cm2_g: expected > 0");
  }

  // Grid: uniform nodes plus every edge as a breakpoint (one node just below, one just above),
  // ending exactly at T0 where Φ0 = 0.
  std::vector<double> nodes;
  for (double e = grid.min_kev; e < t0 - 1e-9; e += grid.step_kev)
    nodes.push_back(e);
  nodes.push_back(t0);
  const double eps = 1e-6;
  const int z_w = 74;
  std::vector<double> brk = edges_kev;
  for (double e : Material{"W", {{"W", z_w, 1.0}}, 19.3}.edges_kev())
    brk.push_back(e);
  for (double e : brk) {
    if (e - eps > grid.min_kev && e + eps < t0) {
      nodes.push_back(e - eps);
      nodes.push_back(e + eps);
    }
  }
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end(),
                          [](double a, double b) { return std::abs(a - b) < 1e-9; }),
              nodes.end());

  Spectrum s;
  const std::size_t n = nodes.size();
  std::vector<double> phi(n);
  for (std::size_t i = 0; i < n; ++i)
    phi[i] = tube_intensity(tube, nodes[i]);
  for (std::size_t i = 0; i < n; ++i) {
    const double left = i > 0 ? nodes[i] - nodes[i - 1] : 0.0;
    const double right = i + 1 < n ? nodes[i + 1] - nodes[i] : 0.0;
    s.energy_kev.push_back(nodes[i]);
    s.weight.push_back(0.5 * (left + right) * phi[i]);
    s.is_line.push_back(false);
  }
  if (tube.characteristic_lines && t0 > 69.525) {
    double total = 0.0, above = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      total += s.weight[i];
      if (s.energy_kev[i] > 74.0) above += s.weight[i];
    }
    const double f = total > 0.0 ? above / total : 0.0;
    const double lines[3][2] = {{58.65, 0.1639}, {67.244, 0.03628}, {69.067, 0.01410}};
    for (const auto& l : lines) {
      // Lines are self-absorbed like bremsstrahlung made at the mean depth: neglected here [A].
      s.energy_kev.push_back(l[0]);
      s.weight.push_back(l[1] * f * total);
      s.is_line.push_back(true);
    }
  }
  return s;
}

Spectrum filtered(const Spectrum& s, const std::vector<Layer>& layers) {
  Spectrum out = s;
  for (std::size_t k = 0; k < out.energy_kev.size(); ++k) {
    double od = 0.0;
    for (const auto& l : layers) {
      od += l.material.linear_attenuation_per_cm(out.energy_kev[k]) * l.thickness_um * 1e-4;
    }
    out.weight[k] *= std::exp(-od);
  }
  return out;
}

}  // namespace layerscope::xray
