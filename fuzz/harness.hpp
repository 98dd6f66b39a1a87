#pragma once
// Shared by the libFuzzer harnesses: the input written to a file of this process (the readers
// take paths), and the rule that a reader may refuse an input only with a layerscope::Error;
// anything else (std::bad_alloc, a logic error, a crash, a leak) is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "layerscope/error.hpp"
#include "layerscope/memory_budget.hpp"

namespace layerscope::fuzz {

/// The readers check every allocation an input asks for against the memory budget (by default
/// half the machine's memory); the harnesses set it to 256 MiB, below libFuzzer's malloc limit
/// (run.sh: -rss_limit_mb=1024), as `--max-memory 256M` would. An input asking for more must then
/// be refused with a layerscope::Error, not allocated.
inline const bool kBudgetSet = (set_memory_budget_bytes(256ULL << 20), true);

/// Writes the input to /tmp/layerscope-fuzz-<pid><suffix> and returns the path.
inline std::string to_file(const std::uint8_t* data, std::size_t size, const char* suffix) {
  const std::string path = "/tmp/layerscope-fuzz-" + std::to_string(::getpid()) + suffix;
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

/// Runs `read`; a layerscope::Error is a clean refusal.
template <class Read>
int refuse_cleanly(Read&& read) {
  try {
    read();
  } catch (const layerscope::Error&) {
  }
  return 0;
}

}  // namespace layerscope::fuzz
