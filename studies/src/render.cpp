#include "layerscope/studies/render.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "layerscope/dem/dump.hpp"
#include "layerscope/dem/roller.hpp"
#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"

namespace layerscope::studies {
namespace {

bool is_hdf5(const std::string& file) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  return H5Fis_hdf5(file.c_str()) > 0;
}

/// The snapshot nearest to `time_ms`, if within a tenth of the snapshots' median spacing (at
/// least 0.05 ms: snapshots are taken at the first step batch past each multiple of the interval);
/// the final state when no time is asked for.
dem::ParticleSnapshot load_frame(const reports::RenderSpec& spec, const std::string& file) {
  if (!is_hdf5(file)) {
    if (spec.time_ms) {
      throw ConfigError(fmt::format(
          "--time-ms: {} is not a layerscope HDF5 file; a dump's snapshot is chosen by --timestep",
          file));
    }
    return dem::read_particles({file}, spec.timestep, spec.units);
  }
  if (spec.timestep) throw ConfigError("--timestep selects a dump's snapshot; use --time-ms");
  if (!spec.time_ms) return dem::read_particle_h5(file, "particles");
  const auto snaps = dem::list_snapshots(file);
  std::vector<double> gaps;
  for (std::size_t k = 1; k < snaps.size(); ++k)
    gaps.push_back((snaps[k].time_s - snaps[k - 1].time_s) * 1e3);
  std::sort(gaps.begin(), gaps.end());
  const double tol = std::max(0.05, gaps.empty() ? 0.0 : 0.1 * gaps[gaps.size() / 2]);
  const dem::SnapshotEntry* best = nullptr;
  std::string list;
  for (const auto& s : snaps) {
    const double d = std::abs(s.time_s * 1e3 - *spec.time_ms);
    if (d <= tol && (!best || d < std::abs(best->time_s * 1e3 - *spec.time_ms))) best = &s;
    if (list.size() < 200)
      list += fmt::format("{}{:.4g}", list.empty() ? "" : ", ", s.time_s * 1e3);
  }
  if (best) return dem::read_particle_h5(file, best->group);
  throw ConfigError(
      fmt::format("--time-ms {}: {} has no snapshot at that time (snapshots at {} ms)",
                  *spec.time_ms, file, list.empty() ? "no" : list));
}

/// The roller's kinematics stored with a spread output (none for blades, heaps and dumps).
std::optional<dem::Roller> load_roller(const std::string& file) {
  if (!is_hdf5(file)) return std::nullopt;
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return std::nullopt;
  std::optional<dem::Roller> out;
  if (H5Lexists(f, "roller_forces", H5P_DEFAULT) > 0) {
    const hid_t g = H5Gopen2(f, "roller_forces", H5P_DEFAULT);
    auto attr = [&](const char* name) { return h5::read_double_attr(g, name); };
    const auto r = attr("roller_radius_m"), x0 = attr("roller_centre_x0_m"),
               z = attr("roller_centre_z_m"), v = attr("roller_traverse_m_s"),
               stop = attr("roller_stop_x_m");
    if (r && x0 && z && v && stop) {
      dem::Roller ro;
      ro.radius_m = *r, ro.centre_x0_m = *x0, ro.centre_z_m = *z, ro.traverse_m_s = *v;
      ro.stop_x_m = *stop;
      out = ro;
    }
    H5Gclose(g);
  }
  H5Fclose(f);
  return out;
}

struct Extent {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300, top = 0;
};
Extent extent(const dem::SphereSet& s) {
  Extent e;
  for (std::size_t i = 0; i < s.size(); ++i) {
    e.x0 = std::min(e.x0, s.x[i] - s.r[i]), e.x1 = std::max(e.x1, s.x[i] + s.r[i]);
    e.y0 = std::min(e.y0, s.y[i] - s.r[i]), e.y1 = std::max(e.y1, s.y[i] + s.r[i]);
    e.top = std::max(e.top, s.z[i] + s.r[i]);
  }
  return e;
}

/// The window in mm: the explicit one, else the defaults of particle_figure's doc comment.
std::array<double, 4> window_mm(const reports::RenderSpec& spec, const dem::ParticleSnapshot& p,
                                const std::optional<dem::Roller>& roller, double t) {
  if (!spec.window_mm.empty()) {
    return {spec.window_mm[0], spec.window_mm[1], spec.window_mm[2], spec.window_mm[3]};
  }
  const Extent e = extent(p.spheres);
  if (spec.view == "top") {
    double x0 = e.x0, x1 = e.x1, y0 = e.y0, y1 = e.y1;
    if (p.window_x_m) x0 = (*p.window_x_m)[0], x1 = (*p.window_x_m)[1];
    if (p.nominal_period_y_m) y0 = 0, y1 = *p.nominal_period_y_m;
    return {x0 * 1e3, x1 * 1e3, y0 * 1e3, y1 * 1e3};
  }
  double x0 = e.x0, x1 = e.x1;
  if (roller) {
    const double cx = roller->centre(t).x;
    x0 = std::max(x0, cx - roller->radius_m), x1 = std::min(x1, cx + 4e-3);
    if (!(x1 > x0)) x0 = e.x0, x1 = e.x1;
  }
  return {x0 * 1e3, x1 * 1e3, 0.0, 1.2 * e.top * 1e3};
}

}  // namespace

