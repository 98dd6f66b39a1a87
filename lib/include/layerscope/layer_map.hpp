#pragma once
/// LayerMap: an effective-depth map of one powder layer.
///
/// Effective depth (µm) = the thickness the powder in a pixel column would have if fully densified
/// without lateral redistribution. The grid is row-major: row index = y (transverse), column
/// index = x (spreading direction). Pixel (row m, column n) covers
/// x ∈ [n p, (n+1) p), y ∈ [m p, (m+1) p) with p = pixel_size_um.
#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <optional>
#include <string>

namespace layerscope {

using DepthGrid = Eigen::Array<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MaskGrid = Eigen::Array<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

enum class LayerSource { xray, dem, import };
const char* to_string(LayerSource s);
LayerSource layer_source_from_string(const std::string& s);  ///< throws InputError

/// Metadata of a layer. Unknown numbers are empty optionals (never a sentinel value).
struct LayerInfo {
  LayerSource source = LayerSource::import;
  std::string material;                        ///< e.g. "Ti-6Al-4V"
  std::optional<double> nominal_thickness_um;  ///< gap / nominal layer thickness h0
  std::optional<double> traverse_mm_s;         ///< roller traverse speed
  std::optional<double> roller_rpm;            ///< >0 counter-rotation (docs/physics.md A.8)
  std::optional<double> roller_diameter_mm;
  std::optional<double> runout_um;  ///< total indicated runout (max − min)
  /// Free-form provenance, stored as string attributes: resolved config (TOML), layerscope
  /// version, seed, input file checksums ("sha256:<hex>  <path>") ...
  std::map<std::string, std::string> provenance;
  /// Numeric sweep parameters (e.g. "material.surface_energy_mj_m2" → 0.04), stored as
  /// attributes sweep_<key>; what `compare --parameter` reads.
  std::map<std::string, double> parameters;
};

struct LayerMap {
  std::string name = "layer";               ///< group name in HDF5 files
  DepthGrid depth_um;                       ///< rows = y, cols = x
  double pixel_size_um = 0.0;               ///< square pixels
  std::optional<DepthGrid> uncertainty_um;  ///< 1σ per pixel, same shape as depth_um
  /// Bound of the systematic error per pixel (`xray invert --systematics`), same shape.
  std::optional<DepthGrid> systematic_um;
  MaskGrid valid;  ///< 1 = valid; same shape; empty means "all valid"
  LayerInfo info;

  Eigen::Index rows() const { return depth_um.rows(); }  ///< N_y
  Eigen::Index cols() const { return depth_um.cols(); }  ///< N_x
  double length_x_mm() const { return static_cast<double>(cols()) * pixel_size_um * 1e-3; }
  double length_y_mm() const { return static_cast<double>(rows()) * pixel_size_um * 1e-3; }
  bool is_valid(Eigen::Index r, Eigen::Index c) const {
    return valid.size() == 0 || valid(r, c) != 0;
  }
};

struct MapCheckOptions {
  bool mask_nonfinite = false;  ///< mark NaN/Inf pixels invalid instead of failing
  Eigen::Index min_size = 4;    ///< both dimensions must be at least this
};

/// Validates shape, pixel size, mask and finiteness; fills `valid` (all ones if empty). `what`
/// names the map in messages (file and layer). Returns the number of pixels masked because they
/// were non-finite. Throws InputError.
std::size_t validate_layer_map(LayerMap& map, const std::string& what,
                               const MapCheckOptions& options = {});

/// Number of valid pixels.
std::size_t valid_count(const LayerMap& map);

}  // namespace layerscope
