#include "layerscope/xray/stack.hpp"

#include <fmt/format.h>
#include <glob.h>
#include <tiffio.h>

#include <algorithm>
#include <cctype>
#include <cstdarg>
#include <filesystem>
#include <memory>

#include "layerscope/error.hpp"

namespace layerscope::xray {

namespace fs = std::filesystem;

namespace {

thread_local std::string tiff_error;
void on_error(const char* module, const char* f, va_list ap) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, f, ap);
  tiff_error = module ? fmt::format("{}: {}", module, buf) : std::string(buf);
}
void on_warning(const char*, const char*, va_list) {}
void handlers() {
  static const bool once = [] {
    TIFFSetErrorHandler(on_error);
    TIFFSetWarningHandler(on_warning);
    return true;
  }();
  (void)once;
}

struct Close {
  void operator()(TIFF* t) const { TIFFClose(t); }
};
using Tiff = std::unique_ptr<TIFF, Close>;

/// Natural order: runs of digits compare by value.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      std::size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2])))
        ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2])))
        ++j2;
      std::string na = a.substr(i, i2 - i), nb = b.substr(j, j2 - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = i2, j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i, ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

Tiff open(const std::string& file, const std::string& role) {
  handlers();
  tiff_error.clear();
  // "m": no memory mapping, so reading a page touches only that page's buffer (O(frame) RSS).
  Tiff t(TIFFOpen(file.c_str(), "rm"));
  if (!t) {
    throw InputError(fmt::format("{} stack: {}: not a readable TIFF ({})", role, file,
                                 tiff_error.empty() ? "unknown error" : tiff_error));
  }
  return t;
}

StackFormat format_of(TIFF* t, const std::string& where) {
  StackFormat f;
  uint32_t w = 0, h = 0;
  uint16_t bps = 0, spp = 1, sf = SAMPLEFORMAT_UINT;
  TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &w);
  TIFFGetField(t, TIFFTAG_IMAGELENGTH, &h);
  TIFFGetFieldDefaulted(t, TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(t, TIFFTAG_SAMPLEFORMAT, &sf);
  f.width = w, f.height = h, f.bits = bps;
  f.is_float = sf == SAMPLEFORMAT_IEEEFP;
  const bool ok = spp == 1 && ((bps == 16 && sf == SAMPLEFORMAT_UINT) || (bps == 32 && f.is_float));
  if (!ok) {
    throw InputError(
        fmt::format("{}: {} sample(s) of {}-bit {}; expected single-channel 16-bit "
                    "unsigned (or 32-bit float) detector frames",
                    where, spp, bps,
                    f.is_float               ? "float"
                    : sf == SAMPLEFORMAT_INT ? "signed"
                                             : "unsigned"));
  }
  if (w == 0 || h == 0) throw InputError(fmt::format("{}: empty frame", where));
  return f;
}

std::string describe(const StackFormat& f) {
  return fmt::format("{}×{} px, {}-bit {}", f.width, f.height, f.bits,
                     f.is_float ? "float" : "unsigned");
}

}  // namespace

std::vector<std::string> stack_files(const std::string& spec) {
  std::vector<std::string> files;
  std::error_code ec;
  if (fs::is_directory(spec, ec)) {
    for (const auto& e : fs::directory_iterator(spec)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(),
                     [](unsigned char c) { return std::tolower(c); });
      if (e.is_regular_file() && (ext == ".tif" || ext == ".tiff"))
        files.push_back(e.path().string());
    }
    if (files.empty()) throw InputError(fmt::format("{}: folder holds no .tif/.tiff frame", spec));
  } else if (spec.find_first_of("*?[") != std::string::npos) {
    glob_t g{};
    const int rc = ::glob(spec.c_str(), 0, nullptr, &g);
    for (std::size_t i = 0; rc == 0 && i < g.gl_pathc; ++i)
      files.emplace_back(g.gl_pathv[i]);
    globfree(&g);
    if (files.empty()) throw InputError(fmt::format("{}: pattern matches no file", spec));
  } else {
    if (!fs::is_regular_file(spec, ec)) throw InputError(fmt::format("{}: no such file", spec));
    return {spec};
  }
  std::sort(files.begin(), files.end(), natural_less);
  return files;
}

std::size_t count_frames(const std::string& spec, const std::string& role) {
  std::size_t n = 0;
  for (const auto& f : stack_files(spec))
    n += TIFFNumberOfDirectories(open(f, role).get());
  return n;
}

