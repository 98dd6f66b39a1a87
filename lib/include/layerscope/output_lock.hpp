#pragma once
/// An exclusive lock on an output shared by processes: flock(2) on ".<name>.lock" beside it,
/// holding the holder's pid. While one process holds it no other layerscope process writes that
/// output (it refuses, naming the holder) or settles that heap (it waits, then reuses the heap).
/// The lock file is removed on release; one left by a killed process is taken over (the kernel
/// released its lock).
#include <filesystem>
#include <string>

namespace layerscope {

class OutputLock {
 public:
  enum class Wait { no, yes };
  /// Takes the lock of `output`. Wait::no: OutputError when another process holds it ("<output>:
  /// <busy> by process <pid>"). Wait::yes: `on_wait(pid)` once, then blocks until it is free.
  OutputLock(const std::filesystem::path& output, Wait wait, const std::string& busy,
             void (*on_wait)(const std::string& output, long pid) = nullptr);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace layerscope
