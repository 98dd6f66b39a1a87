#pragma once
/// Result store: HDF5 files holding one or many LayerMaps, float32 TIFF maps, atomic writes.
///
/// HDF5 layout (readable by h5py and MATLAB h5read; only plain numeric datasets and UTF-8 string
/// attributes):
///   /                         attrs: layerscope_version, layerscope_git_revision,
///   format="layerscope-layers/1" /layers/<name>/           NXdata group: attrs NX_class="NXdata",
///   signal="depth", axes=["y","x"],
///                             pixel_size_um, source, material, nominal_thickness_um,
///                             traverse_mm_s, roller_rpm, roller_diameter_mm, runout_um (absent
///                             when unknown), provenance_<key> for every provenance entry,
///                             sweep_<key> (float64) for every numeric sweep parameter
///     depth        float32 [N_y][N_x], units="um", deflate
///     uncertainty  float32 [N_y][N_x], units="um" (optional)
///     systematic   float32 [N_y][N_x], units="um" (optional: systematic bound per pixel)
///     valid        uint8   [N_y][N_x], 1 = valid
///     x, y         float64 pixel-centre coordinates, units="mm"
///     psd/<region>/ spectra written by store_spectra (one plain 1-D dataset per column)
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "layerscope/layer_map.hpp"
#include "layerscope/psd.hpp"

namespace layerscope {

namespace fs = std::filesystem;

/// Writes through a temporary file beside `target`, renamed into place on success. Refuses an
/// existing target unless `force` (OutputError). On any exception the temporary file is removed
/// and the target is untouched.
void write_atomically(const fs::path& target, bool force,
                      const std::function<void(const fs::path& tmp)>& writer);

/// One file of a multi-file output: its name and what writes it (to the temporary path given).
struct FileWriter {
  fs::path target;
  std::function<void(const fs::path& tmp)> write;
};
/// Writes several files all or nothing: each to a temporary file beside its target (fsync'ed),
/// then all renamed into place, the previous ones (with `force`) kept aside until every rename
/// succeeded and restored if one fails. Refuses an existing target unless `force` (OutputError).
void write_files_together(const std::vector<FileWriter>& files, bool force);

/// `text` to `path` as it is (no temporary; OutputError with the reason when a write fails).
void write_text_file(const fs::path& path, const std::string& text);
/// `text` to `target` through write_atomically (same refusals; a failed write is an OutputError).
void write_text_atomically(const fs::path& target, bool force, const std::string& text);

/// "sha256:<64 hex digits>" of a file's bytes (InputError if unreadable).
std::string sha256_file(const fs::path& path);

/// "xxh128:<32 hex digits>" of a file's bytes: XXH3's 128-bit hash (libxxhash), as `xxhsum -H2`
/// prints it (InputError if unreadable). Not cryptographic: it identifies a file that changed by
/// accident, at ~20 GB/s where SHA-256 runs at ~1.5 GB/s.
std::string xxh128_file(const fs::path& path);

/// The same digest text of a finished XXH3 128-bit state (`XXH3_state_t*`, passed as void*).
std::string xxh128_digest(const void* xxh3_state);

/// HDF5 ------------------------------------------------------------------------------------
void write_layers_h5(const fs::path& path, const std::vector<LayerMap>& maps, bool force);
/// Group names under /layers, in creation order. InputError if not a layerscope HDF5 file.
std::vector<std::string> list_layers_h5(const fs::path& path);
LayerMap read_layer_h5(const fs::path& path, const std::string& layer);
std::vector<LayerMap> read_layers_h5(const fs::path& path);
/// Adds /layers/<layer>/psd/{radial,spreading_wedge,transverse_wedge} for every given layer to
/// an existing file in one atomic step (copy, modify, rename). Existing spectra are replaced only
/// with `force`; without it, any existing one refuses the whole update.
void store_spectra_h5(const fs::path& path,
                      const std::vector<std::pair<std::string, PsdSpectra>>& spectra,
                      const std::map<std::string, std::string>& attrs, bool force);

/// TIFF ------------------------------------------------------------------------------------
/// Single-page float32 TIFF, pixel size in XResolution/YResolution as ImageJ writes it
/// (ResolutionUnit none, pixels per µm, ImageDescription "ImageJ=…\nunit=micron"); a second
/// description is not used, so metadata beyond the pixel size lives in HDF5 only.
void write_map_tiff(const fs::path& path, const LayerMap& map, bool force);
/// Reads a single-channel 32-bit float TIFF (first page). Pixel size from the resolution tags
/// (cm, or ImageJ unit=micron/um/mm/nm; inch is taken as a dpi placeholder, not a pixel size).
/// Invalid pixels are written as NaN. `pixel_size_um` > 0 overrides the tags (and is
/// required when the file has none: InputError otherwise).
LayerMap read_map_tiff(const fs::path& path, double pixel_size_um = 0.0);

/// Any map file --------------------------------------------------------------------------
/// A map reference: "file.h5" (every layer), "file.h5:name" (one layer), or "file.tif[f]".
struct LoadOptions {
  double fallback_pixel_size_um = 0.0;  ///< > 0: pixel size of TIFF maps (overrides their tags)
  MapCheckOptions check;
};
/// Loads, validates and names the maps ("file" or "file:layer"); adds provenance
/// input_sha256. Throws InputError naming the file.
std::vector<LayerMap> load_maps(const std::string& ref, const LoadOptions& options = {});

}  // namespace layerscope
