#pragma once
/// Effective depth of a particle layer by vertical ray casting (docs/physics.md B): for a vertical
/// ray at (x, y), t = Σ_k 2 sqrt(R_k² − ρ_k²) over the spheres it crosses (z does not enter). Rays
/// are cast at the centres of a fine grid of spacing h = p/n, and n×n fine samples are
/// block-averaged into one pixel of pitch p (default p = 15.5 µm, n = 16). The window is cropped to
/// whole pixels (never padded). With a period L_y > 0 every sphere also contributes through its
/// images at y ± L_y (minimum image), so a sphere across the boundary counts once in full.
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"

namespace layerscope::dem {

/// Spheres in metres (any order; duplicates are counted twice, like overlaps in B.1).
struct SphereSet {
  std::vector<double> x, y, z, r;
  std::size_t size() const { return x.size(); }
  void add(double px, double py, double pz, double pr) {
    x.push_back(px), y.push_back(py), z.push_back(pz), r.push_back(pr);
  }
};

struct DepthGridSpec {
  double x0_m = 0, y0_m = 0;              ///< window corner (lowest x and y)
  double length_x_m = 0, length_y_m = 0;  ///< requested window; cropped to whole pixels
  double pixel_m = 15.5e-6;               ///< p
  int subsample = 16;                     ///< n ≥ 1 fine samples per pixel side (B.2: ≥ 8)
  double period_y_m = 0;                  ///< > 0: periodic in y (window must fit in one period)
  void validate() const;                  ///< ConfigError naming the option
  long pixels_x() const;                  ///< whole pixels along x
  long pixels_y() const;
};

/// The effective-depth map (µm, all pixels valid, source = dem). Parallel over pixel rows, with a
/// fixed summation order, so the map is the same for any thread count.
LayerMap effective_depth_map(const SphereSet& spheres, const DepthGridSpec& spec);

}  // namespace layerscope::dem
