// Sweep manifests, member expansion and ids, estimates, and the plan directory (sweep.hpp).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "layerscope/config_reader.hpp"
#include "layerscope/dem/repose.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/store.hpp"
#include "layerscope/studies/sweep.hpp"
#include "layerscope/version.hpp"

namespace layerscope::studies {
namespace {

using json = nlohmann::ordered_json;

int line_of(const toml::node& n) {
  return static_cast<int>(n.source().begin.line);
}

AxisValue axis_value(const toml::node& n, const std::string& where) {
  AxisValue v;
  if (const auto i = n.value_exact<int64_t>()) {
    v.number = static_cast<double>(*i), v.integer = true, v.text = std::to_string(*i);
  } else if (const auto d = n.value_exact<double>()) {
    v.number = *d, v.text = fmt::format("{}", *d);
  } else if (const auto s = n.value_exact<std::string>()) {
    v.text = *s;
  } else if (const auto b = n.value_exact<bool>()) {
    v.text = *b ? "true" : "false";
  } else {
    throw ConfigError(
        fmt::format("{} (line {}): expected a number, a string or true/false", where, line_of(n)));
  }
  return v;
}

/// The value as a TOML node of the type it was written with.
void set_key(toml::table& t, const std::string& key, const AxisValue& v) {
  toml::table* at = &t;
  std::size_t from = 0;
  for (std::size_t dot; (dot = key.find('.', from)) != std::string::npos; from = dot + 1) {
    const std::string part = key.substr(from, dot - from);
    if (!at->contains(part)) at->insert(part, toml::table{});
    at = (*at)[part].as_table();
    if (!at) throw ConfigError(fmt::format("key '{}': '{}' is not a table", key, part));
  }
  const std::string leaf = key.substr(from);
  if (v.integer)
    at->insert_or_assign(leaf, static_cast<int64_t>(*v.number));
  else if (v.number)
    at->insert_or_assign(leaf, *v.number);
  else if (v.text == "true" || v.text == "false")
    at->insert_or_assign(leaf, v.text == "true");
  else
    at->insert_or_assign(leaf, v.text);
}

/// A member's label part for a key: short names for the seed's swept keys.
std::string label_part(const std::string& key, const AxisValue& v) {
  std::string s;
  if (key == "material.preset") {
    std::string t = v.text;
    std::transform(t.begin(), t.end(), t.begin(), ::tolower);
    s = t.find("ti") != std::string::npos   ? "ti64"
        : t.find("al") != std::string::npos ? "alsimg"
                                            : t;
  } else {
    static const std::map<std::string, std::string> kShort = {
        {"material.surface_energy_mj_m2", "g"},
        {"spreader.rpm", "rpm"},
        {"spreader.traverse_mm_s", "v"},
        {"seed", "s"},
        {"spreader.kind", ""}};
    const auto it = kShort.find(key);
    const std::string name = it != kShort.end() ? it->second : key.substr(key.rfind('.') + 1);
    s = name + (v.number ? fmt::format("{:g}", *v.number) : v.text);
  }
  for (char& ch : s)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '-' && ch != '_')
      ch = '_';
  return s;
}

/// The order of the label parts: the seed's keys first, as in "m007-ti64-g0.64-rpm500-v5".
int label_rank(const std::string& key) {
  static const std::vector<std::string> kOrder = {"material.preset",
                                                  "material.surface_energy_mj_m2", "spreader.rpm",
                                                  "spreader.traverse_mm_s", "seed"};
  const auto it = std::find(kOrder.begin(), kOrder.end(), key);
  return it == kOrder.end() ? static_cast<int>(kOrder.size())
                            : static_cast<int>(it - kOrder.begin());
}

std::string member_id(std::size_t index,
                      const std::vector<std::pair<std::string, AxisValue>>& keys) {
  std::vector<std::pair<std::string, AxisValue>> sorted = keys;
  std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) {
    return label_rank(a.first) < label_rank(b.first);
  });
  std::string id = fmt::format("m{:03d}", index);
  for (const auto& [k, v] : sorted)
    id += "-" + label_part(k, v);
  return id;
}

