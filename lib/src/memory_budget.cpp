#include "layerscope/memory_budget.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cmath>

#include "layerscope/error.hpp"

namespace layerscope {
namespace {

std::uint64_t default_budget() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  const double ram = pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page)
                                           : 8.0 * (1ull << 30);
  return static_cast<std::uint64_t>(std::max(0.5 * ram, 256.0 * (1 << 20)));
}

std::atomic<std::uint64_t>& budget() {
  static std::atomic<std::uint64_t> b{default_budget()};
  return b;
}

std::string human(double bytes) {
  const char* unit[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB"};
  int k = 0;
  while (bytes >= 1024.0 && k < 5)
    bytes /= 1024.0, ++k;
  return fmt::format("{:.3g} {}", bytes, unit[k]);
}

}  // namespace

std::uint64_t memory_budget_bytes() {
  return budget().load();
}
void set_memory_budget_bytes(std::uint64_t bytes) {
  budget().store(bytes);
}

std::uint64_t parse_memory_size(const std::string& text, const std::string& option) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  std::string unit = text.substr(used);
  for (auto& c : unit)
    c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  if (unit.size() >= 2 && unit.substr(unit.size() - 2) == "IB")
    unit.resize(unit.size() - 2);
  else if (!unit.empty() && unit.back() == 'B')
    unit.pop_back();
  double scale = 0;
  if (unit.empty()) scale = 1;
  if (unit == "K") scale = 1024.0;
  if (unit == "M") scale = 1024.0 * 1024;
  if (unit == "G") scale = 1024.0 * 1024 * 1024;
  if (unit == "T") scale = 1024.0 * 1024 * 1024 * 1024;
  const double bytes = v * scale;
  if (used == 0 || scale == 0 || !std::isfinite(bytes) || bytes < 1024.0 * 1024 || bytes > 1e18) {
    throw ConfigError(fmt::format(
        "{} {}: expected a size of at least 1 MiB such as 512M, 8G or 2e9 (bytes)", option, text));
  }
  return static_cast<std::uint64_t>(bytes);
}

void check_memory_budget(double bytes, const std::string& what, const std::string& shape) {
  const auto b = static_cast<double>(memory_budget_bytes());
  if (bytes > b) {
    throw InputError(fmt::format(
        "{}: needs {} for {}, more than the memory budget {} (raise it with --max-memory)", what,
        human(bytes), shape, human(b)));
  }
}

}  // namespace layerscope
