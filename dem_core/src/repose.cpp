// Angle of repose: the box collapse and the profile fit (repose.hpp).
#include "layerscope/dem/repose.hpp"

#include <fmt/format.h>
#include <gsl/gsl_fit.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "layerscope/dem/simulation.hpp"
#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"
#include "layerscope/store.hpp"
#include "layerscope/version.hpp"
#include "particles_h5.hpp"

namespace layerscope::dem {

namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

/// The heap's top surface: h[strip][bin] = max(z + r) of the spheres centred in the cell.
std::vector<std::vector<double>> surface(const Particles& p, double x0, double ly, double bin,
                                         std::size_t strips, std::size_t bins) {
  std::vector<std::vector<double>> h(strips, std::vector<double>(bins, 0.0));
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double x = p.x[i] - x0;
    if (!(x >= 0 && x < static_cast<double>(bins) * bin)) continue;
    double y = std::fmod(p.y[i], ly);
    if (y < 0) y += ly;
    const auto s =
        std::min(strips - 1, static_cast<std::size_t>(y / ly * static_cast<double>(strips)));
    const auto b = std::min(bins - 1, static_cast<std::size_t>(x / bin));
    h[s][b] = std::max(h[s][b], p.z[i] + p.radius[i]);
  }
  return h;
}

/// The flank's band along `dir` (±1) from the peak bin: the bins from the first at or below
/// 80 % of the peak to the last at or above 20 % of it (before the profile drops below).
std::vector<std::size_t> flank_band(const std::vector<double>& h, std::size_t peak, int dir) {
  const double top = h[peak];
  std::vector<std::size_t> band;
  for (long b = static_cast<long>(peak); b >= 0 && b < static_cast<long>(h.size()); b += dir) {
    const double v = h[static_cast<std::size_t>(b)];
    if (v < 0.2 * top) break;
    if (v <= 0.8 * top) band.push_back(static_cast<std::size_t>(b));
  }
  return band;
}

/// atan(−slope) (degrees) of the least-squares line of a strip's h against the distance from the
/// axis over the band; with fewer than three bins (a steep flank) the 80 %-to-20 % rise of the
/// mean profile's peak `top` over the band (at least one bin).
double flank_angle(const std::vector<double>& h, const std::vector<std::size_t>& band, double top,
                   double axis, double x0, double bin, int dir) {
  if (band.size() < 3) {
    const double dd = std::max(bin, static_cast<double>(band.size()) * bin);
    return std::atan(0.6 * top / dd) * kDeg;
  }
  std::vector<double> d, z;
  for (const std::size_t b : band)
    d.push_back((x0 + (static_cast<double>(b) + 0.5) * bin - axis) * dir), z.push_back(h[b]);
  double c0 = 0, c1 = 0, cov00 = 0, cov01 = 0, cov11 = 0, sumsq = 0;
  gsl_fit_linear(d.data(), 1, z.data(), 1, d.size(), &c0, &c1, &cov00, &cov01, &cov11, &sumsq);
  return std::atan(-c1) * kDeg;
}

/// Distance from the axis at which the profile first falls below `level` along `dir`.
double foot(const std::vector<double>& h, double axis, double x0, double bin, int dir,
            double level) {
  const auto n = static_cast<long>(h.size());
  for (long b = static_cast<long>((axis - x0) / bin); b >= 0 && b < n; b += dir) {
    if (h[static_cast<std::size_t>(b)] < level)
      return std::abs(x0 + (static_cast<double>(b) + 0.5) * bin - axis);
  }
  return dir > 0 ? x0 + static_cast<double>(n) * bin - axis : axis - x0;
}

}  // namespace