struct ManifestText {
  toml::table base;                   // the base configuration's table
  std::optional<std::string> preset;  // base_preset
  std::string base_source;            // for messages
  MemberKind kind = MemberKind::spread;
};

constexpr const char* kind_name(MemberKind k) {
  return k == MemberKind::repose ? "repose" : "spread";
}

/// `kind` ("spread", the default, or "repose"); ConfigError naming the file and line otherwise.
MemberKind read_kind(const toml::table& root, const std::string& file) {
  const auto* n = root.get("kind");
  if (!n) return MemberKind::spread;
  const auto s = n->value<std::string>();
  if (s && *s == "spread") return MemberKind::spread;
  if (s && *s == "repose") return MemberKind::repose;
  throw ConfigError(
      fmt::format("{}: 'kind' (line {}) must be \"spread\" or \"repose\"", file, line_of(*n)));
}

ManifestText read_base(const toml::table& root, const fs::path& manifest) {
  ManifestText b;
  const std::string file = manifest.string();
  if (const auto* n = root.get("base_config")) {
    const auto s = n->value<std::string>();
    if (!s)
      throw ConfigError(
          fmt::format("{}: 'base_config' (line {}) must be a file name", file, line_of(*n)));
    const fs::path p = fs::path(*s).is_absolute() ? fs::path(*s) : manifest.parent_path() / *s;
    b.base = parse_toml(read_config_file(p.string()), p.string());
    b.base_source = p.string();
  }
  if (const auto* n = root.get("base_preset")) {
    const auto s = n->value<std::string>();
    if (!s)
      throw ConfigError(
          fmt::format("{}: 'base_preset' (line {}) must be a string", file, line_of(*n)));
    b.preset = *s;
  }
  if (b.base_source.empty() && !b.preset)
    throw ConfigError(
        fmt::format("{}: give 'base_config' (a spread configuration file) or 'base_preset'", file));
  return b;
}

/// Member `keys` applied to the base and resolved; ConfigError from the spread reader names the
/// key it refuses.
dem::SpreadConfig member_config(const ManifestText& b,
                                const std::vector<std::pair<std::string, AxisValue>>& keys,
                                const std::string& source) {
  toml::table t = b.base;
  for (const auto& [k, v] : keys)
    set_key(t, k, v);
  std::ostringstream os;
  os << t;
  dem::SpreadConfig c = dem::parse_spread_config(os.str(), source, b.preset);
  if (b.kind == MemberKind::repose) c = dem::repose_config(c);
  c.resolve();
  return c;
}

}  // namespace

