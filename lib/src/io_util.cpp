#include <fcntl.h>
#include <fmt/format.h>
#include <nettle/sha2.h>
#include <sys/statvfs.h>
#include <unistd.h>
#include <xxhash.h>

#include <cerrno>
#include <cstring>

#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"

namespace layerscope {

namespace {
/// Calls `add` with the file's bytes, 1 MiB at a time, in order (InputError if unreadable).
void for_each_block(const fs::path& path,
                    const std::function<void(const char*, std::size_t)>& add) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open for reading", path.string()));
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (const auto got = in.gcount(); got > 0) add(buf.data(), static_cast<std::size_t>(got));
  }
  if (in.bad()) throw InputError(fmt::format("{}: read error", path.string()));
}
}  // namespace

std::string xxh128_digest(const void* state) {
  const XXH128_hash_t h = XXH3_128bits_digest(static_cast<const XXH3_state_t*>(state));
  XXH128_canonical_t c;
  XXH128_canonicalFromHash(&c, h);
  std::string hex = "xxh128:";
  for (const unsigned char b : c.digest)
    hex += fmt::format("{:02x}", b);
  return hex;
}

std::string xxh128_file(const fs::path& path) {
  std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> st(XXH3_createState(), XXH3_freeState);
  if (!st || XXH3_128bits_reset(st.get()) != XXH_OK)
    throw InputError(fmt::format("{}: cannot start the hash", path.string()));
  for_each_block(path, [&](const char* p, std::size_t n) { XXH3_128bits_update(st.get(), p, n); });
  return xxh128_digest(st.get());
}

namespace {
/// " (no space left on the file system holding DIR)" when it has no free block, else "".
std::string full_disk_note(const fs::path& dir) {
  struct statvfs s {};
  if (::statvfs(dir.c_str(), &s) == 0 && s.f_bavail == 0)
    return fmt::format(" (no space left on the file system holding {})", dir.string());
  return "";
}

/// Inside a catch block of a write to `tmp` for `target`: an OutputError again with the target
/// named instead of the temporary and the full-disk note; any other error as it was.
[[noreturn]] void rethrow_for_target(const fs::path& tmp, const fs::path& target,
                                     const fs::path& dir) {
  try {
    throw;
  } catch (const OutputError& e) {
    std::string m = e.what();
    for (auto at = m.find(tmp.string()); at != std::string::npos; at = m.find(tmp.string()))
      m.replace(at, tmp.string().size(), target.string());
    const std::string note =
        m.find("no space left") == std::string::npos ? full_disk_note(dir) : "";
    throw OutputError(m + note);
  } catch (const fs::filesystem_error& e) {
    throw OutputError(
        fmt::format("{}: {}{}", target.string(), e.code().message(), full_disk_note(dir)));
  }
}

/// fsync of a finished temporary (its data on disk before a name points at it).
void sync_file(const fs::path& tmp, const fs::path& target) {
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd < 0) return;  // (a writer that made a directory or nothing)
  const int rc = ::fsync(fd), err = errno;
  ::close(fd);
  if (rc != 0 && err != EINVAL) {
    throw OutputError(
        fmt::format("{}: cannot flush to disk: {}", target.string(), std::strerror(err)));
  }
}
}  // namespace

void write_text_file(const fs::path& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f)
    throw OutputError(fmt::format("{}: cannot create: {}", path.string(), std::strerror(errno)));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  int err = ok ? 0 : errno;
  if (std::fclose(f) != 0 && err == 0) err = errno;
  if (!ok || err != 0) {
    throw OutputError(
        fmt::format("{}: write failed: {}", path.string(), std::strerror(err != 0 ? err : EIO)));
  }
}

