#pragma once
/// TOML configuration reader shared by the X-ray and DEM configs: typed lookups by dotted path
/// that remember every key asked for, so that whatever is left afterwards is reported as an
/// unknown key with its line (unknown keys are errors). toml++ does the parsing.
#include <fmt/format.h>

#include <toml++/toml.h>
#include <cstdint>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>

#include "layerscope/error.hpp"

namespace layerscope {

/// The whole text of a configuration file (ConfigError naming it if it cannot be read).
inline std::string read_config_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(fmt::format("{}: cannot open the configuration file", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Parses TOML text read from `file` (ConfigError "file:line:column: what" on a syntax error).
inline toml::table parse_toml(const std::string& text, const std::string& file) {
  try {
    return toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw ConfigError(fmt::format("{}:{}:{}: {}", file, e.source().begin.line,
                                  e.source().begin.column, e.description()));
  }
}

/// Reads values from a TOML table, remembering every key it was asked for, so that whatever is
/// left afterwards can be reported as unknown.
class ConfigReader {
 public:
  ConfigReader(const toml::table& root, std::string file) : root_(root), file_(std::move(file)) {}

  const toml::node* node(const std::string& path) {
    used_.insert(path);
    return root_.at_path(path).node();
  }
  template <class T>
  std::optional<T> get(const std::string& path) {
    const toml::node* n = node(path);
    if (!n) return std::nullopt;
    if constexpr (std::is_same_v<T, double>) {
      if (auto v = n->value<double>()) return *v;
    } else if constexpr (std::is_same_v<T, int>) {
      if (auto v = n->value<int64_t>()) return static_cast<int>(*v);
    } else if constexpr (std::is_same_v<T, bool>) {
      if (auto v = n->value<bool>()) return *v;
    } else {
      if (auto v = n->value<std::string>()) return *v;
    }
    throw ConfigError(fmt::format("{}: key '{}' (line {}) has the wrong type; expected {}", file_,
                                  path, n->source().begin.line, type_name<T>()));
  }
  template <class T>
  T get_or(const std::string& path, T def) {
    auto v = get<T>(path);
    return v ? *v : def;
  }
  template <class T>
  T require(const std::string& path) {
    auto v = get<T>(path);
    if (!v) throw ConfigError(fmt::format("{}: missing key '{}'", file_, path));
    return *v;
  }
  void mark_subtree(const std::string& path) { used_prefix_.insert(path); }

  /// Throws for the first key that nobody asked for.
  void check_unknown() const { walk(root_, ""); }
  const std::string& file() const { return file_; }

 private:
  template <class T>
  static const char* type_name() {
    if constexpr (std::is_same_v<T, double>)
      return "a number";
    else if constexpr (std::is_same_v<T, int>)
      return "an integer";
    else if constexpr (std::is_same_v<T, bool>)
      return "true or false";
    else
      return "a string";
  }
  void walk(const toml::table& t, const std::string& prefix) const {
    for (const auto& [k, v] : t) {
      const std::string path =
          prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      if (used_prefix_.count(path)) continue;
      if (const auto* sub = v.as_table()) {
        walk(*sub, path);
        continue;
      }
      if (const auto* arr = v.as_array(); arr && !used_.count(path)) {
        bool tables = !arr->empty();
        for (const auto& e : *arr)
          tables = tables && e.is_table();
        if (tables) {
          for (std::size_t i = 0; i < arr->size(); ++i) {
            walk(*arr->get(i)->as_table(), fmt::format("{}[{}]", path, i));
          }
          continue;
        }
      }
      if (!used_.count(path)) {
        throw ConfigError(
            fmt::format("{}: unknown key '{}' (line {})", file_, path, v.source().begin.line));
      }
    }
  }
  const toml::table& root_;
  std::string file_;
  std::set<std::string> used_, used_prefix_;
};

}  // namespace layerscope