ReposeMeasurement measure_repose(const Particles& heap, double axis_x_m, double span_m,
                                 double period_y_m, double bin_m, std::size_t strips) {
  if (!(bin_m > 0) || strips == 0 || !(period_y_m > 0) || !(span_m > 4 * bin_m))
    throw ConfigError("angle of repose: bins, strips, period and span must be positive");
  const auto bins = static_cast<std::size_t>(std::floor(span_m / bin_m));
  const double x0 = axis_x_m - 0.5 * static_cast<double>(bins) * bin_m;
  const auto h = surface(heap, x0, period_y_m, bin_m, strips, bins);
  ReposeMeasurement m;
  m.axis_x_m = axis_x_m, m.bin_m = bin_m, m.strips = strips, m.particles = heap.size();
  m.profile_h_m.assign(bins, 0.0);
  for (std::size_t b = 0; b < bins; ++b) {
    for (const auto& row : h)
      m.profile_h_m[b] += row[b] / static_cast<double>(strips);
    m.profile_x_m.push_back(x0 + (static_cast<double>(b) + 0.5) * bin_m);
  }
  m.height_m = *std::max_element(m.profile_h_m.begin(), m.profile_h_m.end());
  m.radius_left_m = foot(m.profile_h_m, axis_x_m, x0, bin_m, -1, 0.1 * m.height_m);
  m.radius_right_m = foot(m.profile_h_m, axis_x_m, x0, bin_m, +1, 0.1 * m.height_m);
  if (!(m.height_m > 0)) throw AnalysisError("angle of repose: no particle on the span");
  const auto peak = static_cast<std::size_t>(
      std::max_element(m.profile_h_m.begin(), m.profile_h_m.end()) - m.profile_h_m.begin());
  for (const int dir : {-1, +1}) {
    const auto band = flank_band(m.profile_h_m, peak, dir);
    for (const auto& row : h)
      m.angles_deg.push_back(flank_angle(row, band, m.height_m, axis_x_m, x0, bin_m, dir));
  }
  double sum = 0, sum2 = 0;
  for (const double a : m.angles_deg)
    sum += a;
  const auto n = static_cast<double>(m.angles_deg.size());
  m.angle_deg = sum / n;
  for (const double a : m.angles_deg)
    sum2 += (a - m.angle_deg) * (a - m.angle_deg);
  m.spread_deg = n > 1 ? std::sqrt(sum2 / (n - 1)) : 0.0;
  return m;
}

SpreadConfig repose_config(SpreadConfig c) {
  c.scenario = "heap";
  return c;
}

SpreadOptions pour_options(Particles& heap, const std::string& checkpoint, bool resume) {
  SpreadOptions so;
  so.settle_only = true;
  so.settled = &heap;
  so.checkpoint = checkpoint;
  so.resume = resume;
  so.force = !resume;  // the pour's own checkpoint, replaced by a fresh pour
  return so;
}

Particles collapse(const SpreadConfig& c, Particles heap, bool& at_rest) {
  Domain d;
  d.period_y_m = c.width_m;
  Simulation sim(std::move(heap), c.law, d, simulation_settings(c));
  sim.add_wall(PlaneWall{{0, 0, 0}, {0, 0, 1}, {}, "substrate"});
  const auto check = static_cast<std::size_t>(std::max(1.0, std::round(0.5e-3 / sim.dt_s())));
  at_rest = false;
  while (sim.time_s() < c.settle_max_time_s) {
    sim.run(check);
    if (sim.time_s() >= c.settle_min_time_s &&
        rms_speed(sim.particles()) < c.settle_rms_speed_m_s) {
      at_rest = true;
      break;
    }
  }
  return sim.particles();
}

ReposeRun measure_pour(const SpreadConfig& config, Particles heap) {
  ReposeRun r;
  r.config = config;
  r.heap = collapse(config, std::move(heap), r.at_rest);
  const double d50 = 2.0 * config.radii.median_m;
  const auto strips =
      static_cast<std::size_t>(std::max(1.0, std::floor(config.width_m / (4 * d50))));
  r.angle = measure_repose(r.heap, 0.5 * config.heap_length_m, config.bed_length_m, config.width_m,
                           d50, strips);
  return r;
}