SweepPlan load_sweep_manifest(const fs::path& manifest) {
  SweepPlan plan;
  plan.manifest = manifest;
  plan.manifest_text = read_config_file(manifest.string());
  const std::string file = manifest.string();
  const toml::table root = parse_toml(plan.manifest_text, file);
  for (const auto& [k, v] : root) {
    static const std::set<std::string> kKeys = {"base_config", "base_preset", "kind",
                                                "parameter",   "axes",        "cases"};
    if (!kKeys.count(std::string(k.str())))
      throw ConfigError(fmt::format("{}: unknown key '{}' (line {})", file, k.str(), line_of(v)));
  }
  ManifestText base = read_base(root, manifest);
  base.kind = plan.kind = read_kind(root, file);
  // Grid axes.
  if (const auto* axes = root.get("axes")) {
    const auto* t = axes->as_table();
    if (!t)
      throw ConfigError(fmt::format("{}: 'axes' (line {}) must be a table", file, line_of(*axes)));
    for (const auto& [k, v] : *t) {
      const std::string key(k.str());
      const std::string where = fmt::format("{}: axis '{}'", file, key);
      const auto* arr = v.as_array();
      if (!arr)
        throw ConfigError(
            fmt::format("{} (line {}): expected a list of values", where, line_of(v)));
      if (arr->empty()) throw ConfigError(fmt::format("{} (line {}) is empty", where, line_of(v)));
      std::vector<AxisValue> vals;
      for (const auto& e : *arr)
        vals.push_back(axis_value(e, where));
      // The spread configuration must accept the key with its first value.
      try {
        member_config(base, {{key, vals.front()}}, file);
      } catch (const ConfigError& e) {
        throw ConfigError(fmt::format("{} (line {}): {}", where, line_of(v), e.what()));
      }
      plan.axes.push_back(key);
      plan.axis_values[key] = std::move(vals);
    }
  }
  // Cases.
  struct Case {
    std::string label;
    std::vector<std::pair<std::string, AxisValue>> keys;
    int line = 0;
  };
  std::vector<Case> cases;
  if (const auto* cs = root.get("cases")) {
    const auto* arr = cs->as_array();
    if (!arr || arr->empty())
      throw ConfigError(fmt::format("{}: 'cases' (line {}) must be a non-empty [[cases]] list",
                                    file, line_of(*cs)));
    for (std::size_t i = 0; i < arr->size(); ++i) {
      const auto* t = arr->get(i)->as_table();
      if (!t) throw ConfigError(fmt::format("{}: cases[{}] must be a table", file, i));
      Case c;
      c.line = line_of(*arr->get(i));
      for (const auto& [k, v] : *t) {
        const std::string key(k.str());
        if (key == "label") {
          c.label = v.value<std::string>().value_or("");
          continue;
        }
        if (plan.axis_values.count(key))
          throw ConfigError(fmt::format("{}: key '{}' of cases[{}] (line {}) is also an axis", file,
                                        key, i, line_of(v)));
        c.keys.emplace_back(key, axis_value(v, fmt::format("{}: cases[{}].{}", file, i, key)));
        if (std::find(plan.case_keys.begin(), plan.case_keys.end(), key) == plan.case_keys.end())
          plan.case_keys.push_back(key);
      }
      cases.push_back(std::move(c));
    }
  }
  if (cases.empty()) cases.push_back({});
  if (plan.axes.empty() && cases.size() == 1 && cases[0].keys.empty())
    throw ConfigError(fmt::format("{}: no [axes] and no [[cases]]: nothing to sweep", file));
  // The sweep parameter of the collected study: given, else the first numeric axis.
  if (const auto* p = root.get("parameter")) {
    plan.parameter = p->value<std::string>().value_or("");
    if (!plan.axis_values.count(plan.parameter))
      throw ConfigError(
          fmt::format("{}: 'parameter' (line {}) must name an axis", file, line_of(*p)));
  } else {
    for (const auto& a : plan.axes)
      if (plan.axis_values[a].front().number && plan.parameter.empty()) plan.parameter = a;
  }
  // Members: every case with every grid point (last axis fastest).
  std::size_t grid = 1;
  for (const auto& a : plan.axes)
    grid *= plan.axis_values[a].size();
  std::set<std::string> ids;
  std::map<std::string, std::string> points;  // a member's keys and values → its id
  std::map<std::string, std::size_t> groups;  // heap text → group
  for (const auto& cs : cases) {
    for (std::size_t g = 0; g < grid; ++g) {
      SweepMember m;
      m.index = plan.members.size();
      m.kind = plan.kind;
      m.case_label = cs.label;
      m.keys = cs.keys;
      std::size_t rest = g;
      std::vector<std::pair<std::string, AxisValue>> point;
      for (auto a = plan.axes.rbegin(); a != plan.axes.rend(); ++a) {
        const auto& vals = plan.axis_values[*a];
        point.emplace_back(*a, vals[rest % vals.size()]);
        rest /= vals.size();
      }
      m.keys.insert(m.keys.end(), point.rbegin(), point.rend());
      m.id = member_id(m.index, m.keys);
      if (!ids.insert(m.id).second)
        throw ConfigError(fmt::format("{}: two members have the id {}", file, m.id));
      std::string point_text;
      for (const auto& [k, v] : m.keys)
        point_text += k + "=" + v.text + (v.number ? "#" : "$") + ";";
      if (const auto [it, fresh] = points.emplace(point_text, m.id); !fresh) {
        throw ConfigError(
            fmt::format("{}: members {} and {} are the same point (a value or case listed twice)",
                        file, it->second, m.id));
      }
      try {
        m.config = member_config(base, m.keys, file);
      } catch (const ConfigError& e) {
        throw ConfigError(
            fmt::format("{}: member {} (case line {}): {}", file, m.id, cs.line, e.what()));
      }
      // A repose member's box settles with its own surface energy, as `dem repose` does.
      const std::string heap_key =
          m.config.heap_toml() +
          (plan.kind == MemberKind::repose
               ? fmt::format("surface_energy_mj_m2 = {}\n", m.config.surface_energy_mj_m2)
               : "");
      const auto [it, added] = groups.emplace(heap_key, groups.size());
      if (added) plan.heap_groups.emplace_back();
      m.heap_group = it->second;
      plan.heap_groups[m.heap_group].push_back(m.index);
      plan.members.push_back(std::move(m));
    }
  }
  return plan;
}

