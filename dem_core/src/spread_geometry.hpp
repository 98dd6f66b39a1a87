#pragma once
// Where the spreading scenario puts its spreader and its domain limits, from the heap's extent:
// shared by the scenario (spread.cpp) and the LAMMPS deck writer (lammps_deck.cpp). Internal to
// dem_core.
#include "layerscope/dem/particles.hpp"
#include "layerscope/dem/roller.hpp"
#include "layerscope/dem/spread.hpp"
#include "layerscope/dem/walls.hpp"

namespace layerscope::dem {

struct Geometry {
  Roller roller;
  Blade blade;
  double x_lost_lo = 0, x_lost_hi = 0, z_lost_hi = 0, z_lost_lo = 0;
  double spread_end_s = 0;  // when the spreader is parked
};

/// What the spreader's placement depends on: the heap's rear edge, top and largest radius.
struct HeapExtent {
  double xmin = 1e300, top = 0, rmax = 0;
};

inline HeapExtent heap_extent(const Particles& heap) {
  HeapExtent e;
  for (std::size_t i = 0; i < heap.size(); ++i) {
    e.top = std::max(e.top, heap.z[i] + heap.radius[i]);
    e.rmax = std::max(e.rmax, heap.radius[i]);
    e.xmin = std::min(e.xmin, heap.x[i] - heap.radius[i]);
  }
  return e;
}

inline Geometry spreader_geometry(const SpreadConfig& c, const HeapExtent& e) {
  Geometry g;
  const double xmin = e.xmin, top = e.top, rmax = e.rmax;
  const double R = 0.5 * c.roller_diameter_m, margin = 50e-6;
  const double start = std::min(0.0, xmin) - margin;  // behind the heap
  if (c.spreader == "roller") {
    g.roller.radius_m = R;
    g.roller.facets = c.facets;
    g.roller.centre_z_m = c.gap_m + R;
    const double h = std::min(top, R + c.gap_m) - (R + c.gap_m);  // ≤ 0: below the axis
    g.roller.centre_x0_m =
        c.start_x_m ? *c.start_x_m : start - std::sqrt(std::max(0.0, R * R - h * h));
    g.roller.traverse_m_s = c.traverse_m_s;
    g.roller.omega_rad_s = c.roller_omega_rad_s();
    g.roller.stop_x_m = c.bed_length_m;
    g.spread_end_s = g.roller.stop_time_s();
    g.x_lost_lo = g.roller.centre_x0_m - R - 1e-3;
    g.x_lost_hi = c.bed_length_m + R + 3e-3;
    g.z_lost_hi = c.gap_m + 2 * R + 3e-3;
  } else {
    const double front = c.start_x_m ? *c.start_x_m : start;
    g.blade.x_max_m = front;
    g.blade.x_min_m = front - c.blade_thickness_m;
    g.blade.z_min_m = c.gap_m;
    g.blade.z_max_m = c.gap_m + c.blade_height_m;
    g.blade.edge_radius_m = c.blade_edge_radius_m;
    g.blade.traverse_m_s = c.traverse_m_s;
    g.blade.stop_shift_m = c.bed_length_m + c.blade_thickness_m - front;
    g.spread_end_s = g.blade.stop_shift_m / c.traverse_m_s;
    g.x_lost_lo = g.blade.x_min_m - 2e-3;
    g.x_lost_hi = c.bed_length_m + 5e-3;
    g.z_lost_hi = c.gap_m + c.blade_height_m + 3e-3;
  }
  g.z_lost_lo = -rmax;
  if (c.x_range_m) g.x_lost_lo = (*c.x_range_m)[0], g.x_lost_hi = (*c.x_range_m)[1];
  return g;
}

}  // namespace layerscope::dem