void write_repose(const std::string& path, const ReposeRun& run, bool force,
                  const std::map<std::string, std::string>& provenance) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const ReposeMeasurement& m = run.angle;
  write_atomically(path, force, [&](const fs::path& tmp) {
    h5::Handle f{H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose};
    if (f.id < 0) throw OutputError(fmt::format("{}: cannot create", path));
    h5::write_attr(f.id, "format", std::string("layerscope-dem-repose/1"));
    h5::write_attr(f.id, "config", run.config.to_toml());
    h5::write_attr(f.id, "seed", static_cast<double>(run.config.seed));
    h5::write_attr(f.id, "layerscope_version", fmt::format("{} ({})", kVersion, kGitRevision));
    for (const auto& [k, v] : provenance)
      h5::write_attr(f.id, ("provenance_" + k).c_str(), v);
    write_particles_group(f.id, "particles", run.heap, {{"period_y_m", run.config.width_m}});
    h5::Handle g{H5Gcreate2(f.id, "repose", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose};
    if (g.id < 0) throw OutputError(fmt::format("{}: cannot create /repose", path));
    h5::write_attr(g.id, "description",
                   std::string("angle of repose of the ridge left when a settled box of powder "
                               "collapses (its walls removed): per flank and y strip, "
                               "atan(-slope) of the surface height where it lies between 20 % "
                               "and 80 % of the strip's peak"));
    h5::write_attr(g.id, "at_rest", run.at_rest ? 1.0 : 0.0);
    h5::write_attr(g.id, "angle_deg", m.angle_deg);
    h5::write_attr(g.id, "spread_deg", m.spread_deg);
    h5::write_attr(g.id, "height_m", m.height_m);
    h5::write_attr(g.id, "radius_left_m", m.radius_left_m);
    h5::write_attr(g.id, "radius_right_m", m.radius_right_m);
    h5::write_attr(g.id, "axis_x_m", m.axis_x_m);
    h5::write_attr(g.id, "bin_m", m.bin_m);
    h5::write_attr(g.id, "strips", static_cast<double>(m.strips));
    h5::write_vector(g.id, "flank_angles_deg", m.angles_deg, "deg");
    h5::write_vector(g.id, "profile_x_m", m.profile_x_m, "m");
    h5::write_vector(g.id, "profile_height_m", m.profile_h_m, "m");
  });
}

ReposeMeasurement read_repose(const std::string& path, bool* at_rest) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (H5Fis_hdf5(path.c_str()) <= 0)
    throw InputError(fmt::format("{}: not an HDF5 file (or unreadable)", path));
  h5::Handle f{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (f.id < 0) throw InputError(fmt::format("{}: cannot open", path));
  if (h5::read_text_attr(f.id, "format").value_or("") != "layerscope-dem-repose/1" ||
      H5Lexists(f.id, "repose", H5P_DEFAULT) <= 0)
    throw InputError(fmt::format("{}: not a layerscope-dem-repose/1 file", path));
  h5::Handle g{H5Gopen2(f.id, "repose", H5P_DEFAULT), H5Gclose};
  const auto need = [&](const char* name) {
    const auto v = h5::read_double_attr(g.id, name);
    if (!v || !std::isfinite(*v))
      throw InputError(fmt::format("{}: /repose has no finite attribute '{}'", path, name));
    return *v;
  };
  ReposeMeasurement m;
  m.angle_deg = need("angle_deg"), m.spread_deg = need("spread_deg");
  m.height_m = need("height_m");
  m.radius_left_m = need("radius_left_m"), m.radius_right_m = need("radius_right_m");
  m.axis_x_m = need("axis_x_m"), m.bin_m = need("bin_m");
  m.strips = static_cast<std::size_t>(std::clamp(need("strips"), 0.0, 1e9));
  if (at_rest) *at_rest = need("at_rest") != 0;
  return m;
}

}  // namespace layerscope::dem