void write_atomically(const fs::path& target, bool force,
                      const std::function<void(const fs::path& tmp)>& writer) {
  std::error_code ec;
  if (fs::exists(target, ec) && !force) {
    throw OutputError(
        fmt::format("{}: exists; refusing to overwrite it (use --force)", target.string()));
  }
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  if (!fs::is_directory(dir, ec)) {
    throw OutputError(
        fmt::format("{}: directory {} does not exist", target.string(), dir.string()));
  }
  std::random_device rd;
  const fs::path tmp = dir / fmt::format(".{}.tmp-{}-{:08x}", target.filename().string(),
                                         static_cast<long>(::getpid()), rd());
  try {
    writer(tmp);
    sync_file(tmp, target);  // data on disk before the name points at it
    // Without --force the rename itself refuses an existing target (no check-then-act race).
    const unsigned flags = force ? 0U : RENAME_NOREPLACE;
    if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, target.c_str(), flags) != 0) {
      const int err = errno;
      if (err == EEXIST) {
        throw OutputError(
            fmt::format("{}: exists; refusing to overwrite it (use --force)", target.string()));
      }
      throw OutputError(fmt::format("{}: cannot move the finished file into place: {}",
                                    target.string(), std::strerror(err)));
    }
  } catch (...) {
    try {
      rethrow_for_target(tmp, target, dir);  // (the note before the space is freed)
    } catch (...) {
      fs::remove(tmp, ec);
      throw;
    }
  }
}

void write_text_atomically(const fs::path& target, bool force, const std::string& text) {
  write_atomically(target, force, [&](const fs::path& tmp) { write_text_file(tmp, text); });
}

std::string sha256_file(const fs::path& path) {
  sha256_ctx ctx;
  sha256_init(&ctx);
  for_each_block(path, [&](const char* p, std::size_t n) {
    sha256_update(&ctx, n, reinterpret_cast<const uint8_t*>(p));
  });
  uint8_t digest[SHA256_DIGEST_SIZE];
  sha256_digest(&ctx, SHA256_DIGEST_SIZE, digest);
  std::string hex = "sha256:";
  for (uint8_t b : digest)
    hex += fmt::format("{:02x}", b);
  return hex;
}

namespace {
fs::path sibling(const fs::path& target, const char* what) {
  std::random_device rd;
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  return dir / fmt::format(".{}.{}-{}-{:08x}", target.filename().string(), what,
                           static_cast<long>(::getpid()), rd());
}
}  // namespace

void write_files_together(const std::vector<FileWriter>& files, bool force) {
  std::error_code ec;
  for (const auto& f : files) {
    if (fs::exists(f.target, ec) && !force) {
      throw OutputError(
          fmt::format("{}: exists; refusing to overwrite it (use --force)", f.target.string()));
    }
    const fs::path dir = f.target.has_parent_path() ? f.target.parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec)) {
      throw OutputError(
          fmt::format("{}: directory {} does not exist", f.target.string(), dir.string()));
    }
  }
  std::vector<fs::path> tmps, olds(files.size());
  std::size_t committed = 0;
  auto clean = [&] {
    for (const auto& t : tmps)
      fs::remove(t, ec);
  };
  try {
    for (const auto& f : files) {
      tmps.push_back(sibling(f.target, "tmp"));
      try {
        f.write(tmps.back());
        sync_file(tmps.back(), f.target);
      } catch (...) {
        const fs::path dir = f.target.has_parent_path() ? f.target.parent_path() : fs::path(".");
        rethrow_for_target(tmps.back(), f.target, dir);
      }
    }
    for (; committed < files.size(); ++committed) {
      const fs::path& target = files[committed].target;
      if (fs::exists(target, ec)) {
        olds[committed] = sibling(target, "old");
        if (::rename(target.c_str(), olds[committed].c_str()) != 0) {
          olds[committed].clear();
          throw OutputError(fmt::format("{}: cannot move the previous file aside: {}",
                                        target.string(), std::strerror(errno)));
        }
      }
      const unsigned flags = force ? 0U : RENAME_NOREPLACE;
      if (::renameat2(AT_FDCWD, tmps[committed].c_str(), AT_FDCWD, target.c_str(), flags) != 0) {
        throw OutputError(fmt::format("{}: cannot move the finished file into place: {}",
                                      target.string(), std::strerror(errno)));
      }
    }
  } catch (...) {
    // Undo: the renamed files removed, the previous ones back, the temporaries gone.
    for (std::size_t k = 0; k <= committed && k < files.size(); ++k) {
      if (k < committed) fs::remove(files[k].target, ec);
      if (!olds[k].empty()) ::rename(olds[k].c_str(), files[k].target.c_str());
    }
    clean();
    throw;
  }
  for (const auto& o : olds)
    if (!o.empty()) fs::remove(o, ec);
}

}  // namespace layerscope
