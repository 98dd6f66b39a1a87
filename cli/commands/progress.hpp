#pragma once
// A progress bar on stderr for long work: drawn only when stderr is a terminal, at most 10 times a
// second; otherwise one summary line at the end.
#include <unistd.h>
#include <chrono>
#include <cstdio>
#include <string>

#include <fmt/format.h>

namespace layerscope::cli {

class Progress {
 public:
  Progress(std::string what, std::string unit) : what_(std::move(what)), unit_(std::move(unit)) {
    tty_ = ::isatty(STDERR_FILENO) != 0;
  }
  void operator()(std::size_t done, std::size_t total) {
    done_ = done;
    total_ = total;
    if (!tty_) return;
    const auto now = clock::now();
    if (done != total && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const double rate = s > 0 ? static_cast<double>(done) / s : 0.0;
    const int width = 30;
    const int fill =
        total ? static_cast<int>(width * static_cast<double>(done) / static_cast<double>(total))
              : 0;
    const double eta = rate > 0 && total > done ? static_cast<double>(total - done) / rate : 0.0;
    std::fprintf(stderr, "\r%s [%s%s] %zu/%zu %s  %.1f %s/s  ETA %.0f s ", what_.c_str(),
                 std::string(static_cast<std::size_t>(fill), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - fill), ' ').c_str(), done, total,
                 unit_.c_str(), rate, unit_.c_str(), eta);
    if (done == total) std::fputc('\n', stderr);
    std::fflush(stderr);
  }
  /// Summary line: "<what>: N <unit> in T s (R <unit>/s)".
  std::string summary() const {
    const double s = std::chrono::duration<double>(clock::now() - start_).count();
    return fmt::format("{}: {} {} in {:.2f} s ({:.1f} {}/s)", what_, done_, unit_, s,
                       s > 0 ? static_cast<double>(done_) / s : 0.0, unit_);
  }

 private:
  using clock = std::chrono::steady_clock;
  std::string what_, unit_;
  bool tty_ = false;
  std::size_t done_ = 0, total_ = 0;
  clock::time_point start_ = clock::now(), last_{};
};

}  // namespace layerscope::cli
