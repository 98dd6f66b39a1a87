#pragma once
/// The memory budget of one allocation whose size an input file claims (a TIFF page, an HDF5
/// dataset, a stack frame): checked before anything is allocated, so that a header claiming
/// 100 000 × 100 000 pixels is an error naming the file, not a std::bad_alloc. Default: half the
/// machine's physical memory; `--max-memory` sets it.
#include <cstdint>
#include <string>

namespace layerscope {

/// The budget in bytes (default: half the physical memory, at least 256 MiB).
std::uint64_t memory_budget_bytes();
void set_memory_budget_bytes(std::uint64_t bytes);

/// "8G", "512M", "1.5GiB", "2e9" (bytes): K, M, G, T as powers of 1024, an optional "B"/"iB".
/// ConfigError naming `option` for anything else or a value below 1 MiB.
std::uint64_t parse_memory_size(const std::string& text, const std::string& option);

/// InputError "<what>: needs <bytes> for <shape>, more than the memory budget <budget> (raise it
/// with --max-memory)" when `bytes` exceeds the budget.
void check_memory_budget(double bytes, const std::string& what, const std::string& shape);

}  // namespace layerscope
