#include "layerscope/washboard.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

#include "layerscope/error.hpp"

namespace layerscope {

WashboardPrediction predict_washboard(const WashboardInput& in) {
  if (!(in.traverse_mm_s > 0.0) || !std::isfinite(in.traverse_mm_s)) {
    throw ConfigError(fmt::format("traverse speed is {} mm/s; expected > 0", in.traverse_mm_s));
  }
  if (!(std::abs(in.rpm) > 0.0) || !std::isfinite(in.rpm)) {
    throw ConfigError(fmt::format(
        "roller speed is {} rpm; a washboard needs a rotating roller (rpm ≠ 0)", in.rpm));
  }
  if (!(in.runout_um >= 0.0) || !std::isfinite(in.runout_um)) {
    throw ConfigError(
        fmt::format("runout is {} µm; expected ≥ 0 (total indicated runout)", in.runout_um));
  }
  if (!(in.packing_fraction > 0.0 && in.packing_fraction <= 1.0)) {
    throw ConfigError(
        fmt::format("packing fraction is {}; expected in (0, 1]", in.packing_fraction));
  }
  if (in.harmonics < 1) throw ConfigError("harmonics: expected ≥ 1");
  WashboardPrediction p;
  const double f_rot_hz = std::abs(in.rpm) / 60.0;
  p.period_mm = in.traverse_mm_s / f_rot_hz;
  p.frequency_per_mm = 1.0 / p.period_mm;
  for (int h = 1; h <= in.harmonics; ++h)
    p.harmonics_per_mm.push_back(h * p.frequency_per_mm);
  p.gap_amplitude_um = 0.5 * in.runout_um;
  p.depth_amplitude_um = in.packing_fraction * p.gap_amplitude_um;
  p.variance_um2 = 0.5 * p.depth_amplitude_um * p.depth_amplitude_um;
  return p;
}

double equivalent_rpm(double rpm, double diameter_from_mm, double diameter_to_mm) {
  if (!(diameter_from_mm > 0.0) || !(diameter_to_mm > 0.0)) {
    throw ConfigError(fmt::format("roller diameters are {} mm and {} mm; expected > 0",
                                  diameter_from_mm, diameter_to_mm));
  }
  return rpm * diameter_from_mm / diameter_to_mm;
}

WashboardDetection detect_washboard(const Psd2D& psd, const WashboardInput& in,
                                    double half_angle_deg,
                                    std::optional<double> band_halfwidth_per_mm) {
  const auto pred = predict_washboard(in);
  WashboardDetection d;
  d.predicted_variance_um2 = pred.variance_um2;
  const bool sx = psd.spreading_axis == SpreadingAxis::x;
  const double df = sx ? psd.df_x_per_mm : psd.df_y_per_mm;
  d.map_length_mm = 1.0 / df;
  if (d.map_length_mm < pred.period_mm) {
    d.resolvable = false;
    d.note = fmt::format(
        "map is {:.3g} mm long in the spreading direction, shorter than the {:.3g} mm washboard "
        "period: f0 = {:.4g} mm^-1 lies below the lowest resolved frequency {:.4g} mm^-1",
        d.map_length_mm, pred.period_mm, pred.frequency_per_mm, df);
    return d;
  }
  const double f_nyq = 0.5 / (psd.pixel_size_um * 1e-3);
  if (pred.frequency_per_mm >= f_nyq) {
    d.resolvable = false;
    d.note = fmt::format(
        "f0 = {:.4g} mm^-1 is at or above the Nyquist frequency {:.4g} mm^-1 of the {:g} um pixels",
        pred.frequency_per_mm, f_nyq, psd.pixel_size_um);
    return d;
  }
  d.resolvable = true;
  if (d.map_length_mm < 3.0 * pred.period_mm) {
    d.note = fmt::format("map spans {:.2f} periods (< 3): expect leakage into neighbouring cells",
                         d.map_length_mm / pred.period_mm);
  }
  const double hw = band_halfwidth_per_mm ? *band_halfwidth_per_mm : 1.5 * df;
  if (!(hw > 0.0)) throw ConfigError("washboard band half-width: expected > 0");
  d.band_lo_per_mm = std::max(0.0, pred.frequency_per_mm - hw);
  d.band_hi_per_mm = pred.frequency_per_mm + hw;
  const auto band =
      explicit_bins({d.band_lo_per_mm == 0.0 ? 1e-300 : d.band_lo_per_mm, d.band_hi_per_mm}, false);
  const auto s = psd_wedge_sum(psd, band, SpectrumRegion::spreading_wedge, half_angle_deg);
  const auto& b = s.bins.front();
  d.band_cells = b.cells;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  d.band_variance_um2 = b.cells ? b.variance_um2 : nan;
  d.band_noise_variance_um2 = (b.cells && psd.noise_variance_um2) ? b.noise_variance_um2 : 0.0;
  d.ratio_measured_to_predicted = d.band_variance_um2 / pred.variance_um2;  // φ, TIR > 0 checked
  // Below its white-noise share the signal is not measurable: NaN, not a clamp to zero.
  const double signal = d.band_variance_um2 - d.band_noise_variance_um2;
  d.implied_amplitude_um = signal >= 0.0 ? std::sqrt(2.0 * signal) : nan;
  d.implied_runout_um = 2.0 * d.implied_amplitude_um / in.packing_fraction;
  if (signal < 0.0) {
    d.note += std::string(d.note.empty() ? "" : "; ") + "band variance below its white-noise share";
  }
  return d;
}

}  // namespace layerscope
