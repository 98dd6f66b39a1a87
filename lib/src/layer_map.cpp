#include "layerscope/layer_map.hpp"

#include <fmt/format.h>

#include <cmath>

#include "layerscope/error.hpp"

namespace layerscope {

const char* to_string(LayerSource s) {
  switch (s) {
    case LayerSource::xray:
      return "xray";
    case LayerSource::dem:
      return "dem";
    case LayerSource::import:
      return "import";
  }
  return "import";
}

LayerSource layer_source_from_string(const std::string& s) {
  if (s == "xray") return LayerSource::xray;
  if (s == "dem") return LayerSource::dem;
  if (s == "import") return LayerSource::import;
  throw InputError(fmt::format("unknown layer source '{}' (expected xray, dem or import)", s));
}

std::size_t validate_layer_map(LayerMap& map, const std::string& what,
                               const MapCheckOptions& options) {
  const auto ny = map.rows(), nx = map.cols();
  if (ny < options.min_size || nx < options.min_size) {
    throw InputError(fmt::format("{}: map is {}×{} pixels (rows×cols); expected at least {}×{}",
                                 what, ny, nx, options.min_size, options.min_size));
  }
  if (!(map.pixel_size_um > 0.0) || !std::isfinite(map.pixel_size_um)) {
    throw InputError(fmt::format("{}: pixel size is {} µm; expected a positive number", what,
                                 map.pixel_size_um));
  }
  if (map.valid.size() == 0) {
    map.valid = MaskGrid::Ones(ny, nx);
  } else if (map.valid.rows() != ny || map.valid.cols() != nx) {
    throw InputError(fmt::format("{}: validity mask is {}×{}; expected {}×{} like the depth grid",
                                 what, map.valid.rows(), map.valid.cols(), ny, nx));
  }
  if (map.uncertainty_um &&
      (map.uncertainty_um->rows() != ny || map.uncertainty_um->cols() != nx)) {
    throw InputError(fmt::format("{}: uncertainty grid is {}×{}; expected {}×{}", what,
                                 map.uncertainty_um->rows(), map.uncertainty_um->cols(), ny, nx));
  }
  if (map.systematic_um && (map.systematic_um->rows() != ny || map.systematic_um->cols() != nx)) {
    throw InputError(fmt::format("{}: systematic grid is {}×{}; expected {}×{}", what,
                                 map.systematic_um->rows(), map.systematic_um->cols(), ny, nx));
  }
  std::size_t masked = 0;
  for (Eigen::Index r = 0; r < ny; ++r) {
    for (Eigen::Index c = 0; c < nx; ++c) {
      if (!map.valid(r, c)) continue;
      const bool bad_depth = !std::isfinite(map.depth_um(r, c));
      const bool bad_sigma = map.uncertainty_um && !std::isfinite((*map.uncertainty_um)(r, c));
      if (!bad_depth && !bad_sigma) continue;
      if (!options.mask_nonfinite) {
        throw InputError(fmt::format(
            "{}: non-finite {} value {} at row {}, column {}; expected finite µm values "
            "(use --mask-nonfinite to mask such pixels)",
            what, bad_depth ? "depth" : "uncertainty",
            bad_depth ? map.depth_um(r, c) : (*map.uncertainty_um)(r, c), r, c));
      }
      map.valid(r, c) = 0;
      ++masked;
    }
  }
  return masked;
}

std::size_t valid_count(const LayerMap& map) {
  if (map.valid.size() == 0) return static_cast<std::size_t>(map.depth_um.size());
  return static_cast<std::size_t>((map.valid != 0).count());
}

}  // namespace layerscope
