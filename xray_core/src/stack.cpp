#include "layerscope/xray/stack.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <glob.h>
#include <omp.h>
#include <sys/stat.h>
#include <tiffio.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/tiff_checks.hpp"
#include "layerscope/tiff_errors.hpp"

namespace layerscope::xray {

namespace fs = std::filesystem;

namespace {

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
  tiff_errors_reset();
  // "m": no memory mapping, so reading a page touches only that page's buffer (O(frame) RSS);
  // "c": no strip chopping, so a one-strip frame is read with one read() instead of ~400.
  Tiff t(TIFFOpen(file.c_str(), "rmc"));
  if (!t) {
    throw InputError(fmt::format("{} stack: {}: not a readable TIFF ({})", role, file,
                                 tiff_last_error().empty() ? "unknown error" : tiff_last_error()));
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

StackFormat first_frame_format(const std::string& spec, const std::string& role) {
  const std::string file = stack_files(spec).front();  // (stack_files throws when none)
  return format_of(open(file, role).get(),
                   fmt::format("{} stack: {}: frame 0 (page 0)", role, file));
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
  if (variance_frames < 2) return 0.0;
  const double n = static_cast<double>(variance_frames);
  const double m = (sum_for_sq.empty() ? sum[i] : sum_for_sq[i]) / n;
  return std::max(0.0, (sum_sq[i] - n * m * m) / (n - 1.0));
}

namespace {

/// The 16-bit pixel x of a row starting at any byte (frames in a file need not be 2-byte aligned;
/// memcpy compiles to an unaligned load).
inline std::uint32_t pixel_u16(const unsigned char* row, unsigned x) {
  std::uint16_t v;
  std::memcpy(&v, row + 2 * static_cast<std::size_t>(x), sizeof v);
  return v;
}

/// One row of 16-bit pixels (native byte order, at any alignment) into the integer sums (and
/// squares when `sq` is given).
inline void add_row_u16_body(const unsigned char* src, unsigned w, std::uint32_t* acc,
                             std::uint64_t* sq, std::uint8_t* sat, unsigned sat16) {
  if (sq) {
    for (unsigned x = 0; x < w; ++x) {
      const std::uint32_t v = pixel_u16(src, x);
      acc[x] += v;
      sq[x] += static_cast<std::uint64_t>(v * v);
      sat[x] |= static_cast<std::uint8_t>(v >= sat16);
    }
  } else {
    for (unsigned x = 0; x < w; ++x) {
      const std::uint32_t v = pixel_u16(src, x);
      acc[x] += v;
      sat[x] |= static_cast<std::uint8_t>(v >= sat16);
    }
  }
}

using AddRow = void (*)(const unsigned char*, unsigned, std::uint32_t*, std::uint64_t*,
                        std::uint8_t*, unsigned);

__attribute__((target("arch=x86-64-v4"), noinline)) void add_row_v4(const unsigned char* src,
                                                                    unsigned w, std::uint32_t* acc,
                                                                    std::uint64_t* sq,
                                                                    std::uint8_t* sat,
                                                                    unsigned sat16) {
  add_row_u16_body(src, w, acc, sq, sat, sat16);
}
__attribute__((target("arch=x86-64-v3"), noinline)) void add_row_v3(const unsigned char* src,
                                                                    unsigned w, std::uint32_t* acc,
                                                                    std::uint64_t* sq,
                                                                    std::uint8_t* sat,
                                                                    unsigned sat16) {
  add_row_u16_body(src, w, acc, sq, sat, sat16);
}
void add_row_v1(const unsigned char* src, unsigned w, std::uint32_t* acc, std::uint64_t* sq,
                std::uint8_t* sat, unsigned sat16) {
  add_row_u16_body(src, w, acc, sq, sat, sat16);
}

/// add_row_u16_body compiled for AVX-512 (x86-64-v4), AVX2 (v3) or baseline x86-64, the widest
/// this CPU runs (integer sums: the same result from each).
AddRow pick_add_row() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx2"))
    return add_row_v4;
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("bmi2")) return add_row_v3;
  return add_row_v1;
}
const AddRow add_row_u16 = pick_add_row();

/// Rows per band of the pread fast path: 32 rows of a 1536-pixel frame are 96 kB per frame read.
constexpr unsigned kBandRows = 32;

/// pread of exactly `n` bytes at `offset` (false on an error or a short file).
bool read_whole(int fd, unsigned char* dst, std::size_t n, std::uint64_t offset) {
  while (n > 0) {
    const ssize_t got = ::pread(fd, dst, n, static_cast<off_t>(offset));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    dst += got, n -= static_cast<std::size_t>(got), offset += static_cast<std::uint64_t>(got);
  }
  return true;
}

/// Running per-pixel sums of one stack. Fast path for 16-bit frames without binning: integer
/// accumulators (uint32 sums flushed to double every 65536 frames, uint64 sums of squares) read
/// straight from the strip buffer, rows in parallel — the sums are exact, and the memory traffic
/// per frame is about a third of a double-precision pass.
class Accumulator {
 public:
  void start(const StackFormat& f, const AccumulateOptions& o, const std::string& file,
             StackSums& s) {
    b_ = static_cast<unsigned>(o.binning);
    if (o.binning < 1) throw ConfigError("frames.binning must be ≥ 1");
    x0_ = o.crop ? static_cast<unsigned>((*o.crop)[0]) : 0;
    y0_ = o.crop ? static_cast<unsigned>((*o.crop)[1]) : 0;
    const unsigned cw = o.crop ? static_cast<unsigned>((*o.crop)[2]) : f.width;
    const unsigned ch = o.crop ? static_cast<unsigned>((*o.crop)[3]) : f.height;
    if (x0_ + cw > f.width || y0_ + ch > f.height) {
      throw ConfigError(fmt::format("frames.crop [{}, {}, {}, {}] exceeds the {}×{} frames of {}",
                                    x0_, y0_, cw, ch, f.width, f.height, file));
    }
    s.width = cw / b_;
    s.height = ch / b_;
    if (s.width == 0 || s.height == 0) {
      throw ConfigError(
          fmt::format("frames.binning {} leaves no pixel of a {}×{} region", b_, cw, ch));
    }
    n_ = static_cast<std::size_t>(s.width) * s.height;
    fast_ = !f.is_float && b_ == 1;
    var_limit_ = o.variance_frames;
    sat_ = o.saturation_dn;
    s.sum.assign(n_, 0.0);
    s.saturated.assign(n_, 0);
    if (var_limit_ > 0) s.sum_sq.assign(n_, 0.0);
    if (fast_) {
      acc_.assign(n_, 0);
      if (var_limit_ > 0) sq_.assign(n_, 0);
    } else {
      frame_.assign(n_, 0.0);
    }
  }

