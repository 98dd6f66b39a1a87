#include <fmt/format.h>
#include <tiffio.h>

#include <cmath>
#include <cstdarg>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>

#include "layerscope/error.hpp"
#include "layerscope/memory_budget.hpp"
#include "layerscope/store.hpp"
#include "layerscope/tiff_checks.hpp"
#include "layerscope/tiff_errors.hpp"
#include "layerscope/version.hpp"

namespace layerscope {

void check_tiff_page(TIFF* t, std::uint64_t file_size, const std::string& where) {
  uint32_t w = 0, h = 0;
  uint16_t bps = 0, spp = 1, compression = COMPRESSION_NONE;
  TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &w);
  TIFFGetField(t, TIFFTAG_IMAGELENGTH, &h);
  TIFFGetFieldDefaulted(t, TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(t, TIFFTAG_COMPRESSION, &compression);
  const double bytes = static_cast<double>(w) * h * spp * std::max<uint16_t>(bps, 8) / 8.0;
  check_memory_budget(bytes, where, fmt::format("{} × {} pixels of {} bits", w, h, bps));
  const bool tiled = TIFFIsTiled(t) != 0;
  if (tiled) {
    uint32_t tw = 0, th = 0;
    TIFFGetField(t, TIFFTAG_TILEWIDTH, &tw);
    TIFFGetField(t, TIFFTAG_TILELENGTH, &th);
    check_memory_budget(static_cast<double>(tw) * th * spp * std::max<uint16_t>(bps, 8) / 8.0,
                        where, fmt::format("a tile of {} × {} pixels", tw, th));
  }
  const uint32_t n = tiled ? TIFFNumberOfTiles(t) : TIFFNumberOfStrips(t);
  uint64_t* offsets = nullptr;
  uint64_t* counts = nullptr;
  if (!TIFFGetField(t, tiled ? TIFFTAG_TILEOFFSETS : TIFFTAG_STRIPOFFSETS, &offsets) ||
      !TIFFGetField(t, tiled ? TIFFTAG_TILEBYTECOUNTS : TIFFTAG_STRIPBYTECOUNTS, &counts) ||
      !offsets || !counts) {
    throw InputError(fmt::format("{}: the page has no {} offsets or byte counts", where,
                                 tiled ? "tile" : "strip"));
  }
  double stored = 0;
  for (uint32_t k = 0; k < n; ++k) {
    if (offsets[k] > file_size || counts[k] > file_size - offsets[k]) {
      throw InputError(fmt::format(
          "{}: {} {} ({} bytes at offset {}) lies beyond the end of the file ({} bytes)", where,
          tiled ? "tile" : "strip", k, counts[k], offsets[k], file_size));
    }
    stored += static_cast<double>(counts[k]);
  }
  if (compression == COMPRESSION_NONE && stored < bytes) {
    throw InputError(fmt::format(
        "{}: the page claims {} × {} pixels ({} bytes) but stores {} bytes: truncated or corrupt",
        where, w, h, bytes, stored));
  }
  if (compression != COMPRESSION_NONE && bytes > 4096.0 * stored) {
    throw InputError(fmt::format(
        "{}: the page claims {} × {} pixels ({} bytes) from {} compressed bytes: corrupt", where, w,
        h, bytes, stored));
  }
}

namespace {

struct TiffClose {
  void operator()(TIFF* t) const { TIFFClose(t); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffClose>;

/// Pixel size in µm from an ImageJ description's unit=… and a resolution in pixels per unit.
std::optional<double> imagej_unit_um(const std::string& desc) {
  std::size_t pos = desc.rfind("\nunit=");
  if (pos == std::string::npos) return std::nullopt;
  ++pos;
  auto end = desc.find('\n', pos);
  std::string unit =
      desc.substr(pos + 5, end == std::string::npos ? std::string::npos : end - pos - 5);
  if (unit == "micron" || unit == "um" || unit == "\xC2\xB5m" || unit == "\xB5m" ||
      unit == "\\u00B5m" || unit == "microns") {
    return 1.0;
  }
  if (unit == "mm") return 1000.0;
  if (unit == "nm") return 1e-3;
  if (unit == "cm") return 1e4;
  if (unit == "m") return 1e6;
  return std::nullopt;
}

}  // namespace

namespace {
thread_local std::string g_tiff_error;
void on_tiff_error(const char* module, const char* fmt_str, va_list ap) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, fmt_str, ap);
  g_tiff_error = module ? fmt::format("{}: {}", module, buf) : std::string(buf);
}
void on_tiff_warning(const char*, const char*, va_list) {}
}  // namespace

void tiff_errors_reset() {
  static const bool once = [] {
    TIFFSetErrorHandler(on_tiff_error);
    TIFFSetWarningHandler(on_tiff_warning);
    return true;
  }();
  (void)once;
  g_tiff_error.clear();
}

const std::string& tiff_last_error() {
  return g_tiff_error;
}

void write_map_tiff(const fs::path& path, const LayerMap& map, bool force) {
  tiff_errors_reset();
  if (!(map.pixel_size_um > 0.0)) {
    throw InputError(
        fmt::format("{}: pixel size {} µm; expected > 0", path.string(), map.pixel_size_um));
  }
  write_atomically(path, force, [&](const fs::path& tmp) {
    tiff_errors_reset();
    TiffPtr t(TIFFOpen(tmp.c_str(), "w"));
    if (!t)
      throw OutputError(
          fmt::format("{}: cannot create TIFF ({})", path.string(), tiff_last_error()));
    const auto ny = static_cast<uint32_t>(map.rows()), nx = static_cast<uint32_t>(map.cols());
    TIFFSetField(t.get(), TIFFTAG_IMAGEWIDTH, nx);
    TIFFSetField(t.get(), TIFFTAG_IMAGELENGTH, ny);
    TIFFSetField(t.get(), TIFFTAG_SAMPLESPERPIXEL, 1);
    TIFFSetField(t.get(), TIFFTAG_BITSPERSAMPLE, 32);
    TIFFSetField(t.get(), TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_IEEEFP);
    TIFFSetField(t.get(), TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    TIFFSetField(t.get(), TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(t.get(), TIFFTAG_COMPRESSION, COMPRESSION_NONE);
    TIFFSetField(t.get(), TIFFTAG_ROWSPERSTRIP, TIFFDefaultStripSize(t.get(), 0));
    // ImageJ's own convention: resolution in pixels per unit, unit named in the description.
    const float res = static_cast<float>(1.0 / map.pixel_size_um);
    TIFFSetField(t.get(), TIFFTAG_XRESOLUTION, res);
    TIFFSetField(t.get(), TIFFTAG_YRESOLUTION, res);
    TIFFSetField(t.get(), TIFFTAG_RESOLUTIONUNIT, RESUNIT_NONE);
    float lo = 0.0f, hi = 0.0f;
    bool first = true;
    for (Eigen::Index i = 0; i < map.depth_um.size(); ++i) {
      const float v = map.depth_um.data()[i];
      if (!std::isfinite(v)) continue;
      if (first || v < lo) lo = v;
      if (first || v > hi) hi = v;
      first = false;
    }
    const std::string desc = fmt::format("ImageJ=1.54f\nunit=micron\nmin={}\nmax={}\n", lo, hi);
    TIFFSetField(t.get(), TIFFTAG_IMAGEDESCRIPTION, desc.c_str());
    const std::string sw = fmt::format("layerscope {} ({})", kVersion, kGitRevision);
    TIFFSetField(t.get(), TIFFTAG_SOFTWARE, sw.c_str());
    std::vector<float> row(nx);
    for (uint32_t r = 0; r < ny; ++r) {
      // Invalid pixels become NaN: a TIFF has no mask, and NaN is what ImageJ shows as empty.
      for (uint32_t c = 0; c < nx; ++c) {
        row[c] = map.is_valid(r, c) ? map.depth_um(r, c) : std::numeric_limits<float>::quiet_NaN();
      }
      if (TIFFWriteScanline(t.get(), row.data(), r, 0) < 0) {
        throw OutputError(
            fmt::format("{}: writing row {} failed ({})", path.string(), r, tiff_last_error()));
      }
    }
    if (!TIFFFlush(t.get())) throw OutputError(fmt::format("{}: flush failed", path.string()));
  });
}

LayerMap read_map_tiff(const fs::path& path, double fallback_pixel_size_um) {
  tiff_errors_reset();
  const std::string p = path.string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(fmt::format("{}: no such file", p));
  tiff_errors_reset();
  TiffPtr t(TIFFOpen(path.c_str(), "r"));
  if (!t) throw InputError(fmt::format("{}: not a readable TIFF ({})", p, tiff_last_error()));
  uint32_t nx = 0, ny = 0;
  uint16_t spp = 1, bps = 0, fmtv = SAMPLEFORMAT_UINT, planar = PLANARCONFIG_CONTIG;
  TIFFGetField(t.get(), TIFFTAG_IMAGEWIDTH, &nx);
  TIFFGetField(t.get(), TIFFTAG_IMAGELENGTH, &ny);
  TIFFGetFieldDefaulted(t.get(), TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(t.get(), TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(t.get(), TIFFTAG_SAMPLEFORMAT, &fmtv);
  TIFFGetFieldDefaulted(t.get(), TIFFTAG_PLANARCONFIG, &planar);
  if (spp != 1 || bps != 32 || fmtv != SAMPLEFORMAT_IEEEFP) {
    const char* kind = fmtv == SAMPLEFORMAT_IEEEFP ? "float"
                       : fmtv == SAMPLEFORMAT_INT  ? "signed integer"
                                                   : "unsigned integer";
    throw InputError(fmt::format(
        "{}: {} sample(s) per pixel of {}-bit {}; expected one 32-bit float sample per pixel "
        "(an effective-depth map in µm)",
        p, spp, bps, kind));
  }
  if (nx == 0 || ny == 0) throw InputError(fmt::format("{}: empty image", p));
  check_tiff_page(t.get(), fs::file_size(path, ec), p);
  LayerMap m;
  m.name = path.stem().string();
  m.depth_um.resize(ny, nx);
  if (TIFFIsTiled(t.get())) {
    uint32_t tw = 0, th = 0;
    TIFFGetField(t.get(), TIFFTAG_TILEWIDTH, &tw);
    TIFFGetField(t.get(), TIFFTAG_TILELENGTH, &th);
    std::vector<float> tile(static_cast<std::size_t>(TIFFTileSize(t.get()) / sizeof(float)) + 1);
    for (uint32_t y0 = 0; y0 < ny; y0 += th) {
      for (uint32_t x0 = 0; x0 < nx; x0 += tw) {
        if (TIFFReadTile(t.get(), tile.data(), x0, y0, 0, 0) < 0) {
          throw InputError(
              fmt::format("{}: tile at ({}, {}) unreadable ({})", p, x0, y0, tiff_last_error()));
        }
        for (uint32_t y = y0; y < std::min(ny, y0 + th); ++y) {
          for (uint32_t x = x0; x < std::min(nx, x0 + tw); ++x) {
            m.depth_um(y, x) = tile[static_cast<std::size_t>(y - y0) * tw + (x - x0)];
          }
        }
      }
    }
  } else {
    for (uint32_t r = 0; r < ny; ++r) {
      if (TIFFReadScanline(t.get(), m.depth_um.data() + static_cast<std::ptrdiff_t>(r) * nx, r, 0) <
          0) {
        throw InputError(fmt::format("{}: row {} unreadable, file truncated or corrupt ({})", p, r,
                                     tiff_last_error()));
      }
    }
  }
  // Pixel size.
  std::optional<double> px;
  float xres = 0.0f, yres = 0.0f;
  uint16_t unit = RESUNIT_INCH;
  const bool has_res = TIFFGetField(t.get(), TIFFTAG_XRESOLUTION, &xres) && xres > 0.0f;
  if (has_res) {
    if (!TIFFGetField(t.get(), TIFFTAG_YRESOLUTION, &yres)) yres = xres;
    TIFFGetFieldDefaulted(t.get(), TIFFTAG_RESOLUTIONUNIT, &unit);
    double per_unit_um = 0.0;
    char* desc = nullptr;
    std::string d;
    if (TIFFGetField(t.get(), TIFFTAG_IMAGEDESCRIPTION, &desc) && desc) d = desc;
    if (auto u = imagej_unit_um(d); u && d.rfind("ImageJ=", 0) == 0)
      per_unit_um = *u;
    else if (unit == RESUNIT_CENTIMETER)
      per_unit_um = 1e4;
    // Inch (also the TIFF default when ResolutionUnit is absent) is almost always a 72/300 dpi
    // display placeholder, never a detector pixel: treated as "no pixel size".
    if (per_unit_um > 0.0) {
      px = per_unit_um / xres;
      const double py = per_unit_um / yres;
      if (std::abs(*px - py) > 1e-4 * *px) {
        throw InputError(fmt::format("{}: pixels are not square ({} µm × {} µm)", p, *px, py));
      }
    }
  }
  if (fallback_pixel_size_um > 0.0) px = fallback_pixel_size_um;
  if (!px) {
    throw InputError(fmt::format(
        "{}: no pixel size in the TIFF resolution tags; give it with --pixel-size-um", p));
  }
  m.pixel_size_um = *px;
  return m;
}

std::vector<LayerMap> load_maps(const std::string& ref, const LoadOptions& options) {
  std::string file = ref, layer;
  std::error_code ec;
  if (!fs::exists(file, ec)) {
    const auto colon = ref.rfind(':');
    if (colon != std::string::npos && colon > 0) {
      file = ref.substr(0, colon);
      layer = ref.substr(colon + 1);
    }
  }
  if (!fs::is_regular_file(file, ec)) {
    throw InputError(
        fmt::format("{}: no such file (expected an HDF5 layer file or a float TIFF)", file));
  }
  char magic[8] = {};
  {
    std::ifstream in(file, std::ios::binary);
    in.read(magic, sizeof magic);
    if (in.gcount() < 4) throw InputError(fmt::format("{}: file too short to be a map", file));
  }
  const bool is_h5 = std::memcmp(magic, "\x89HDF\r\n\x1a\n", 8) == 0;
  const bool is_tiff = std::memcmp(magic, "II*\0", 4) == 0 || std::memcmp(magic, "MM\0*", 4) == 0 ||
                       std::memcmp(magic, "II+\0", 4) == 0 || std::memcmp(magic, "MM\0+", 4) == 0;
  std::vector<LayerMap> maps;
  if (is_h5) {
    if (!layer.empty())
      maps.push_back(read_layer_h5(file, layer));
    else
      maps = read_layers_h5(file);
  } else if (is_tiff) {
    if (!layer.empty())
      throw InputError(fmt::format("{}: a TIFF map has no layer '{}'", file, layer));
    maps.push_back(read_map_tiff(file, options.fallback_pixel_size_um));
  } else {
    throw InputError(fmt::format("{}: neither an HDF5 nor a TIFF file", file));
  }
  const std::string sha = sha256_file(file);
  for (auto& m : maps) {
    const std::string what = is_h5 ? fmt::format("{}:{}", file, m.name) : file;
    validate_layer_map(m, what, options.check);
    m.info.provenance["input_file"] = file;
    m.info.provenance["input_sha256"] = sha;
    m.info.provenance["input_format"] = is_h5 ? "hdf5" : "tiff";
  }
  return maps;
}

}  // namespace layerscope