MemberEstimate estimate_member(const dem::SpreadConfig& c, double rate, MemberKind kind) {
  MemberEstimate e;
  const double n = static_cast<double>(c.particle_count());
  const double dt = c.time_step_s();
  // The spreader passes the heap and the bed, then the layer comes to rest (a fifth of the
  // allowed rest time, as the progress estimate assumes).
  const double path_m = c.heap_length_m + c.bed_length_m + 0.5 * c.roller_diameter_m;
  const double spread_s = path_m / c.traverse_m_s + 0.2 * c.rest_max_time_s;
  const double settle_s = 0.5 * (c.settle_min_time_s + c.settle_max_time_s);
  e.settle_particle_steps = n * settle_s / dt;
  e.particle_steps = kind == MemberKind::repose ? e.settle_particle_steps : n * spread_s / dt;
  e.core_hours = e.particle_steps / rate / 3600.0;
  // Measured peak RSS of `dem spread`: about 24 MiB of program and libraries and 2.05 kB per
  // particle (quick preset, 3 000 particles: 28 MiB; seed case, 42 000: 107 MiB).
  e.peak_memory_mib = 24.0 + 2.05e3 * n / (1024.0 * 1024.0);
  return e;
}

fs::path member_dir(const fs::path& dir, const SweepMember& m) {
  return dir / "members" / m.id;
}
fs::path member_output(const fs::path& dir, const SweepMember& m) {
  return member_dir(dir, m) / (m.kind == MemberKind::repose ? "repose.h5" : "layer.h5");
}
fs::path heap_file(const fs::path& dir, std::size_t group) {
  return dir / "heaps" / fmt::format("h{}.h5", group);
}

namespace {
json value_json(const AxisValue& v) {
  if (v.number) return v.integer ? json(static_cast<int64_t>(*v.number)) : json(*v.number);
  return json(v.text);
}
AxisValue value_from_json(const json& j) {
  AxisValue v;
  if (j.is_number_integer()) {
    v.number = j.get<double>(), v.integer = true, v.text = std::to_string(j.get<int64_t>());
  } else if (j.is_number()) {
    v.number = j.get<double>(), v.text = fmt::format("{}", j.get<double>());
  } else if (j.is_boolean()) {
    v.text = j.get<bool>() ? "true" : "false";
  } else {
    v.text = j.get<std::string>();
  }
  return v;
}
constexpr const char* kFormat = "layerscope-sweep/1";
}  // namespace