  /// Adds `rows` consecutive raw rows starting at raw row y (only those inside the crop count).
  void add_rows(StackSums& s, const unsigned char* data, std::size_t stride, unsigned y,
                unsigned rows, bool is_float) {
    const bool want_sq = s.frames < var_limit_;
    const unsigned y_end = y0_ + s.height * b_;
    const long lo = static_cast<long>(std::max(y, y0_)),
               hi = static_cast<long>(std::min(y + rows, y_end));
    if (lo >= hi) return;
    const unsigned W = s.width;
    if (fast_) {
      const auto sat16 = sat_ > 65535.0 ? 65536U : static_cast<unsigned>(std::ceil(sat_));
#pragma omp parallel for schedule(static) if (hi - lo > 64)
      for (long yy = lo; yy < hi; ++yy) {
        const unsigned char* src = data + static_cast<std::size_t>(yy - y) * stride + 2 * x0_;
        const std::size_t o = static_cast<std::size_t>(yy - y0_) * W;
        std::uint32_t* acc = acc_.data() + o;
        std::uint8_t* sat = s.saturated.data() + o;
        add_row_u16(src, W, acc, want_sq ? sq_.data() + o : nullptr, sat, sat16);
      }
      return;
    }
    for (long yy = lo; yy < hi; ++yy) {
      const unsigned char* row = data + static_cast<std::size_t>(yy - y) * stride;
      const std::size_t by = static_cast<std::size_t>(yy - y0_) / b_;
      double* dst = frame_.data() + by * W;
      std::uint8_t* sat = s.saturated.data() + by * W;
      for (unsigned x = 0; x < W * b_; ++x) {
        const double v = is_float ? reinterpret_cast<const float*>(row)[x0_ + x]
                                  : reinterpret_cast<const std::uint16_t*>(row)[x0_ + x];
        dst[x / b_] += v;
        sat[x / b_] |= static_cast<std::uint8_t>(v >= sat_);
      }
    }
  }

