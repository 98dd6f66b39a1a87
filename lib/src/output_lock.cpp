#include "layerscope/output_lock.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "layerscope/error.hpp"

namespace layerscope {

namespace fs = std::filesystem;

namespace {
long holder_pid(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  return n > 0 ? std::strtol(buf, nullptr, 10) : 0;
}

/// The open file is still the one the path names (a releasing holder unlinks it).
bool still_named(int fd, const fs::path& path) {
  struct stat a {}, b {};
  return ::fstat(fd, &a) == 0 && ::stat(path.c_str(), &b) == 0 && a.st_dev == b.st_dev &&
         a.st_ino == b.st_ino;
}
}  // namespace

OutputLock::OutputLock(const fs::path& output, Wait wait, const std::string& busy,
                       void (*on_wait)(const std::string& output, long pid)) {
  const fs::path dir = output.has_parent_path() ? output.parent_path() : fs::path(".");
  path_ = dir / fmt::format(".{}.lock", output.filename().string());
  bool told = false;
  for (;;) {
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) {
      throw OutputError(
          fmt::format("{}: cannot create its lock {}: {}", output.string(), path_.string(),
                      std::strerror(errno)));
    }
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const long pid = holder_pid(fd_);
      if (wait == Wait::no) {
        ::close(fd_);
        fd_ = -1;
        throw OutputError(fmt::format("{}: {} by another layerscope process (pid {})",
                                      output.string(), busy, pid));
      }
      if (on_wait && !told) on_wait(output.string(), pid);
      told = true;
      if (::flock(fd_, LOCK_EX) != 0) {
        ::close(fd_);
        fd_ = -1;
        throw OutputError(fmt::format("{}: waiting for its lock failed: {}", output.string(),
                                      std::strerror(errno)));
      }
    }
    if (still_named(fd_, path_)) break;
    ::close(fd_);  // unlinked by the holder as it released it: take the new one
  }
  const std::string pid = fmt::format("{}\n", static_cast<long>(::getpid()));
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) < 0) {
    // (the pid only helps messages; the lock itself holds)
  }
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  ::unlink(path_.c_str());  // while still held: a waiter then finds the name gone and retries
  ::close(fd_);
}

}  // namespace layerscope