reports::DiscFigure particle_figure(const reports::RenderSpec& spec) {
  spec.validate("dem render");
  const std::string file = spec.resolved.empty() ? spec.file : spec.resolved.string();
  const dem::ParticleSnapshot p = load_frame(spec, file);
  const bool top = spec.view == "top";
  if (spec.colour == "speed" && p.vx.size() != p.spheres.size()) {
    throw ConfigError(fmt::format("--colour speed: {} holds no velocities", p.source));
  }
  const auto roller = load_roller(file);
  const double t = p.time_s.value_or(0.0);
  const auto w = window_mm(spec, p, roller, t);
  if (!(w[1] > w[0] && w[3] > w[2])) {
    throw ConfigError(
        fmt::format("--window-mm {}, {}, {}, {}: the window is empty", w[0], w[1], w[2], w[3]));
  }
  reports::DiscFigure fig;
  fig.u0_mm = w[0], fig.u1_mm = w[1], fig.v0_mm = w[2], fig.v1_mm = w[3];
  fig.y_label = top ? "y (mm)" : "z, height above the substrate (mm)";
  fig.colour_label = spec.colour == "height"  ? "centre height z (µm)"
                     : spec.colour == "speed" ? "speed (mm/s)"
                                              : "radius (µm)";
  const auto& s = p.spheres;
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double u = s.x[i] * 1e3, v = (top ? s.y[i] : s.z[i]) * 1e3;
    if (u >= w[0] && u < w[1] && v >= w[2] && v < w[3]) order.push_back(i);
  }
  if (top) {
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return s.z[a] < s.z[b]; });
  } else {
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return s.y[a] > s.y[b]; });
  }
  for (std::size_t i : order) {
    fig.u_mm.push_back(s.x[i] * 1e3);
    fig.v_mm.push_back((top ? s.y[i] : s.z[i]) * 1e3);
    fig.r_mm.push_back(s.r[i] * 1e3);
    fig.value.push_back(spec.colour == "height"  ? s.z[i] * 1e6
                        : spec.colour == "speed" ? std::hypot(p.vx[i], p.vy[i], p.vz[i]) * 1e3
                                                 : s.r[i] * 1e6);
  }
  if (!fig.value.empty()) {
    const auto [lo, hi] = std::minmax_element(fig.value.begin(), fig.value.end());
    fig.value_min = *lo, fig.value_max = *hi > *lo ? *hi : *lo + 1.0;
  }
  if (!top) {
    fig.substrate_line = true;
    if (roller) {
      const auto c = roller->centre(t);
      fig.circle_mm = std::array<double, 3>{c.x * 1e3, c.z * 1e3, roller->radius_m * 1e3};
    }
  }
  const std::string when = p.time_s ? fmt::format(", t = {:.4g} ms", *p.time_s * 1e3) : "";
  fig.title = fmt::format("{} view of {}{}", spec.view, p.source, when);
  fig.subtitle = fmt::format("{} of {} particles in the window, coloured by {}", order.size(),
                             s.size(), spec.colour);
  fig.notes = {fmt::format("source: {}", p.source), fmt::format("view: {}", spec.view),
               fmt::format("colour: {}", spec.colour),
               fmt::format("particles drawn: {} of {}", order.size(), s.size())};
  if (roller && !top) {
    fig.notes.push_back(fmt::format("roller: centre x {} mm, z {} mm, radius {} mm",
                                    (*fig.circle_mm)[0], (*fig.circle_mm)[1], (*fig.circle_mm)[2]));
  }
  return fig;
}

}  // namespace layerscope::studies