  bool fast() const {
    return fast_;
  }
  std::size_t var_limit() const {
    return var_limit_;
  }

  /// Adds a group of whole 16-bit frames of an open file (the frames' pixel offsets, rows of
  /// 2·raw_width bytes) band by band: the rows are cut into bands of kBandRows, the threads take
  /// whole bands, read a band of every frame of the group with pread into a buffer of their own
  /// and add them while the band's accumulators stay in the core's cache. The pages are copied
  /// once from the page cache, by both cores at once, and the sums' memory traffic is about the
  /// frame data alone. The first `squared` frames of the group also add to the sums of squares.
  /// A `first_task` (the file's hash, in file order) runs on the first thread before it joins
  /// the bands the others have left. Returns false (nothing counted) when a frame of the group
  /// could not be read whole or the task failed.
  bool add_group(StackSums& s, int fd, const std::uint64_t* offsets, std::size_t G,
                 std::size_t raw_width, std::size_t squared,
                 const std::function<bool()>& first_task = {}) {
    const unsigned W = s.width, H = s.height;
    const auto sat16 = sat_ > 65535.0 ? 65536U : static_cast<unsigned>(std::ceil(sat_));
    const std::size_t stride = 2 * raw_width;
    const long bands = static_cast<long>((H + kBandRows - 1) / kBandRows);
    bool all_read = true;
#pragma omp parallel
    {
      if (first_task && omp_get_thread_num() == 0 && !first_task()) {
#pragma omp atomic write
        all_read = false;
      }
      // The thread's band buffer, kept between groups (no fresh pages, no zeroing per group).
      static thread_local std::vector<unsigned char> buf;
      if (buf.size() < G * kBandRows * stride) buf.resize(G * kBandRows * stride);
#pragma omp for schedule(dynamic, 1)
      for (long band = 0; band < bands; ++band) {
        const unsigned y_lo = static_cast<unsigned>(band) * kBandRows;
        const unsigned rows = std::min(H, y_lo + kBandRows) - y_lo;
        const std::size_t bytes = rows * stride;
        bool ok = true;
        for (std::size_t g = 0; g < G && ok; ++g)
          ok = read_whole(fd, buf.data() + g * bytes, bytes,
                          offsets[g] + static_cast<std::uint64_t>(y_lo + y0_) * stride);
        if (!ok) {
#pragma omp atomic write
          all_read = false;
          continue;
        }
        for (std::size_t g = 0; g < G; ++g) {
          for (unsigned r = 0; r < rows; ++r) {
            const unsigned char* src = buf.data() + g * bytes + r * stride + 2 * x0_;
            const std::size_t o = static_cast<std::size_t>(y_lo + r) * W;
            add_row_u16(src, W, acc_.data() + o, g < squared ? sq_.data() + o : nullptr,
                        s.saturated.data() + o, sat16);
          }
        }
      }
    }
    if (!all_read) return false;
    count_added(s, G);
    return true;
  }

  /// Counts G frames just added: the uint32 sums flushed every 65536 frames, the variance closed
  /// after its last frame.
  void count_added(StackSums& s, std::size_t G) {
    for (std::size_t g = 0; g < G; ++g) {
      ++s.frames;
      if (s.frames % 65536 == 0) flush(s);
      if (s.frames == var_limit_) close_variance(s);
    }
  }

  /// Frames in the next group after `frames` frames: at most `g`, not past the next flush of the
  /// uint32 sums (every 65536 frames) nor past the end of the variance frames.
  std::size_t group_size(std::size_t frames, std::size_t g) const {
    g = std::min<std::size_t>(g, 65536 - frames % 65536);
    if (frames < var_limit_) g = std::min<std::size_t>(g, var_limit_ - frames);
    return g;
  }