std::size_t StackSums::saturated_pixels() const {
  return static_cast<std::size_t>(std::count(saturated.begin(), saturated.end(), 1));
}

double StackSums::variance(std::size_t i) const {
  if (frames < 2) return 0.0;
  const double n = static_cast<double>(frames);
  const double m = sum[i] / n;
  return std::max(0.0, (sum_sq[i] - n * m * m) / (n - 1.0));
}

namespace {

/// Adds up to `max_pages` pages of `t`, starting at its current directory, to `s`.
void add_pages(TIFF* t, const std::string& file, const std::string& role,
               const AccumulateOptions& o, std::size_t max_pages, std::size_t total, StackSums& s,
               std::vector<unsigned char>& row, std::vector<double>& binned,
               std::size_t first_page) {
  const int b = o.binning;
  if (b < 1) throw ConfigError("frames.binning must be ≥ 1");
  const auto ub = static_cast<unsigned>(b);
  std::size_t page = first_page, done = 0;
  while (done < max_pages) {
    const std::string where =
        fmt::format("{} stack: {}: frame {} (page {})", role, file, s.frames, page);
    const StackFormat f = format_of(t, where);
    if (s.frames == 0 && s.sum.empty()) {
      s.format = f;
      char* dt = nullptr;
      if (TIFFGetField(t, TIFFTAG_DATETIME, &dt) && dt) s.first_datetime = dt;
    } else if (!(f == s.format)) {
      throw InputError(fmt::format("{}: frame is {}; the stack's first frame is {}", where,
                                   describe(f), describe(s.format)));
    }
    const unsigned x0 = o.crop ? static_cast<unsigned>((*o.crop)[0]) : 0;
    const unsigned y0 = o.crop ? static_cast<unsigned>((*o.crop)[1]) : 0;
    const unsigned cw = o.crop ? static_cast<unsigned>((*o.crop)[2]) : f.width;
    const unsigned ch = o.crop ? static_cast<unsigned>((*o.crop)[3]) : f.height;
    if (x0 + cw > f.width || y0 + ch > f.height) {
      throw ConfigError(fmt::format("frames.crop [{}, {}, {}, {}] exceeds the {}×{} frames of {}",
                                    x0, y0, cw, ch, f.width, f.height, file));
    }
    if (s.sum.empty()) {
      s.width = cw / ub;
      s.height = ch / ub;
      if (s.width == 0 || s.height == 0) {
        throw ConfigError(
            fmt::format("frames.binning {} leaves no pixel of a {}×{} region", b, cw, ch));
      }
      s.sum.assign(static_cast<std::size_t>(s.width) * s.height, 0.0);
      s.sum_sq.assign(s.sum.size(), 0.0);
      s.saturated.assign(s.sum.size(), 0);
      binned.assign(s.sum.size(), 0.0);
    }
    if (TIFFIsTiled(t))
      throw InputError(fmt::format("{}: tiled TIFF frames are not supported", where));
    row.resize(static_cast<std::size_t>(TIFFScanlineSize(t)));
    std::fill(binned.begin(), binned.end(), 0.0);
    const unsigned used_h = s.height * ub, used_w = s.width * ub;
    for (unsigned y = 0; y < y0 + used_h; ++y) {
      tiff_error.clear();
      if (TIFFReadScanline(t, row.data(), y, 0) < 0) {
        throw InputError(fmt::format("{}: row {} unreadable: truncated or corrupt file ({})", where,
                                     y, tiff_error));
      }
      if (y < y0) continue;
      const std::size_t by = (y - y0) / ub;
      double* dst = binned.data() + by * s.width;
      std::uint8_t* sat = s.saturated.data() + by * s.width;
      if (f.is_float) {
        const float* src = reinterpret_cast<const float*>(row.data()) + x0;
        for (unsigned x = 0; x < used_w; ++x) {
          const double v = src[x];
          dst[x / ub] += v;
          sat[x / ub] |= static_cast<std::uint8_t>(v >= o.saturation_dn);
        }
      } else if (b == 1) {
        const std::uint16_t* src = reinterpret_cast<const std::uint16_t*>(row.data()) + x0;
        for (unsigned x = 0; x < used_w; ++x) {
          const double v = src[x];
          dst[x] = v;
          sat[x] |= static_cast<std::uint8_t>(v >= o.saturation_dn);
        }
      } else {
        const std::uint16_t* src = reinterpret_cast<const std::uint16_t*>(row.data()) + x0;
        for (unsigned x = 0; x < used_w; ++x) {
          const double v = src[x];
          dst[x / ub] += v;
          sat[x / ub] |= static_cast<std::uint8_t>(v >= o.saturation_dn);
        }
      }
    }
    double* sum = s.sum.data();
    double* sq = s.sum_sq.data();
    const double* v = binned.data();
    const std::size_t n = s.sum.size();
    for (std::size_t i = 0; i < n; ++i) {
      sum[i] += v[i];
      sq[i] += v[i] * v[i];
    }
    ++s.frames;
    ++page;
    ++done;
    if (o.progress) o.progress(s.frames, total);
    if (done == max_pages) break;
    tiff_error.clear();
    if (!TIFFReadDirectory(t)) {
      if (!tiff_error.empty()) {
        throw InputError(fmt::format("{} stack: {}: damaged page directory after page {} ({})",
                                     role, file, page - 1, tiff_error));
      }
      break;
    }
  }
}

}  // namespace

