#pragma once
// Text readers shared by the particle-file readers (dumps, CSV, LAMMPS data files): a line reader
// over zlib (plain and gzip files alike), field splitting and number parsing with errors that
// name the file, the line and the field. Internal to dem_core.
#include <fmt/format.h>
#include <zlib.h>

#include <charconv>
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "layerscope/error.hpp"

namespace layerscope::dem {

/// Line reader over zlib's gzFile, which reads plain and gzip-compressed files alike.
class LineReader {
 public:
  explicit LineReader(const std::string& path) : path_(path) {
    f_ = gzopen(path.c_str(), "rb");
    if (!f_) throw InputError(fmt::format("{}: cannot open", path));
    gzbuffer(f_, 1 << 17);
  }
  ~LineReader() {
    if (f_) gzclose(f_);
  }
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;
  bool next(std::string& line) {
    line.clear();
    char buf[8192];
    while (gzgets(f_, buf, sizeof buf)) {
      line += buf;
      if (!line.empty() && line.back() == '\n') break;
    }
    if (line.empty()) {
      int err = 0;
      const char* msg = gzerror(f_, &err);
      if (err != Z_OK && err != Z_STREAM_END) {
        throw InputError(fmt::format("{}: read error after line {}: {}", path_, line_, msg));
      }
      return false;
    }
    while (!line.empty() && (line.back() == '\n' || line.back() == '\r'))
      line.pop_back();
    ++line_;
    return true;
  }
  long line_number() const { return line_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  gzFile f_ = nullptr;
  long line_ = 0;
};

inline std::vector<std::string_view> split(std::string_view s, const char* delims = " \t") {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    i = s.find_first_not_of(delims, i);
    if (i == std::string_view::npos) break;
    const std::size_t j = s.find_first_of(delims, i);
    out.push_back(s.substr(i, j == std::string_view::npos ? s.size() - i : j - i));
    i = j;
  }
  return out;
}

inline bool parse_double(std::string_view s, double& v) {
  while (!s.empty() && s.front() == '+')
    s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc{} && r.ptr == s.data() + s.size();
}

/// A finite number, or an InputError naming the file, the line and the field.
inline double number(std::string_view s, const LineReader& in, const char* what) {
  double v = 0;
  if (!parse_double(s, v) || !std::isfinite(v)) {
    throw InputError(fmt::format("{}:{}: expected a finite number for {}, found '{}'", in.path(),
                                 in.line_number(), what, s));
  }
  return v;
}

/// A whole number in [lo, hi] (checked before the conversion, so no value is undefined), or an
/// InputError naming the file, the line and the field.
inline long long whole_number(std::string_view s, const LineReader& in, const char* what,
                              double lo = -9.0e15, double hi = 9.0e15) {
  const double v = number(s, in, what);
  if (!(v >= lo && v <= hi) || v != std::floor(v)) {
    throw InputError(fmt::format("{}:{}: {} = '{}'; expected a whole number from {} to {}",
                                 in.path(), in.line_number(), what, s, lo, hi));
  }
  return static_cast<long long>(v);
}

inline std::string trim(std::string s) {
  const auto a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return {};
  return s.substr(a, s.find_last_not_of(" \t") - a + 1);
}

}  // namespace layerscope::dem