  void end_frame(StackSums& s) {
    const bool want_sq = s.frames < var_limit_;
    if (!fast_) {
      for (std::size_t i = 0; i < n_; ++i) {
        s.sum[i] += frame_[i];
        if (want_sq) s.sum_sq[i] += frame_[i] * frame_[i];
        frame_[i] = 0.0;
      }
    }
    ++s.frames;
    if (fast_ && (s.frames % 65536 == 0)) flush(s);  // uint32 holds 65537 × 65535
    if (want_sq && s.frames == var_limit_) close_variance(s);
  }

  void finish(StackSums& s) {
    if (fast_) flush(s);
    if (s.frames < var_limit_) close_variance(s);
  }

 private:
  void flush(StackSums& s) {
    for (std::size_t i = 0; i < n_; ++i) {
      s.sum[i] += acc_[i];
      acc_[i] = 0;
    }
  }
  /// The variance frames are complete: fix sum_sq (and the matching sum) and stop squaring.
  void close_variance(StackSums& s) {
    if (variance_closed_) return;
    variance_closed_ = true;
    s.variance_frames = s.frames;
    if (fast_) {
      flush(s);
      for (std::size_t i = 0; i < n_; ++i)
        s.sum_sq[i] = static_cast<double>(sq_[i]);
      sq_.clear();
    }
    if (var_limit_ != static_cast<std::size_t>(-1)) s.sum_for_sq = s.sum;
  }

  unsigned b_ = 1, x0_ = 0, y0_ = 0;
  std::size_t n_ = 0, var_limit_ = 0;
  double sat_ = 65535;
  bool fast_ = false, variance_closed_ = false;
  std::vector<std::uint32_t> acc_;
  std::vector<std::uint64_t> sq_;
  std::vector<double> frame_;
};

/// Adds up to `max_pages` pages of `t`, starting at its current directory, to `s`.
void add_pages(TIFF* t, const std::string& file, const std::string& role,
               const AccumulateOptions& o, std::size_t max_pages, std::size_t total, StackSums& s,
               Accumulator& acc, std::vector<unsigned char>& buf, std::size_t first_page) {
  std::size_t page = first_page, done = 0;
  while (done < max_pages) {
    const std::string where =
        fmt::format("{} stack: {}: frame {} (page {})", role, file, s.frames, page);
    const StackFormat f = format_of(t, where);
    std::error_code ec;
    check_tiff_page(t, fs::file_size(file, ec), where);  // before a frame's buffers are sized
    if (s.frames == 0 && s.sum.empty()) {
      s.format = f;
      char* dt = nullptr;
      if (TIFFGetField(t, TIFFTAG_DATETIME, &dt) && dt) s.first_datetime = dt;
      acc.start(f, o, file, s);
    } else if (!(f == s.format)) {
      throw InputError(fmt::format("{}: frame is {}; the stack's first frame is {}", where,
                                   describe(f), describe(s.format)));
    }
    if (TIFFIsTiled(t))
      throw InputError(fmt::format("{}: tiled TIFF frames are not supported", where));
    uint32_t rps = f.height;
    TIFFGetFieldDefaulted(t, TIFFTAG_ROWSPERSTRIP, &rps);
    rps = std::min(rps, f.height);
    const std::size_t stride = static_cast<std::size_t>(TIFFScanlineSize(t));
    buf.resize(static_cast<std::size_t>(TIFFStripSize(t)));
    for (uint32_t y = 0; y < f.height; y += rps) {
      const unsigned rows = std::min(rps, f.height - y);
      tiff_errors_reset();
      const tstrip_t strip = TIFFComputeStrip(t, y, 0);
      const tmsize_t got =
          TIFFReadEncodedStrip(t, strip, buf.data(), static_cast<tmsize_t>(rows * stride));
      if (got < static_cast<tmsize_t>(rows * stride)) {
        throw InputError(fmt::format("{}: rows {}..{} unreadable: truncated or corrupt file ({})",
                                     where, y, y + rows - 1,
                                     tiff_last_error().empty() ? "short read" : tiff_last_error()));
      }
      acc.add_rows(s, buf.data(), stride, y, rows, f.is_float);
    }
    acc.end_frame(s);
    ++page;
    ++done;
    if (o.progress) o.progress(s.frames, total);
    if (done == max_pages) break;
    tiff_errors_reset();
    if (!TIFFReadDirectory(t)) {
      if (!tiff_last_error().empty()) {
        throw InputError(fmt::format("{} stack: {}: damaged page directory after page {} ({})",
                                     role, file, page - 1, tiff_last_error()));
      }
      break;
    }
  }
}

/// Bytes per read of the file's hash: a piece stays in the core's L2 cache while it is hashed.
constexpr std::size_t kHashPiece = 256 << 10;

/// The file's XXH3-128 digest taken in file order, piece by piece: hash_to(end) reads and hashes
/// [cursor, end).
class FileHash {
 public:
  explicit FileHash(int fd) : fd_(fd), h_(XXH3_createState(), XXH3_freeState), piece_(kHashPiece) {
    ok_ = h_ && XXH3_128bits_reset(h_.get()) == XXH_OK;
  }
  bool started() const { return ok_; }
  bool hash_to(std::uint64_t end) {
    while (cursor_ < end) {
      const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(kHashPiece, end - cursor_));
      if (!read_whole(fd_, piece_.data(), n, cursor_)) return false;
      XXH3_128bits_update(h_.get(), piece_.data(), n);
      cursor_ += n;
    }
    return true;
  }
  std::string digest() const { return xxh128_digest(h_.get()); }