std::vector<double> read_frame(const std::string& spec, const std::string& role, std::size_t index,
                               const AccumulateOptions& options, unsigned& width,
                               unsigned& height) {
  std::size_t seen = 0;
  for (const auto& file : stack_files(spec)) {
    Tiff t = open(file, role);
    const std::size_t pages = TIFFNumberOfDirectories(t.get());
    if (index < seen + pages) {
      if (!TIFFSetDirectory(t.get(), static_cast<tdir_t>(index - seen))) {
        throw InputError(fmt::format("{} stack: {}: page {} unreadable", role, file, index - seen));
      }
      AccumulateOptions one = options;
      one.progress = {};
      StackSums s;
      std::vector<unsigned char> row;
      std::vector<double> binned;
      add_pages(t.get(), file, role, one, 1, 1, s, row, binned, index - seen);
      width = s.width;
      height = s.height;
      return s.sum;
    }
    seen += pages;
  }
  throw InputError(
      fmt::format("{} stack: {}: has {} frames; frame {} requested", role, spec, seen, index));
}

StackSums accumulate_stack(const std::string& spec, const std::string& role,
                           const AccumulateOptions& o) {
  StackSums s;
  s.role = role;
  s.files = stack_files(spec);
  const std::size_t total = o.progress ? count_frames(spec, role) : 0;
  std::vector<unsigned char> row;
  std::vector<double> binned;
  for (const auto& file : s.files) {
    Tiff t = open(file, role);
    add_pages(t.get(), file, role, o, static_cast<std::size_t>(-1), total, s, row, binned, 0);
  }
  if (s.frames == 0) throw InputError(fmt::format("{} stack: {}: no frame", role, spec));
  return s;
}

void write_stack_u16(const std::string& path, unsigned width, unsigned height, std::size_t frames,
                     const std::function<void(std::size_t, std::vector<std::uint16_t>&)>& frame,
                     const std::string& description) {
  handlers();
  const double bytes = 2.0 * width * height * static_cast<double>(frames);
  Tiff t(TIFFOpen(path.c_str(), bytes > 3.5e9 ? "w8" : "w"));
  if (!t) throw OutputError(fmt::format("{}: cannot create ({})", path, tiff_error));
  std::vector<std::uint16_t> buf(static_cast<std::size_t>(width) * height);
  for (std::size_t i = 0; i < frames; ++i) {
    frame(i, buf);
    TIFFSetField(t.get(), TIFFTAG_IMAGEWIDTH, width);
    TIFFSetField(t.get(), TIFFTAG_IMAGELENGTH, height);
    TIFFSetField(t.get(), TIFFTAG_BITSPERSAMPLE, 16);
    TIFFSetField(t.get(), TIFFTAG_SAMPLESPERPIXEL, 1);
    TIFFSetField(t.get(), TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT);
    TIFFSetField(t.get(), TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    TIFFSetField(t.get(), TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(t.get(), TIFFTAG_ROWSPERSTRIP, height);
    TIFFSetField(t.get(), TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
    TIFFSetField(t.get(), TIFFTAG_PAGENUMBER, static_cast<uint16_t>(i),
                 static_cast<uint16_t>(frames));
    if (i == 0 && !description.empty())
      TIFFSetField(t.get(), TIFFTAG_IMAGEDESCRIPTION, description.c_str());
    if (TIFFWriteEncodedStrip(t.get(), 0, buf.data(), static_cast<tmsize_t>(buf.size() * 2)) < 0 ||
        !TIFFWriteDirectory(t.get())) {
      throw OutputError(fmt::format("{}: writing frame {} failed ({})", path, i, tiff_error));
    }
  }
}

}  // namespace layerscope::xray