bool write_sweep_plan(const SweepPlan& plan, const fs::path& dir, const std::string& command_line) {
  if (fs::exists(dir / "sweep.json")) {
    const SweepPlan old = read_sweep_plan(dir);
    if (old.manifest_text == plan.manifest_text) return false;
    throw OutputError(
        fmt::format("{} holds another sweep (planned from {}); choose another directory",
                    dir.string(), old.manifest.string()));
  }
  if (fs::exists(dir) && !fs::is_empty(dir))
    throw OutputError(fmt::format("{} exists and is not a sweep directory", dir.string()));
  if (fs::exists(dir)) fs::remove(dir);
  reports::OutputDirectory out(dir, false);
  json j;
  j["format"] = kFormat;
  j["layerscope"] = {{"version", kVersion}, {"git_revision", kGitRevision}};
  j["command_line"] = command_line;
  j["kind"] = kind_name(plan.kind);
  j["manifest"] = fs::absolute(plan.manifest).lexically_normal().string();
  j["manifest_text"] = plan.manifest_text;
  j["parameter"] = plan.parameter;
  j["axes"] = json::object();
  for (const auto& a : plan.axes) {
    json vs = json::array();
    for (const auto& v : plan.axis_values.at(a))
      vs.push_back(value_json(v));
    j["axes"][a] = vs;
  }
  j["case_keys"] = plan.case_keys;
  j["members"] = json::array();
  for (const auto& m : plan.members) {
    json keys = json::object();
    for (const auto& [k, v] : m.keys)
      keys[k] = value_json(v);
    j["members"].push_back({{"index", m.index},
                            {"id", m.id},
                            {"case", m.case_label},
                            {"keys", keys},
                            {"heap_group", m.heap_group},
                            {"dir", (fs::path("members") / m.id).string()},
                            {"seed", m.config.seed}});
    const fs::path md = out.path() / "members" / m.id;
    fs::create_directories(md);
    write_text_atomically(md / "config.toml", false, m.config.to_toml());
  }
  j["heap_groups"] = json::array();
  for (std::size_t g = 0; g < plan.heap_groups.size(); ++g)
    j["heap_groups"].push_back({{"heap", (fs::path("heaps") / fmt::format("h{}.h5", g)).string()},
                                {"members", plan.heap_groups[g]}});
  fs::create_directories(out.path() / "heaps");
  write_text_atomically(out.path() / "sweep.json", false, j.dump(2) + "\n");
  out.commit();
  return true;
}

SweepPlan read_sweep_plan(const fs::path& dir) {
  const fs::path f = dir / "sweep.json";
  if (!fs::exists(f))
    throw InputError(fmt::format("{}: no sweep.json (plan it with 'sweep plan')", dir.string()));
  json j;
  try {
    j = json::parse(read_config_file(f.string()));
    if (j.at("format") != kFormat)
      throw InputError(fmt::format("{}: not a {} file", f.string(), kFormat));
    SweepPlan p;
    const std::string kind = j.value("kind", "spread");
    if (kind != "spread" && kind != "repose")
      throw InputError(fmt::format("{}: unknown kind '{}'", f.string(), kind));
    p.kind = kind == "repose" ? MemberKind::repose : MemberKind::spread;
    p.manifest = j.at("manifest").get<std::string>();
    p.manifest_text = j.at("manifest_text").get<std::string>();
    p.parameter = j.at("parameter").get<std::string>();
    for (const auto& [k, vs] : j.at("axes").items()) {
      p.axes.push_back(k);
      for (const auto& v : vs)
        p.axis_values[k].push_back(value_from_json(v));
    }
    p.case_keys = j.at("case_keys").get<std::vector<std::string>>();
    for (const auto& jm : j.at("members")) {
      SweepMember m;
      m.index = jm.at("index").get<std::size_t>();
      m.kind = p.kind;
      m.id = jm.at("id").get<std::string>();
      m.case_label = jm.at("case").get<std::string>();
      m.heap_group = jm.at("heap_group").get<std::size_t>();
      for (const auto& [k, v] : jm.at("keys").items())
        m.keys.emplace_back(k, value_from_json(v));
      const fs::path cfg = dir / "members" / m.id / "config.toml";
      m.config = dem::load_spread_config(cfg.string(), std::nullopt);
      m.config.resolve();
      if (m.index != p.members.size())
        throw InputError(fmt::format("{}: members out of order", f.string()));
      p.members.push_back(std::move(m));
    }
    for (const auto& g : j.at("heap_groups"))
      p.heap_groups.push_back(g.at("members").get<std::vector<std::size_t>>());
    return p;
  } catch (const json::exception& e) {
    throw InputError(fmt::format("{}: {}", f.string(), e.what()));
  }
}

}  // namespace layerscope::studies