 private:
  int fd_;
  std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> h_;
  std::vector<unsigned char> piece_;
  std::uint64_t cursor_ = 0;
  bool ok_ = false;
};

/// Fast path for uncompressed, native-byte-order 16-bit frames without binning: the IFDs are read
/// with libtiff, the pixel rows with pread in groups of frames (Accumulator::add_group), so memory
/// stays O(one frame) whatever the number of frames. (A read-only mapping of the file was slower:
/// filling the page tables of every 4 kB page costs more than copying it.) Returns false
/// (nothing consumed) when the file does not qualify.
bool accumulate_fast(const std::string& file, const std::string& role, const AccumulateOptions& o,
                     std::size_t total, StackSums& s, Accumulator& acc) {
  if (o.binning != 1) return false;
  std::vector<std::uint64_t> offsets;
  StackFormat fmt0;
  std::error_code size_ec;
  const std::uint64_t file_size = fs::file_size(file, size_ec);
  {
    Tiff t = open(file, role);
    if (TIFFIsByteSwapped(t.get()) || TIFFIsTiled(t.get())) return false;
    std::size_t page = 0;
    do {
      uint16_t comp = COMPRESSION_NONE, planar = PLANARCONFIG_CONTIG;
      TIFFGetFieldDefaulted(t.get(), TIFFTAG_COMPRESSION, &comp);
      TIFFGetFieldDefaulted(t.get(), TIFFTAG_PLANARCONFIG, &planar);
      const std::string where =
          fmt::format("{} stack: {}: frame {} (page {})", role, file, s.frames + page, page);
      const StackFormat f = format_of(t.get(), where);
      if (comp != COMPRESSION_NONE || f.is_float || TIFFIsTiled(t.get())) return false;
      check_tiff_page(t.get(), file_size, where);
      if (page == 0) {
        fmt0 = f;
      } else if (!(f == fmt0)) {
        return false;  // the general path reports the mismatch with its frame index
      }
      const uint64_t* off = nullptr;
      const uint64_t* cnt = nullptr;
      if (!TIFFGetField(t.get(), TIFFTAG_STRIPOFFSETS, &off) ||
          !TIFFGetField(t.get(), TIFFTAG_STRIPBYTECOUNTS, &cnt)) {
        return false;
      }
      const tstrip_t n = TIFFNumberOfStrips(t.get());
      std::uint64_t bytes = 0;
      for (tstrip_t k = 0; k < n; ++k) {
        if (off[k] != off[0] + bytes) return false;  // strips must be contiguous
        bytes += cnt[k];
      }
      if (bytes != 2ULL * f.width * f.height) return false;
      offsets.push_back(off[0]);
      ++page;
      tiff_errors_reset();
      if (!TIFFReadDirectory(t.get())) {
        if (!tiff_last_error().empty()) return false;
        break;
      }
    } while (true);
    if (s.sum.empty()) {
      s.format = fmt0;
      char* dt = nullptr;
      TIFFSetDirectory(t.get(), 0);
      if (TIFFGetField(t.get(), TIFFTAG_DATETIME, &dt) && dt) s.first_datetime = dt;
      acc.start(fmt0, o, file, s);
    } else if (!(fmt0 == s.format) || !acc.fast()) {
      return false;
    }
  }
  const int fd = ::open(file.c_str(), O_RDONLY);
  if (fd < 0) return false;
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    return false;
  }
  const auto size = static_cast<std::uint64_t>(st.st_size);
  const std::uint64_t frame_bytes = 2ULL * fmt0.width * fmt0.height;
  for (auto off : offsets) {
    if (off + frame_bytes > size) {
      ::close(fd);
      return false;  // truncated: the general path reports it with the frame index
    }
  }
  bool in_order = true;
  for (std::size_t k = 1; k < offsets.size(); ++k)
    in_order = in_order && offsets[k] >= offsets[k - 1] + frame_bytes;
  // With frames in file order the hash is taken while summing: for each group, the first thread
  // hashes the file up to the group's last frame (in pieces that stay in its cache) while the
  // others start on the group's bands, then joins them. The pages are read twice from the page
  // cache, which costs less than passing whole frames between the threads through memory.
  std::optional<FileHash> hash;
  if (o.hash_files && in_order) hash.emplace(fd);
  const auto fail = [&](const std::string& what) {
    ::close(fd);
    return InputError(fmt::format("{} stack: {}: {}", role, file, what));
  };
  if (hash && !hash->started()) throw fail("cannot start the hash");
  constexpr std::size_t kGroup = 8;
  for (std::size_t i = 0; i < offsets.size();) {
    const std::size_t g = acc.group_size(s.frames, std::min(kGroup, offsets.size() - i));
    const std::size_t squared = s.frames < acc.var_limit() ? g : 0;
    const std::size_t first = s.frames;
    const std::uint64_t end = offsets[i + g - 1] + frame_bytes;
    std::function<bool()> hash_group;
    if (hash) hash_group = [&] { return hash->hash_to(end); };
    if (!acc.add_group(s, fd, offsets.data() + i, g, fmt0.width, squared, hash_group))
      throw fail(fmt::format("frames {}..{}: unreadable or truncated", first, first + g - 1));
    i += g;
    if (o.progress) o.progress(s.frames, total);
  }
  if (hash && !hash->hash_to(size)) throw fail("unreadable after its last frame");
  ::close(fd);
  if (hash)
    s.file_hashes.push_back(hash->digest());
  else if (o.hash_files)
    s.file_hashes.push_back(xxh128_file(file));
  return true;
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
      Accumulator acc;
      std::vector<unsigned char> buf;
      add_pages(t.get(), file, role, one, 1, 1, s, acc, buf, index - seen);
      acc.finish(s);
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
  s.label = role;
  s.files = stack_files(spec);
  const std::size_t total = !o.progress            ? 0
                            : o.progress_total > 0 ? o.progress_total
                                                   : count_frames(spec, role);
  Accumulator acc;
  std::vector<unsigned char> buf;
  for (const auto& file : s.files) {
    if (accumulate_fast(file, role, o, total, s, acc)) continue;
    Tiff t = open(file, role);
    add_pages(t.get(), file, role, o, static_cast<std::size_t>(-1), total, s, acc, buf, 0);
    if (o.hash_files) s.file_hashes.push_back(xxh128_file(file));
  }
  if (s.frames == 0) throw InputError(fmt::format("{} stack: {}: no frame", role, spec));
  acc.finish(s);
  return s;
}

void write_stack_u16(const std::string& path, unsigned width, unsigned height, std::size_t frames,
                     const std::function<void(std::size_t, std::vector<std::uint16_t>&)>& frame,
                     const std::string& description) {
  tiff_errors_reset();
  const double bytes = 2.0 * width * height * static_cast<double>(frames);
  Tiff t(TIFFOpen(path.c_str(), bytes > 3.5e9 ? "w8" : "w"));
  if (!t) throw OutputError(fmt::format("{}: cannot create ({})", path, tiff_last_error()));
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
      throw OutputError(
          fmt::format("{}: writing frame {} failed ({})", path, i, tiff_last_error()));
    }
  }
}

const char* role_name(StackRole role) {
  static constexpr const char* kNames[] = {"dark", "baseline", "sample"};  // StackRole's order
  return kNames[static_cast<int>(role)];
}

}  // namespace layerscope::xray
